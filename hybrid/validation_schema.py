"""The shape of a report, checked before anything in it is believed (``hybrid validate``).

Why first: every later check reads fields of the report; a field that is missing,
of the wrong type or not finite would otherwise be skipped silently (a deleted
``path`` looked like a run without one) or crash a check (a pose given as a
string). One pass of pydantic models, strict types (no "1" for 1, no true for a
number), finite numbers, and flags that agree with each other (``feasible``
true only if every level run is feasible, a path present when the path level
ran and the report claims it); the first problem is one :class:`InputError`
naming the field (exit 2). Unknown extra keys are allowed: newer reports add
fields, and older validators must still read what they know.

Schemas 1 and 2 are read (docs/report.md): schema 1 lists every object's pose per
path slice, schema 2 only where an object moves (``objects``), which
:func:`path_poses` expands to the same per-slice poses, so every later check is
one code path for both. A schema number this validator does not know is refused:
reading it as a known one would be a guess.
"""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    StrictBool,
    StrictInt,
    StrictStr,
    Field,
    ValidationError,
)
from pydantic.types import FiniteFloat

from hybrid.errors import InputError

LEVELS = ("end", "keyframes", "path")
SCHEMAS = (1, 2)
Pose = Annotated[list[FiniteFloat], Field(min_length=7, max_length=7)]  # x y z qw qx qy qz
Rows = Annotated[list[StrictInt], Field(min_length=2, max_length=2)]  # first, last (inclusive)


class _Model(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True)


class LevelDoc(_Model):
    feasible: StrictBool
    cost: FiniteFloat
    max_eq: FiniteFloat
    max_ineq: FiniteFloat
    time_s: FiniteFloat
    iterations: StrictInt
    evaluations: StrictInt
    status: StrictStr


class Levels(_Model):
    end: LevelDoc | None
    keyframes: LevelDoc | None
    path: LevelDoc | None


class KeyframesDoc(_Model):
    q: list[list[FiniteFloat]]
    poses: list[dict[str, Pose]]


class PathDoc(_Model):
    q: list[list[FiniteFloat]]
    steps_per_phase: StrictInt
    poses: list[dict[str, Pose]]
    held: list[StrictStr | None] | None = None
    joint_names: list[StrictStr] | None = None


class Move(_Model):
    object: StrictStr
    rows: Rows
    poses: list[Pose]


class ObjectsDoc(_Model):
    names: list[StrictStr]
    start: list[Pose]
    moves: list[Move]


class KeyframesDocV2(_Model):
    q: list[list[FiniteFloat]]
    objects: ObjectsDoc
    poses: list[dict[str, Pose]] | None = None


class PathDocV2(_Model):
    joint_names: list[StrictStr]
    robot_dofs: list[StrictInt] = []
    q: list[list[FiniteFloat]]
    t: list[FiniteFloat] | None = None
    qd: list[list[FiniteFloat]] | None = None
    qdd: list[list[FiniteFloat]] | None = None
    steps_per_phase: StrictInt
    phase_steps: list[StrictInt] = []
    held: list[StrictStr | None]
    objects: ObjectsDoc
    poses: list[dict[str, Pose]] | None = None


class _ReportBase(_Model):
    schema_: StrictInt
    plan: list[StrictStr]
    feasible: StrictBool
    objective: FiniteFloat | None
    levels: Levels
    levels_run: list[StrictStr]
    final_poses: dict[str, Pose]
    inputs: dict[str, Any] = {}


class ReportDoc(_ReportBase):
    """Schema 1."""

    keyframes: KeyframesDoc | None
    path: PathDoc | None


class ReportDocV2(_ReportBase):
    """Schema 2."""

    keyframes: KeyframesDocV2 | None
    path: PathDocV2 | None


