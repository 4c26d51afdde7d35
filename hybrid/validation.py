"""An independent check of a plan report: `hybrid validate` / :func:`validate`.

Shares no code path with the solver where it can avoid it: the symbolic plan
goes through unified-planning's own ``sequential_plan_validator`` (not our
grounder); geometry is checked with python-fcl directly (not
:mod:`hybrid.world.collision`) and with a support/stability test that knows
nothing of psi — it finds supporters from the poses alone, then asks whether
the centre of mass of each object together with everything resting on it lies
inside the convex hull of its contact region.

Only the scene's shapes and sizes are shared with the planner (they are the
user's input).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybrid.errors import InputError

CONTACT_TOL = 2e-3  # m: touching, not penetrating / floating
STABILITY_MARGIN = 1e-3  # m: the COM must be this far inside the support hull


@dataclass
class ValidationReport:
    valid: bool
    reasons: list[str] = field(default_factory=list)
    checks: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"valid": self.valid, "reasons": list(self.reasons), "checks": dict(self.checks)}


# ----------------------------------------------------------------------------- symbolic


def _up_plan(up_problem: Any, plan: list[str]):
    from unified_planning.plans import ActionInstance, SequentialPlan

    actions = {a.name.lower(): a for a in up_problem.actions}
    objects = {o.name.lower(): o for o in up_problem.all_objects}
    steps = []
    for i, text in enumerate(plan):
        toks = text.strip().strip("()").split()
        if not toks or toks[0].lower() not in actions:
            raise InputError(f"plan step {i + 1} '{text}': unknown action", field=f"plan[{i}]")
        act = actions[toks[0].lower()]
        try:
            params = [objects[t.lower()] for t in toks[1:]]
        except KeyError as exc:
            raise InputError(f"plan step {i + 1} '{text}': unknown object {exc}", field=f"plan[{i}]")
        if len(params) != len(act.parameters):
            raise InputError(f"plan step {i + 1} '{text}': {act.name} takes {len(act.parameters)} "
                             f"arguments, got {len(params)}", field=f"plan[{i}]")
        steps.append(ActionInstance(act, params))
    return SequentialPlan(steps)


def check_plan(up_problem: Any, plan: list[str]) -> tuple[bool, str]:
    from unified_planning.shortcuts import PlanValidator, get_environment

    get_environment().credits_stream = None
    with PlanValidator(name="sequential_plan_validator") as v:
        res = v.validate(up_problem, _up_plan(up_problem, plan))
    ok = res.status.name == "VALID"
    return ok, "" if ok else f"unified-planning rejects the plan: {res.reason or res.status.name}"


def check_derived_plan(domain: str | Path, problem: str | Path, plan: list[str]) -> tuple[bool, str]:
    """A plan of a domain with derived predicates, which unified-planning cannot
    represent: the lifted check on the ``pddl`` package's parse."""
    from hybrid.symbolic.lifted_check import verdict

    ok, why = verdict(domain, problem, plan)
    return ok, "" if ok else f"the lifted plan check rejects the plan: {why}"


# ----------------------------------------------------------------------------- geometry


def _rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _fcl_geom(obj: Any, shrink: float = 0.0):
    """fcl geometry of an object, every face moved inward by ``shrink``.

    Why shrink: fcl's signed distance (EPA) is erratic for shapes in exact
    contact (a cylinder standing on a table can come back as -0.8 m after a
    1e-16 change of its position), while GJK's boolean intersection test is
    robust. Two objects penetrate by more than ``2 * shrink`` iff their shrunk
    shapes still intersect.
    """
    return object_geometry(obj, shrink)[0]


def _shrunk_part(shape: str, size: Any, shrink: float, vertices: Any = None, faces: Any = None):
    import fcl

    if shape == "box":
        return fcl.Box(*(max(1e-6, float(v) - 2 * shrink) for v in size))
    if shape == "sphere":
        return fcl.Sphere(max(1e-6, float(size[0]) - shrink))
    if shape == "convex":  # scaled about its bounding box's centre: each extent less 2 x shrink
        ext = np.asarray(size, float)
        V = np.asarray(vertices, float) * (np.maximum(ext - 2 * shrink, 1e-6) / ext)
        F = np.asarray(faces, np.int64)
        return fcl.Convex(V, len(F), np.hstack([np.full((len(F), 1), 3, np.int64), F]).ravel())
    r, h = float(size[0]), float(size[1])
    return fcl.Cylinder(max(1e-6, r - shrink), max(1e-6, h - 2 * shrink))


