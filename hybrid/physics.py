"""Physical validation: simulate a final configuration with MuJoCo and measure drift.

The static-stability test in :mod:`hybrid.validation` and the objective psi are
models; a rigid-body simulator with friction and gravity is an independent
judge of whether a planned tower *stands*. :func:`simulate` builds an MJCF
model in memory from the scene's shapes and sizes and the report's final poses
(fixed objects become static geoms, every other object a free body; the robot
is left out: the plan ends with the hand empty), steps it for ``duration``
seconds and reports, per object, how far it moved (``drift``, m: the largest
displacement of its centre seen during the run) and how far it tilted (deg).
An object that drifts by ``DRIFT_TOL`` (1 cm) or more fails.

Modelling choices (why): wood-like density (600 kg/m^3), friction 0.8;
``multiccd`` so that flat faces resting on flat faces get several contact
points (one point would let a post rock on a board); elliptic friction cones
with ``impratio`` 10 and ``noslip`` iterations to remove the creep of soft
contacts; a 1 ms timestep and stiff contacts (see :data:`CONTACTS`: the result
of a delicately balanced tower depends on contact compliance, so a "soft"
preset is there to measure robustness). Every object is its convex parts
(``ObjectSpec.parts``: a bin's or cup's floor and walls, a sphere, a mesh's hull or
decomposition as MuJoCo meshes), one body per object, so what rests in a container
rests on its floor. MuJoCo is deterministic for a given model on one thread, so the
same inputs give the same drift.

MuJoCo is an optional dependency (``pip install hybrid[physics]``);
:func:`available` says whether it can be imported.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

DRIFT_TOL = 0.01  # m: an object that moves this much does not stand
DURATION = 2.0  # s
TIMESTEP = 1e-3  # s
DENSITY = 600.0  # kg/m^3 (wood)
FRICTION = 0.8
# Contact presets, (solref, solimp). "stiff" (the default) is close to hard wood: a 2 ms
# time constant (>= 2 timesteps, as MuJoCo requires) and impedance 0.99-0.999 within
# 1 mm, so a 10-piece assembly on one post sinks < 1 mm. "soft" (5 ms, 0.95-0.99) lets
# heavy contacts give by ~1 mm: a delicately balanced tower (centre of mass a few mm
# inside its support) then tips, so it is a robustness test, stricter than reality.
CONTACTS = {"stiff": ("0.002 1", "0.99 0.999 0.001"), "soft": ("0.005 1", "0.95 0.99 0.001")}
CHUNK = 50  # steps between drift samples (mj_step(nstep=...) runs them in C)


@dataclass
class ObjectDrift:
    name: str
    drift_m: float  # largest displacement of the centre during the run
    final_drift_m: float  # displacement at the end
    tilt_deg: float  # largest angle between the initial and current z axes

    def to_json(self) -> dict[str, Any]:
        return {"drift_m": self.drift_m, "final_drift_m": self.final_drift_m,
                "tilt_deg": self.tilt_deg}


@dataclass
class PhysicsReport:
    """Outcome of one simulation. ``stands`` is True when no object drifted by ``tol``."""

    duration_s: float
    timestep_s: float
    tol_m: float
    contacts: str = "stiff"
    objects: dict[str, ObjectDrift] = field(default_factory=dict)

    @property
    def max_drift_m(self) -> float:
        return max((o.drift_m for o in self.objects.values()), default=0.0)

    @property
    def failed(self) -> list[str]:
        return sorted(n for n, o in self.objects.items() if o.drift_m >= self.tol_m)

    @property
    def stands(self) -> bool:
        return not self.failed

    def reasons(self) -> list[str]:
        out = []
        for n in self.failed:
            o = self.objects[n]
            out.append(f"physics: {n} does not stand: it moved {o.drift_m * 100:.1f} cm "
                       f"(tilt {o.tilt_deg:.1f} deg) within {self.duration_s:g} s of simulation "
                       f"(limit {self.tol_m * 100:g} cm)")
        return out

    def to_json(self) -> dict[str, Any]:
        return {"stands": self.stands, "duration_s": self.duration_s,
                "timestep_s": self.timestep_s, "tol_m": self.tol_m, "contacts": self.contacts,
                "max_drift_m": self.max_drift_m, "failed": self.failed,
                "objects": {n: o.to_json() for n, o in sorted(self.objects.items())}}


def available() -> bool:
    """Is MuJoCo importable?"""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def _fmt(v: Any) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def _geom(name: str, shape: str, size: tuple[float, ...], extra: str = "") -> str:
    if shape == "box":
        half = np.asarray(size, dtype=float) / 2
        return f'<geom name="{name}" type="box" size="{_fmt(half)}"{extra}/>'
    if shape == "sphere":
        return f'<geom name="{name}" type="sphere" size="{float(size[0]):.17g}"{extra}/>'
    r, h = float(size[0]), float(size[1])
    return f'<geom name="{name}" type="cylinder" size="{r:.17g} {h / 2:.17g}"{extra}/>'


def _parts(name: str, obj: Any, extra: str) -> tuple[list[str], list[str]]:
    """(mesh assets, geoms) of an object's convex parts in its own frame: the first
    named like the object, the others ``NAME/partK``; a convex part is a mesh asset
    (MuJoCo collides a mesh by its convex hull, which it already is)."""
    from hybrid.world.rotations import matrix_to_quat

    assets, geoms = [], []
    for k, sh in enumerate(obj.parts()):
        gname = name if k == 0 else f"{name}/part{k}"
        moved = np.abs(sh.origin.t).max() > 0 or np.abs(sh.origin.R - np.eye(3)).max() > 0
        at = f' pos="{_fmt(sh.origin.t)}" quat="{_fmt(matrix_to_quat(sh.origin.R))}"' if moved else ""
        if sh.shape == "convex":
            assets.append(f'<mesh name="{gname}" vertex="{_fmt(sh.vertices)}" '
                          f'face="{" ".join(str(int(i)) for i in np.ravel(sh.faces))}"/>')
            geoms.append(f'<geom name="{gname}" type="mesh" mesh="{gname}"{at}{extra}/>')
        else:
            geoms.append(_geom(gname, sh.shape, sh.size, at + extra))
    return assets, geoms


def _pose(scene: Any, poses: Mapping[str, Any], name: str) -> np.ndarray:
    o = scene.objects[name]
    v = poses.get(name)
    if v is None:
        return np.r_[np.asarray(o.position, float), np.asarray(o.quaternion, float)]
    v = np.asarray(v, dtype=float).ravel()
    if v.shape != (7,) or not np.all(np.isfinite(v)):
        from hybrid.errors import InputError

        raise InputError(f"pose of '{name}' must be 7 finite numbers (x y z qw qx qy qz)",
                         field=f"final_poses.{name}")
    q = v[3:] / np.linalg.norm(v[3:])
    return np.r_[v[:3], q]


def build_mjcf(scene: Any, poses: Mapping[str, Any], *, timestep: float = TIMESTEP,
               density: float = DENSITY, friction: float = FRICTION,
               contacts: str = "stiff") -> str:
    """The MJCF text of the scene's objects at ``poses`` (name -> x y z qw qx qy qz;
    objects without a pose stay where the scene puts them); ``contacts`` one of
    :data:`CONTACTS`."""
    if contacts not in CONTACTS:
        from hybrid.errors import InputError

        raise InputError(f"unknown contact model '{contacts}'; expected one of "
                         f"{', '.join(CONTACTS)}", field="contacts")
    solref, solimp = CONTACTS[contacts]
    names = sorted(scene.objects)
    static, bodies, assets = [], [], []
    for n in names:
        o = scene.objects[n]
        p = _pose(scene, poses, n)
        at = f' pos="{_fmt(p[:3])}" quat="{_fmt(p[3:])}"'
        if o.fixed and o.shape in ("box", "cylinder"):  # one primitive at the object's pose
            static.append(_geom(n, o.shape, o.size, at))
            continue
        mesh, geoms = _parts(n, o, "" if o.fixed else f' density="{density:g}"')
        assets += mesh
        joint = "" if o.fixed else f'<freejoint name="{n}"/>'  # a body without a joint is welded
        bodies.append(f'<body name="{n}"{at}>{joint}{"".join(geoms)}</body>')
    asset = f"<asset>{''.join(assets)}</asset>" if assets else ""
    return f"""<mujoco model="hybrid-final">
  {asset}
  <option timestep="{timestep:g}" gravity="0 0 -9.81" cone="elliptic" impratio="10"
          noslip_iterations="10" integrator="implicitfast">
    <flag multiccd="enable"/>
  </option>
  <default>
    <geom friction="{friction:g} 0.01 0.0001" solref="{solref}" solimp="{solimp}"
          condim="4" margin="0" rgba="0.7 0.6 0.4 1"/>
  </default>
  <worldbody>
    {chr(10).join('    ' + s for s in static).strip()}
    {chr(10).join('    ' + b for b in bodies).strip()}
  </worldbody>