def check_report(doc: Any, file: Any = None) -> ReportDoc | ReportDocV2:
    """The report as data, or :class:`InputError` with the first problem."""
    if not isinstance(doc, dict):
        raise InputError("a report is a JSON object", file=file)
    data = dict(doc)
    if "schema" in data:
        data["schema_"] = data.pop("schema")
    version = data.get("schema_")
    if isinstance(version, int) and not isinstance(version, bool) and version not in SCHEMAS:
        raise InputError(f"report schema {version} is not one this hybrid reads "
                         f"({', '.join(map(str, SCHEMAS))}): a newer hybrid wrote it?",
                         file=file, field="schema")
    model = ReportDocV2 if version == 2 else ReportDoc
    try:
        rep = model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"]).replace("schema_", "schema")
        what = "missing" if err["type"] == "missing" else err["msg"]
        raise InputError(f"not a valid hybrid report: {loc}: {what}", file=file, field=loc) from None
    bad = [lv for lv in rep.levels_run if lv not in LEVELS]
    if bad:
        raise InputError(f"levels_run names an unknown level '{bad[0]}' (known: {', '.join(LEVELS)})",
                         file=file, field="levels_run")
    if rep.feasible:
        for lv in rep.levels_run:
            r = getattr(rep.levels, lv)
            if r is None:
                raise InputError(f"the report claims feasible, but level '{lv}' it ran has no result",
                                 file=file, field=f"levels.{lv}")
            if not r.feasible:
                raise InputError(f"the report claims feasible, but levels.{lv}.feasible is false",
                                 file=file, field=f"levels.{lv}.feasible")
        if "path" in rep.levels_run and (rep.path is None or not rep.path.q):
            raise InputError("the report claims a feasible path, but 'path' is missing or empty",
                             file=file, field="path")
        if "keyframes" in rep.levels_run and rep.keyframes is None:
            raise InputError("the report claims feasible keyframes, but 'keyframes' is missing",
                             file=file, field="keyframes")
    if isinstance(rep, ReportDocV2):
        _check_v2(rep, file)
        return rep
    p = rep.path
    if p is not None:
        if len(p.q) != len(p.poses):
            raise InputError(f"path: {len(p.q)} rows of q but {len(p.poses)} pose slices", file=file,
                             field="path.q")
        if p.held is not None and len(p.held) != len(p.poses):
            raise InputError(f"path: {len(p.held)} entries of held but {len(p.poses)} pose slices",
                             file=file, field="path.held")
    return rep


def _check_v2(rep: ReportDocV2, file: Any) -> None:
    """Schema 2's arrays agree in their lengths, and its moves with its names."""
    def bad(field_: str, what: str) -> InputError:
        return InputError(f"not a valid hybrid report: {field_}: {what}", file=file, field=field_)

    for lv, doc in (("keyframes", rep.keyframes), ("path", rep.path)):
        if doc is None:
            continue
        T = len(doc.q)
        widths = {len(r) for r in doc.q}
        if len(widths) > 1:
            raise bad(f"{lv}.q", f"rows of different lengths {sorted(widths)}")
        _check_objects(doc.objects, T, f"{lv}.objects", bad)
        if doc.poses is not None and len(doc.poses) != T:
            raise bad(f"{lv}.poses", f"{len(doc.poses)} pose slices for {T} rows of q")
    p = rep.path
    if p is None:
        return
    T = len(p.q)
    n = len(p.q[0]) if T else len(p.joint_names)
    if len(p.joint_names) != n:
        raise bad("path.joint_names", f"{len(p.joint_names)} names for {n} columns of q")
    if any(not 0 <= c < n for c in p.robot_dofs) or len(set(p.robot_dofs)) != len(p.robot_dofs):
        raise bad("path.robot_dofs", f"column indices must be distinct and in 0..{n - 1}")
    if len(p.held) != T:
        raise bad("path.held", f"{len(p.held)} entries for {T} rows of q")
    if sum(p.phase_steps) not in (0, T - 1):
        raise bad("path.phase_steps", f"they sum to {sum(p.phase_steps)}, the path has {T - 1} "
                                      "rows after the start")
    if p.t is not None:
        t = np.asarray(p.t, float)
        if len(t) != T:
            raise bad("path.t", f"{len(t)} time stamps for {T} rows of q")
        if T and (t[0] != 0.0 or np.any(np.diff(t) < 0)):
            raise bad("path.t", "time stamps must start at 0 and never decrease")
    for key in ("qd", "qdd"):
        v = getattr(p, key)
        if v is None:
            continue
        if p.t is None:
            raise bad(f"path.{key}", "given without time stamps (path.t)")
        if len(v) != T or any(len(r) != len(p.robot_dofs) for r in v):
            raise bad(f"path.{key}", f"expected {T} rows of {len(p.robot_dofs)} numbers (path.robot_dofs)")