def object_geometry(obj: Any, shrink: float = 0.0) -> tuple[Any, float]:
    """(fcl geometry shrunk by ``shrink``, bounding radius) of a scene object, for
    boolean collision tests. An object of several convex parts (a bin's floor and
    walls, a cup's floor disc and wall segments, a mesh's decomposition) is one triangle mesh (``fcl.BVHModel``) of its
    shrunk parts: fcl has no compound shape, and a boolean test between a triangle
    mesh and a convex shape is exact for surfaces that cross (a part thinner than
    what it would swallow whole is the case this misses)."""
    import fcl
    import trimesh

    parts = obj.parts()
    rad = 0.5 * float(np.linalg.norm(obj.extents))
    if len(parts) == 1:
        sh = parts[0]
        return _shrunk_part(sh.shape, sh.size, shrink, sh.vertices, sh.faces), rad
    meshes: list[Any] = []
    for sh in parts:
        ext = np.maximum(np.asarray(sh.size, float) - 2 * shrink, 1e-6)
        if sh.shape == "box":
            m = trimesh.creation.box(extents=ext)
        elif sh.shape == "cylinder":  # a cup's floor disc: radius and height less the shrink
            r, h = float(sh.size[0]), float(sh.size[1])
            m = trimesh.creation.cylinder(radius=max(r - shrink, 1e-6), height=max(h - 2 * shrink, 1e-6),
                                          sections=64)
        else:
            m = trimesh.Trimesh(np.asarray(sh.vertices, float) * (ext / np.asarray(sh.size, float)),
                                np.asarray(sh.faces, np.int64), process=False)
        m.apply_translation(np.asarray(sh.origin.t, float))
        meshes.append(m)
    mesh: Any = trimesh.util.concatenate(meshes)
    bvh = fcl.BVHModel()
    bvh.beginModel(len(mesh.vertices), len(mesh.faces))
    bvh.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))
    bvh.endModel()
    return bvh, rad


def _colliding_pairs(names: list[str], geoms: dict, R: Mapping, P: Mapping) -> list[tuple[str, str]]:
    import fcl

    objs = {n: fcl.CollisionObject(geoms[n], fcl.Transform(R[n], P[n])) for n in names}
    req = fcl.CollisionRequest()
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if fcl.collide(objs[a], objs[b], req, fcl.CollisionResult()):
                out.append((a, b))
    return out


def _footprint(obj: Any, p: np.ndarray, R: np.ndarray, n: int = 24, support: bool = False) -> np.ndarray:
    """World xy polygon (vertices) of an upright object's footprint: where it touches
    what it rests on, or with ``support`` where things rest on it (a bin's or cup's
    floor inside its walls; a mesh's bottom or top face; a sphere's contact point, a
    tiny disc, and nothing rests on it)."""
    if obj.shape in ("box", "bin"):
        hx, hy = obj.size[0] / 2, obj.size[1] / 2
        if support and obj.shape == "bin":
            hx, hy = hx - obj.wall, hy - obj.wall
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    elif obj.shape == "mesh":
        V = obj.hull_vertices
        z = V[:, 2]
        face = V[z >= z.max() - CONTACT_TOL] if support else V[z <= z.min() + CONTACT_TOL]
        local = _convex_polygon(face[:, :2])
    elif obj.shape == "sphere":
        if support:
            return np.zeros((0, 2))
        a = np.linspace(0, 2 * np.pi, 8, endpoint=False)
        local = 2 * STABILITY_MARGIN * np.c_[np.cos(a), np.sin(a)]
    else:
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        rad = obj.size[0] - obj.wall if support and obj.shape == "cup" else obj.size[0]
        local = rad * np.c_[np.cos(a), np.sin(a)]
    return p[:2] + local @ R[:2, :2].T


def _convex_polygon(pts: np.ndarray) -> np.ndarray:
    """The convex hull of xy points; a tiny square around them where they are fewer
    than 3 or in a line (a mesh standing on an edge or a point)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):
        c, e = pts.mean(axis=0), STABILITY_MARGIN
        return c + np.array([[e, e], [-e, e], [-e, -e], [e, -e]])


def _inside(poly: np.ndarray, pts: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Points inside a convex polygon (counter-clockwise or not), with a margin."""
    c = poly.mean(0)
    e = np.roll(poly, -1, 0) - poly
    nrm = np.c_[e[:, 1], -e[:, 0]]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    sign = np.sign(((c - poly) * nrm).sum(1))  # make normals point inward
    nrm *= sign[:, None]
    d = (pts[:, None, :] - poly[None]) * nrm[None]
    return (d.sum(2) >= margin - 1e-12).all(1)


