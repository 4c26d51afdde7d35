"""Objectives by name: :mod:`hybrid.plugins`' ``hybrid.objectives`` registry, and
which objective a problem gets when none is named.

``get_objective(name, options)`` builds one (options as keyword arguments of
its constructor; strings from ``--objective-opt key=value`` are converted by
:func:`parse_params` against the objective's options dataclass).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, TypeVar

from hybrid.plugins import OBJECTIVES, Registry, objectives, parse_options

T = TypeVar("T")

# What a geometric problem whose domain declares no objective gets: its PDDL goal,
# reached with a stable end state by the cheapest plan (hybrid.objectives.goal).
UNDECLARED = "goal"


class ObjectiveRegistry(Registry):
    """A registry of objectives of its own (tests, embedding applications); the names
    ``available``/``create`` read as they did before the common registry."""

    def __init__(self, use_entry_points: bool = True) -> None:
        super().__init__(OBJECTIVES, entry_points=None if use_entry_points else (lambda: ()))

    def available(self) -> list[str]:
        return self.names()

    def create(self, name: str, params: Mapping[str, Any] | None = None) -> Any:
        return create(name, params, self)


def default_registry() -> Registry:
    """The process-wide objective registry."""
    return objectives()


def create(name: str, params: Mapping[str, Any] | None = None,
           registry: Registry | None = None) -> Any:
    """Instantiate objective ``name`` with options ``params`` (strings are fine)."""
    return (registry or objectives()).get(name)(**dict(params or {}))


def get_objective(name: str, params: Mapping[str, Any] | None = None) -> Any:
    return create(name, params)


def available_objectives() -> list[str]:
    return objectives().names()


def default_objective(declared: str | None, geometric: bool) -> str | None:
    """The objective of a problem given none by name: the domain's ``;; hybrid:
    objective NAME`` declaration; else, with a scene, :data:`UNDECLARED`; plain
    PDDL (no scene) has none: its goal is the objective (shortest plan)."""
    if not geometric:
        return None
    return declared or UNDECLARED


def parse_params(cls: type[T], options: Mapping[str, Any], owner: str) -> T:
    """Options mapping (e.g. from ``--objective-opt key=value``) -> dataclass ``cls``
    (:func:`hybrid.plugins.parse_options`)."""
    return parse_options(cls, options, owner=f"objective '{owner}'", field_name="--objective-opt")