</mujoco>
"""


def simulate(scene: Any, poses: Mapping[str, Any], duration: float = DURATION, *,
             timestep: float = TIMESTEP, tol: float = DRIFT_TOL,
             contacts: str = "stiff") -> PhysicsReport:
    """Let the configuration ``poses`` evolve under gravity for ``duration`` s
    (``contacts``: a preset of :data:`CONTACTS`).

    Raises ImportError when MuJoCo is missing (see :func:`available`).
    """
    import mujoco

    if not duration > 0 or not math.isfinite(duration):
        from hybrid.errors import InputError

        raise InputError(f"physics duration must be a positive number of seconds, got {duration}",
                         field="physics-time")
    model = mujoco.MjModel.from_xml_string(build_mjcf(scene, poses, timestep=timestep,
                                                      contacts=contacts))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    movable = sorted(n for n, o in scene.objects.items() if not o.fixed)
    ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in movable],
                   dtype=int)
    report = PhysicsReport(duration_s=float(duration), timestep_s=float(timestep), tol_m=float(tol),
                           contacts=contacts)
    if len(ids) == 0:
        return report
    p0 = data.xpos[ids].copy()
    z0 = data.xmat[ids].reshape(-1, 3, 3)[:, :, 2].copy()
    drift = np.zeros(len(ids))
    tilt = np.zeros(len(ids))
    steps = max(1, round(duration / timestep))
    done = 0
    while done < steps:
        k = min(CHUNK, steps - done)
        mujoco.mj_step(model, data, nstep=k)
        done += k
        d = np.linalg.norm(data.xpos[ids] - p0, axis=1)
        c = np.einsum("ij,ij->i", data.xmat[ids].reshape(-1, 3, 3)[:, :, 2], z0)
        bad = ~np.isfinite(d)
        d[bad] = np.inf
        drift = np.maximum(drift, d)
        tilt = np.maximum(tilt, np.degrees(np.arccos(np.clip(np.nan_to_num(c, nan=-1.0), -1, 1))))
    final = np.linalg.norm(data.xpos[ids] - p0, axis=1)
    for i, n in enumerate(movable):
        report.objects[n] = ObjectDrift(n, float(drift[i]), float(final[i]), float(tilt[i]))
    return report
