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
"""

from __future__ import annotations

from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    StrictBool,
    StrictInt,
    StrictStr,
    ValidationError,
    conlist,
)
from pydantic.types import FiniteFloat

from hybrid.errors import InputError

LEVELS = ("end", "keyframes", "path")
Pose = conlist(FiniteFloat, min_length=7, max_length=7)  # x y z qw qx qy qz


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


class ReportDoc(_Model):
    schema_: StrictInt
    plan: list[StrictStr]
    feasible: StrictBool
    objective: FiniteFloat | None
    levels: Levels
    levels_run: list[StrictStr]
    final_poses: dict[str, Pose]
    keyframes: KeyframesDoc | None
    path: PathDoc | None
    inputs: dict[str, Any] = {}


def check_report(doc: Any, file: Any = None) -> ReportDoc:
    """The report as data, or :class:`InputError` with the first problem."""
    if not isinstance(doc, dict):
        raise InputError("a report is a JSON object", file=file)
    data = dict(doc)
    if "schema" in data:
        data["schema_"] = data.pop("schema")
    try:
        rep = ReportDoc.model_validate(data)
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
        if "path" in rep.levels_run and (rep.path is None or not rep.path.poses):
            raise InputError("the report claims a feasible path, but 'path' is missing or empty",
                             file=file, field="path")
        if "keyframes" in rep.levels_run and rep.keyframes is None:
            raise InputError("the report claims feasible keyframes, but 'keyframes' is missing",
                             file=file, field="keyframes")
    p = rep.path
    if p is not None:
        if len(p.q) != len(p.poses):
            raise InputError(f"path: {len(p.q)} rows of q but {len(p.poses)} pose slices", file=file,
                             field="path.q")
        if p.held is not None and len(p.held) != len(p.poses):
            raise InputError(f"path: {len(p.held)} entries of held but {len(p.poses)} pose slices",
                             file=file, field="path.held")
    return rep


def check_names(rep: ReportDoc, scene: Any, file: Any = None) -> None:
    """Every object the report names is one of the scene's."""
    known = set(scene.objects)
    for field_, names in (("final_poses", rep.final_poses.keys()),
                          ("path.poses", (rep.path.poses[0].keys() if rep.path and rep.path.poses else ())),
                          ("path.held", [h for h in ((rep.path.held or []) if rep.path else []) if h])):
        for n in names:
            if not n.startswith("robot/") and n not in known:
                raise InputError(f"{field_} names '{n}', which is not an object of the scene", file=file,
                                 field=field_)
