"""Instance specs for sweeps: generated instances or PDDL/scene files on disk.

Grammar of one ``--instances`` argument (repeatable):

- ``NAME:N`` -- ``--count`` random instances of size N from the instance
  generator ``NAME`` (``tower``, ``blocksworld``, ``cup``, or any plugin of the
  ``hybrid.instances`` group: :mod:`hybrid.scale.generated`), generator seeds
  ``--instance-seed`` ... ``+count-1``;
- ``NAME:A-B`` -- the same, each with a size drawn uniformly from A..B from its
  own seed (``tower:10-29`` is the paper's distribution);
- either may end in ``:key=value`` options of the generator (``tower:8:blocks=0.3``);
- anything else is a glob of PDDL *problem* files (``pddl/tower/*-s0.pddl``,
  ``**`` allowed). Each problem's domain is ``--domain`` or ``domain.pddl`` beside
  it; its scene is ``STEM.yaml`` in ``--scene-dir``, beside it, or in
  ``../../geometry/`` (the repository's layout); without one it is plain PDDL.

A spec is data (a frozen dataclass of strings and numbers): the worker, not
the driver, generates or loads the instance, so work units stay small and a
cluster node needs only the files (or nothing, for generated instances).
"""

from __future__ import annotations

import glob
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybrid.errors import InputError

_GENERATED = re.compile(r"^([a-z][a-z0-9_-]*):(\d+)(?:-(\d+))?((?::[^:]+)*)$", re.IGNORECASE)
_NAMED = re.compile(r"^([a-z][a-z0-9_-]*):[^/*?\[]*$", re.IGNORECASE)  # NAME:... and no glob


def bundled_domain(relative: str = "pddl/tower/domain.pddl") -> Path:
    """A bundled domain of this checkout (the package's sibling directory)."""
    p = Path(__file__).resolve().parents[2] / relative
    if not p.is_file():
        raise InputError(f"the bundled domain {relative} is not found (installed without the "
                         "repository?); pass --domain FILE", file=p, field="--domain")
    return p


def generator(name: str) -> Any:
    """An instance of the instance generator ``name`` (a PluginError listing them if unknown)."""
    from hybrid.plugins import instances

    return instances().get(name)()


@dataclass(frozen=True)
class InstanceSpec:
    """One problem instance, by reference. ``name`` identifies it in result rows."""

    name: str
    kind: str  # an instance generator's name ("tower", "cup", ...) | "files"
    objects: int | None = None
    gen_seed: int | None = None
    blocks: float = 0.0  # (unused: generator options are in ``options``)
    domain: str | None = None
    problem: str | None = None
    scene: str | None = None
    options: tuple[tuple[str, str], ...] = ()  # the generator's key=value options

    def materialize(self, tmpdir: str | Path) -> tuple[str, str, str | None]:
        """(domain, problem, scene) paths; a generated instance is written into ``tmpdir``."""
        if self.kind == "files":
            assert self.problem is not None
            return str(self.domain), self.problem, self.scene
        gen = generator(self.kind)
        opts = _options(gen, dict(self.options))
        inst = gen.generate(int(self.objects or 0), int(self.gen_seed or 0), opts)
        d = Path(tmpdir)
        prob, scene = d / f"{inst.name}.pddl", d / f"{inst.name}.yaml"
        prob.write_text(inst.pddl, encoding="utf-8")
        scene.write_text(inst.scene, encoding="utf-8")
        return str(self.domain or bundled_domain(gen.domain)), str(prob), str(scene)


def draw_size(lo: int, hi: int, seed: int) -> int:
    """A size in [lo, hi] from its own stream (independent of the generator's)."""
    if lo == hi:
        return lo
    return lo + int(np.random.default_rng([seed, lo, hi]).integers(hi - lo + 1))


def _options(gen: Any, raw: dict[str, str]) -> Any:
    from hybrid.plugins import parse_options

    return parse_options(gen.Options, raw, owner=f"instance generator '{gen.name}'",
                         field_name="--instances")


def _generated_specs(m: re.Match, count: int, first_seed: int, domain: str | None
                     ) -> list[InstanceSpec]:
    name = m.group(1).lower()
    gen = generator(name)
    lo = int(m.group(2))
    hi = int(m.group(3)) if m.group(3) else lo
    if not 1 <= lo <= hi:
        raise InputError(f"{name} sizes must satisfy 1 <= A <= B, got {lo}-{hi}",
                         field="--instances")
    from hybrid.plugins import split_items

    raw = split_items([t for t in m.group(4).split(":") if t], "--instances")
    opts = _options(gen, raw)
    if hasattr(opts, "blocks") and not 0.0 <= opts.blocks < 1.0:
        raise InputError(f"blocks is a probability in [0, 1), got {opts.blocks}",
                         field="--instances")
    kept = tuple(sorted(raw.items()))
    out = []
    for s in range(first_seed, first_seed + count):
        n = draw_size(lo, hi, s)
        out.append(InstanceSpec(name=gen.instance_name(n, s, opts), kind=name, objects=n,
                                gen_seed=s, blocks=float(getattr(opts, "blocks", 0.0)),
                                domain=domain, options=kept))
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
        raise InputError(f"no problem files match '{pattern}' (expected NAME:A-B with NAME an "
                         "instance generator, or a glob of PDDL problem files)",
                         field="--instances")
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
        named = _NAMED.match(spec)
        if named is not None and not Path(spec).exists():
            generator(named.group(1).lower())  # an unknown name lists the generators
            m = _GENERATED.match(spec)
            if m is None:
                g = named.group(1)
                raise InputError(f"bad instance spec '{spec}'; expected {g}:N, {g}:A-B, "
                                 f"optionally followed by :key=value options", field="--instances")
            items = _generated_specs(m, count, first_seed, domain)
        else:
            items = _file_specs(spec, domain, scene_dir)
        for it in items:
            if it.name not in seen:
                seen.add(it.name)
                out.append(it)
    return out


def scratch_dir() -> tempfile.TemporaryDirectory:
    return tempfile.TemporaryDirectory(prefix="hybrid-unit-")