def _ccw(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    return poly if area >= 0 else poly[::-1]


def _intersection(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Convex polygon a ∩ convex polygon b (Sutherland-Hodgman): the contact
    region of two footprints. Vertices of either inside the other are not enough:
    two equal squares offset diagonally share only two such vertices."""
    out = _ccw(a)
    clip = _ccw(b)
    for i in range(len(clip)):
        p, q = clip[i], clip[(i + 1) % len(clip)]
        e = q - p
        if len(out) == 0:
            break
        side = e[0] * (out[:, 1] - p[1]) - e[1] * (out[:, 0] - p[0])  # >= 0: inside (left)
        nxt = np.roll(out, -1, 0)
        snx = np.roll(side, -1)
        pts = []
        for v, w, sv, sw in zip(out, nxt, side, snx):
            if sv >= 0:
                pts.append(v)
            if (sv >= 0) != (sw >= 0):
                pts.append(v + (w - v) * (sv / (sv - sw)))
        out = np.array(pts).reshape(-1, 2)
    return out


def _depth_inside(poly: np.ndarray, pt: np.ndarray) -> float:
    """Signed distance of ``pt`` inside a convex polygon (negative: outside, roughly)."""
    c = poly.mean(0)
    e = np.roll(poly, -1, 0) - poly
    nrm = np.c_[e[:, 1], -e[:, 0]]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm *= np.sign(((c - poly) * nrm).sum(1))[:, None]
    return float(((pt[None] - poly) * nrm).sum(1).min())


def _height(obj: Any) -> float:
    if obj.shape in ("box", "bin"):
        return float(obj.size[2])
    if obj.shape == "sphere":
        return 2.0 * float(obj.size[0])
    if obj.shape == "mesh":
        z = obj.hull_vertices[:, 2]
        return float(z.max() - z.min())
    return float(obj.size[1])


def _top(obj: Any, z: float) -> float:
    """Height of the surface things rest on, for the object's centre at ``z``."""
    if obj.shape in ("bin", "cup"):  # its floor's top
        return z - _height(obj) / 2 + obj.wall
    return z + _height(obj) / 2


def _volume(obj: Any) -> float:
    if obj.shape == "box":
        return float(np.prod(obj.size))
    if obj.shape == "sphere":
        return 4.0 / 3.0 * math.pi * float(obj.size[0]) ** 3
    if obj.shape in ("bin", "cup", "mesh"):  # its convex parts (a container's floor and walls)
        from scipy.spatial import ConvexHull

        vol = 0.0
        for sh in obj.parts():
            if sh.shape == "box":
                vol += float(np.prod(sh.size))
            elif sh.shape == "cylinder":
                vol += math.pi * float(sh.size[0]) ** 2 * float(sh.size[1])
            else:
                vol += float(ConvexHull(np.asarray(sh.vertices, float)).volume)
        return vol
    r, h = obj.size
    return math.pi * r * r * h


def check_configuration(scene: Any, poses: Mapping[str, Any], tol: float = CONTACT_TOL) -> tuple[list[str], dict]:
    """Collision, support and static stability of one configuration."""
    from scipy.spatial import ConvexHull, QhullError

    reasons: list[str] = []
    names = sorted(scene.objects)
    P, R = {}, {}
    for n in names:
        o = scene.objects[n]
        v = np.asarray(poses.get(n, np.r_[o.position, o.quaternion]), dtype=float)
        if v.shape != (7,) or not np.all(np.isfinite(v)):
            reasons.append(f"{n}: pose must be 7 finite numbers (x y z qw qx qy qz)")
            return reasons, {}
        P[n], R[n] = v[:3], _rot(v[3:])
    # penetration deeper than tol between any pair (shrunk shapes still intersect)
    shrunk = {n: _fcl_geom(scene.objects[n], tol / 2) for n in names}
    pen = _colliding_pairs(names, shrunk, R, P)
    for a, b in pen:
        reasons.append(f"{a} and {b} interpenetrate (by more than {tol * 1000:.0f} mm)")
    # upright pieces: supporters from the poses alone
    supporters: dict[str, list[str]] = {}
    for n in names:
        o = scene.objects[n]
        if o.fixed:
            continue
        if abs(R[n][2, 2]) < 1 - 1e-4:
            reasons.append(f"{n} is not upright (tilt {math.degrees(math.acos(min(1, abs(R[n][2, 2])))):.2f} deg)")
            continue
        bottom = P[n][2] - _height(o) / 2
        fp = _footprint(o, P[n], R[n])
        sup = []
        for m in names:
            if m == n:
                continue
            top = _top(scene.objects[m], P[m][2])
            if abs(top - bottom) <= tol:
                fm = _footprint(scene.objects[m], P[m], R[m], support=True)
                if len(fm) and (_inside(fm, fp).any() or _inside(fp, fm).any()):
                    sup.append(m)
        if not sup:
            reasons.append(f"{n} floats: nothing supports it at z = {bottom:.4f}")
        supporters[n] = sup
    # static stability: COM of each object + everything above it inside its support hull
    above: dict[str, set[str]] = {n: set() for n in names}
    for n, sups in supporters.items():
        stack, seen = list(sups), set()
        while stack:
            s = stack.pop()
            if s in seen:
                continue
            seen.add(s)
            above[s].add(n)
            stack.extend(supporters.get(s, []))
    # The subassembly G = n + everything above it is held by its contacts with
    # objects outside G (n's supporters, and the other supporters of a board
    # that n shares): its centre of mass must lie inside their convex hull.
    fps = {n: _footprint(scene.objects[n], P[n], R[n]) for n in names}
    sfps = {n: _footprint(scene.objects[n], P[n], R[n], support=True) for n in names}
    unstable = 0
    margins: dict[str, float] = {}
    for n, sups in supporters.items():
        if not sups:
            continue
        group = [n, *sorted(above[n])]
        gset = set(group)
        w = np.array([_volume(scene.objects[g]) for g in group])
        com = (w[:, None] * np.array([P[g][:2] for g in group])).sum(0) / w.sum()
        pts, held_by = [], set()
        for g in group:
            for s in supporters.get(g, []):
                if s in gset:
                    continue
                held_by.add(s)
                pts.append(_intersection(fps[g], sfps[s]))
        pts_a = np.concatenate(pts) if pts else np.zeros((0, 2))
        depth = -np.inf
        if len(pts_a) >= 3:
            try:
                depth = _depth_inside(pts_a[ConvexHull(pts_a).vertices], com)
            except QhullError:
                pass
        margins[n] = depth
        if not depth >= STABILITY_MARGIN:
            unstable += 1
            how = f"{-depth * 1000:.1f} mm outside" if np.isfinite(depth) else "outside"
            reasons.append(f"{n} is not statically stable: the centre of mass of it and the "
                           f"{len(group) - 1} object(s) above lies {how} their support on "
                           f"{', '.join(sorted(held_by))}")
    finite = [v for v in margins.values() if np.isfinite(v)]
    return reasons, {"penetrating_pairs": len(pen), "unstable": unstable,
                     "min_stability_margin_m": min(finite) if finite else None,
                     "supports": {k: v for k, v in sorted(supporters.items())}}


def _interp_poses(a: Mapping[str, Any], b: Mapping[str, Any], s: float) -> dict[str, np.ndarray]:
    out = {}
    for k in a:
        pa, pb = np.asarray(a[k], float), np.asarray(b.get(k, a[k]), float)
        q = (1 - s) * pa[3:] + s * (pb[3:] if pa[3:] @ pb[3:] >= 0 else -pb[3:])
        out[k] = np.r_[(1 - s) * pa[:3] + s * pb[:3], q / np.linalg.norm(q)]
    return out


def check_path(scene: Any, path_poses: Sequence[Mapping[str, Any]], resolution: int = 5,
               tol: float = CONTACT_TOL) -> tuple[list[str], dict]:
    """Object-object penetration along the path at ``resolution`` x its time steps."""

    names = sorted(n for n in scene.objects if path_poses and n in path_poses[0])
    shrunk = {n: _fcl_geom(scene.objects[n], tol / 2) for n in names}
    reasons: list[str] = []
    checked = 0
    for t in range(len(path_poses) - 1):
        for s in np.linspace(0, 1, resolution, endpoint=False):
            poses = _interp_poses(path_poses[t], path_poses[t + 1], float(s))
            R = {n: _rot(poses[n][3:]) for n in names}
            P = {n: poses[n][:3] for n in names}
            checked += 1
            for a, b in _colliding_pairs(names, shrunk, R, P):
                reasons.append(f"path step {t + s:.2f}: {a} and {b} interpenetrate "
                               f"(by more than {tol * 1000:.0f} mm)")
                if len(reasons) > 20:
                    return reasons, {"configurations": checked}
    return reasons, {"configurations": checked}


# ----------------------------------------------------------------------------- entry point


def _moved_without_action(scene: Any, final: Mapping[str, Any], plan: list[str], tol: float = 1e-3) -> list[str]:
    """Objects whose final pose differs from their initial one although no action of
    the plan names them (an empty plan with a built tower's poses)."""
    named = {tok.lower() for step in plan for tok in str(step).strip().strip("()").split()[1:]}
    out = []
    for n, v in sorted(final.items()):
        o = scene.objects.get(n)
        if o is None or n.lower() in named:
            continue
        d = float(np.linalg.norm(np.asarray(v, float)[:3] - np.asarray(o.position, float)))
        if d > tol:
            out.append(f"{n} ends {d * 1000:.1f} mm from where it started, but no action of the plan moves it")
    return out


def load_report(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise InputError("report file not found", file=p)
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read report: {exc}", file=p)
    except json.JSONDecodeError as exc:
        raise InputError(f"not JSON: {exc.msg}", file=p, line=exc.lineno, column=exc.colno)
    if not isinstance(doc, dict) or not isinstance(doc.get("plan"), list):
        raise InputError("not a hybrid report: expected an object with a 'plan' list", file=p, field="plan")
    return doc


def validate(domain: str | Path, problem: str | Path, report: str | Path | Mapping[str, Any],
             scene: str | Path | None = None, *, resolution: int = 5,
             tol: float = 1e-3) -> ValidationReport:
    """Check a report against its inputs. ``valid`` is False with reasons when anything fails."""
    from hybrid.symbolic.reader import read_problem
    from hybrid.validation_schema import check_names, check_report, path_poses

    src = None if isinstance(report, Mapping) else report
    doc = load_report(report) if not isinstance(report, Mapping) else dict(report)
    rep = check_report(doc, file=src)
    geometric = bool(rep.final_poses) or any(lv in rep.levels_run for lv in ("keyframes", "path"))
    if scene is None:
        scene = rep.inputs.get("scene") if isinstance(rep.inputs.get("scene"), str) else None
    if geometric and scene is None:
        raise InputError("the report is of a geometric plan but names no scene: pass --scene FILE "
                         "(its geometry is never checked without one)", file=src, field="inputs.scene")
    from hybrid.symbolic.reader import ReadInfo

    read = ReadInfo()
    up_problem = read_problem(domain, problem, info=read)[0]
    out = ValidationReport(valid=True)
    if read.derived:  # unified-planning saw the domain without them: its verdict would be wrong
        ok, why = check_derived_plan(domain, problem, [str(a) for a in doc["plan"]])
    else:
        ok, why = check_plan(up_problem, [str(a) for a in doc["plan"]])
    out.checks["plan"] = {"valid": ok, "length": len(doc["plan"])}
    if not ok:
        out.reasons.append(why)
    for lv, r in (doc.get("levels") or {}).items():
        if r is None:
            continue
        if r.get("feasible") and (r.get("max_eq", 0) > tol or r.get("max_ineq", 0) > tol):
            out.reasons.append(f"level {lv} claims feasible with max|eq| {r['max_eq']:.3g}, "
                               f"max ineq {r['max_ineq']:.3g} above tolerance {tol}")
    if doc.get("feasible") is False:
        out.reasons.append("the report itself says no feasible plan was found")
    if scene is not None:
        from hybrid.world import load_scene

        sc = load_scene(scene)
        check_names(rep, sc, file=src)
        final = doc.get("final_poses") or {}
        if not final:
            out.reasons.append("the report has no final poses to check")
        else:
            r, info = check_configuration(sc, final)
            out.checks["final"] = info
            out.reasons += [f"final configuration: {m}" for m in r]
            out.reasons += _moved_without_action(sc, final, doc["plan"])
        poses = path_poses(rep, "path", file=src)
        if poses and rep.path is not None and rep.path.q:
            from hybrid.validation_robot import check_robot_path

            r, info = check_robot_path(sc, np.asarray(rep.path.q, float), poses,
                                       held=rep.path.held, resolution=resolution)
            out.checks["path"] = info
            out.reasons += r
        elif poses:
            r, info = check_path(sc, poses, resolution=resolution)
            out.checks["path"] = info
            out.reasons += r
        if poses:
            last = poses[-1]
            dev = max((float(np.abs(np.asarray(last[k])[:3] - np.asarray(v)[:3]).max())
                       for k, v in final.items() if k in last), default=0.0)
            out.checks["path_end_vs_final_m"] = dev
            if dev > 1e-3 + tol:
                out.reasons.append(f"the path ends {dev * 1000:.1f} mm away from the final configuration")
    out.valid = not out.reasons
    return out
