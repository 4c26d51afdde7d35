"""Instance specs for sweeps: generated towers or PDDL/scene files on disk.

Grammar of one ``--instances`` argument (repeatable):

- ``tower:N`` -- ``--count`` random tower instances with N pieces, generator
  seeds ``--instance-seed`` ... ``+count-1``;
- ``tower:A-B`` -- the same, each with a size drawn uniformly from A..B from its
  own seed (``tower:10-29`` is the paper's distribution);
- either may end in ``:blocks=F`` (the generator's block fraction);
- anything else is a glob of PDDL *problem* files (``pddl/tower/*-s0.pddl``,
  ``**`` allowed). Each problem's domain is ``--domain`` or ``domain.pddl`` beside
  it; its scene is ``STEM.yaml`` in ``--scene-dir``, beside it, or in
  ``../../geometry/`` (the repository's layout); without one it is plain PDDL.

A spec is data (a frozen dataclass of strings and numbers): the worker, not
the driver, generates or loads the instance, so work units stay small and a
cluster node needs only the files (or nothing, for generated towers).
"""

from __future__ import annotations

import glob
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybrid.errors import InputError

_TOWER = re.compile(r"^tower:(\d+)(?:-(\d+))?(?::blocks=([0-9.]+))?$")


def bundled_domain() -> Path:
    """``pddl/tower/domain.pddl`` of this checkout (the package's sibling directory)."""
    p = Path(__file__).resolve().parents[2] / "pddl" / "tower" / "domain.pddl"
    if not p.is_file():
        raise InputError("the bundled tower domain is not found (installed without the "
                         "repository?); pass --domain FILE", file=p, field="--domain")
    return p


@dataclass(frozen=True)
class InstanceSpec:
    """One problem instance, by reference. ``name`` identifies it in result rows."""

    name: str
    kind: str  # "tower" (generated) | "files"
    objects: int | None = None
    gen_seed: int | None = None
    blocks: float = 0.0
    domain: str | None = None
    problem: str | None = None
    scene: str | None = None

    def materialize(self, tmpdir: str | Path) -> tuple[str, str, str | None]:
        """(domain, problem, scene) paths; a generated tower is written into ``tmpdir``."""
        if self.kind == "files":
            assert self.problem is not None
            return str(self.domain), self.problem, self.scene
        from hybrid.world.tower import generate_tower

        inst = generate_tower(self.objects, int(self.gen_seed or 0), self.blocks)
        d = Path(tmpdir)
        prob, scene = d / f"{inst.name}.pddl", d / f"{inst.name}.yaml"
        prob.write_text(inst.pddl, encoding="utf-8")
        scene.write_text(inst.scene, encoding="utf-8")
        return str(self.domain or bundled_domain()), str(prob), str(scene)


def draw_size(lo: int, hi: int, seed: int) -> int:
    """A size in [lo, hi] from its own stream (independent of the generator's)."""
    if lo == hi:
        return lo
    return lo + int(np.random.default_rng([seed, lo, hi]).integers(hi - lo + 1))


def _tower_specs(m: re.Match, count: int, first_seed: int, domain: str | None
                 ) -> list[InstanceSpec]:
    lo = int(m.group(1))
    hi = int(m.group(2)) if m.group(2) else lo
    blocks = float(m.group(3)) if m.group(3) else 0.0
    if not 1 <= lo <= hi:
        raise InputError(f"tower sizes must satisfy 1 <= A <= B, got {lo}-{hi}", field="--instances")
    if not 0.0 <= blocks < 1.0:
        raise InputError(f"blocks is a probability in [0, 1), got {blocks}", field="--instances")
    out = []
    for s in range(first_seed, first_seed + count):
        n = draw_size(lo, hi, s)
        suffix = f"-k{blocks:g}" if blocks > 0 else ""
        out.append(InstanceSpec(name=f"tower-{n}-s{s}{suffix}", kind="tower", objects=n,
                                gen_seed=s, blocks=blocks, domain=domain))
    return out


def _find_scene(problem: Path, scene_dir: str | None) -> str | None:
    stem = problem.stem
    cands = []
    if scene_dir:
        cands.append(Path(scene_dir) / f"{stem}.yaml")
    cands += [problem.with_suffix(".yaml"), problem.parent.parent.parent / "geometry" / f"{stem}.yaml"]
    for c in cands:
        if c.is_file():
            return str(c)
    return None


def _file_specs(pattern: str, domain: str | None, scene_dir: str | None) -> list[InstanceSpec]:
    paths = sorted(Path(p) for p in glob.glob(pattern, recursive=True))
    paths = [p for p in paths if p.is_file() and p.name != "domain.pddl"]
    if not paths:
        raise InputError(f"no problem files match '{pattern}' (expected tower:A-B or a glob "
                         "of PDDL problem files)", field="--instances")
    out = []
    for p in paths:
        dom = Path(domain) if domain else p.parent / "domain.pddl"
        if not dom.is_file():
            raise InputError(f"no domain for {p}: pass --domain FILE", file=dom, field="--domain")
        out.append(InstanceSpec(name=str(p), kind="files", domain=str(dom), problem=str(p),
                                scene=_find_scene(p, scene_dir)))
    return out


def parse_instances(specs: list[str], count: int = 1, first_seed: int = 0,
                    domain: str | None = None, scene_dir: str | None = None) -> list[InstanceSpec]:
    """All instances named by ``specs``, in order, without duplicates."""
    if count < 1:
        raise InputError(f"--count must be >= 1, got {count}", field="--count")
    if first_seed < 0:
        raise InputError(f"--instance-seed must be >= 0, got {first_seed}", field="--instance-seed")
    out: list[InstanceSpec] = []
    seen: set[str] = set()
    for spec in specs:
        spec = spec.strip()
        m = _TOWER.match(spec)
        if spec.startswith("tower:") and m is None:
            raise InputError(f"bad tower spec '{spec}'; expected tower:N, tower:A-B or "
                             "tower:A-B:blocks=F", field="--instances")
        items = (_tower_specs(m, count, first_seed, domain) if m
                 else _file_specs(spec, domain, scene_dir))
        for it in items:
            if it.name not in seen:
                seen.add(it.name)
                out.append(it)
    return out


def scratch_dir() -> tempfile.TemporaryDirectory:
    return tempfile.TemporaryDirectory(prefix="hybrid-unit-")