def _check_objects(o: ObjectsDoc, T: int, where: str, bad: Any) -> None:
    if len(o.start) != len(o.names):
        raise bad(f"{where}.start", f"{len(o.start)} poses for {len(o.names)} names")
    if len(set(o.names)) != len(o.names):
        raise bad(f"{where}.names", "a name is listed twice")
    known = set(o.names)
    last: dict[str, int] = {}
    for k, m in enumerate(o.moves):
        a, b = m.rows
        f = f"{where}.moves.{k}"
        if m.object not in known:
            raise bad(f"{f}.object", f"'{m.object}' is not in {where}.names")
        if not 1 <= a <= b < T:
            raise bad(f"{f}.rows", f"[{a}, {b}] must satisfy 1 <= first <= last < {T}")
        if len(m.poses) != b - a + 1:
            raise bad(f"{f}.poses", f"{len(m.poses)} poses for rows {a}..{b}")
        if a <= last.get(m.object, 0):
            raise bad(f"{f}.rows", f"{m.object}'s moves overlap or are out of order")
        last[m.object] = b


def expand_objects(o: Any, T: int) -> tuple[list[str], np.ndarray]:
    """Schema 2's ``objects`` -> (names, (T, O, 7) poses per row): each object at its
    start pose, then at each move's poses, then at the last of them until its next move."""
    names = list(o.names)
    O = len(names)
    if O == 0 or T == 0:
        return names, np.zeros((T, O, 7))
    P = np.full((T, O, 7), np.nan)
    P[0] = np.asarray(o.start, float)
    idx = {n: i for i, n in enumerate(names)}
    for m in o.moves:
        a, b = m.rows
        P[a:b + 1, idx[m.object]] = np.asarray(m.poses, float)
    # forward fill: every row without a pose takes the last row before it that has one
    have = ~np.isnan(P[..., 0])  # (T, O)
    src = np.where(have, np.arange(T)[:, None], 0)
    src = np.maximum.accumulate(src, axis=0)
    return names, P[src, np.arange(O)[None, :]]


def path_poses(rep: Any, level: str = "path", file: Any = None) -> list[dict[str, np.ndarray]]:
    """Per row of ``level`` (``path`` or ``keyframes``), object name (and, where the
    report lists them, ``robot/<frame>``) -> pose: schema 1's ``poses`` as they are,
    schema 2's ``objects`` expanded. Schema 2 with ``--report-detail`` poses as well:
    those must agree with ``objects`` (else one is tampered with: refused)."""
    doc = getattr(rep, level)
    if doc is None:
        return []
    if rep.schema_ == 1:
        return [{k: np.asarray(v, float) for k, v in d.items()} for d in doc.poses]
    T = len(doc.q)
    names, P = expand_objects(doc.objects, T)
    out = [{n: P[t, i] for i, n in enumerate(names)} for t in range(T)]
    if doc.poses:
        for t, d in enumerate(doc.poses):
            for k, v in d.items():
                v = np.asarray(v, float)
                if k in out[t] and np.abs(out[t][k] - v).max() > 1e-9:
                    raise InputError(f"not a valid hybrid report: {level}.poses: row {t}: {k} is not "
                                     f"where {level}.objects puts it", file=file,
                                     field=f"{level}.poses")
                out[t].setdefault(k, v)
    return out


def check_names(rep: ReportDoc | ReportDocV2, scene: Any, file: Any = None) -> None:
    """Every object the report names is one of the scene's."""
    known = set(scene.objects)
    slice_names: list[str]
    if isinstance(rep, ReportDoc):
        slice_names = list(rep.path.poses[0]) if rep.path and rep.path.poses else []
    else:
        slice_names = [*(rep.path.objects.names if rep.path else ()),
                       *(rep.path.poses[0].keys() if rep.path and rep.path.poses else ())]
    for field_, names in (("final_poses", rep.final_poses.keys()),
                          ("path.objects" if rep.schema_ == 2 else "path.poses", slice_names),
                          ("path.held", [h for h in ((rep.path.held or []) if rep.path else []) if h])):
        for n in names:
            if not n.startswith("robot/") and n not in known:
                raise InputError(f"{field_} names '{n}', which is not an object of the scene", file=file,
                                 field=field_)
