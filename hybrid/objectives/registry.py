"""Objective plugins: the ``hybrid.objectives`` entry-point group plus explicit
registration, loaded lazily (unified-planning's engine factory, with entry
points): names map to ``module:Class`` strings and nothing is imported until
an objective is asked for by name.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping
from functools import lru_cache
from importlib.metadata import entry_points
from typing import Any

from hybrid.errors import PluginError

GROUP = "hybrid.objectives"
BUILTIN = {
    "tower": "hybrid.objectives.tower:TowerObjective",
    "cup-height": "hybrid.objectives.cup:CupHeightObjective",
}


class ObjectiveRegistry:
    """Name -> factory. An instance, not module state: tests and embedding
    applications can hold their own."""

    def __init__(self, use_entry_points: bool = True):
        self._targets: dict[str, str | Callable[..., Any]] = dict(BUILTIN)
        if use_entry_points:
            for ep in entry_points(group=GROUP):
                self._targets.setdefault(ep.name, ep.value)

    def register(self, name: str, target: str | Callable[..., Any]) -> None:
        """Add an objective: a ``'module:Class'`` string or a callable taking options."""
        self._targets[name] = target

    def available(self) -> list[str]:
        return sorted(self._targets)

    def create(self, name: str, params: Mapping[str, Any] | None = None) -> Any:
        """Instantiate objective ``name`` with options ``params`` (strings are fine)."""
        if name not in self._targets:
            raise PluginError(
                f"unknown objective '{name}'; available: {', '.join(self.available())}",
                field="objective",
            )
        target = self._targets[name]
        if isinstance(target, str):
            mod, _, attr = target.partition(":")
            try:
                target = getattr(importlib.import_module(mod), attr)
            except (ImportError, AttributeError) as exc:
                raise PluginError(f"objective '{name}' ({target}) cannot be loaded: {exc}",
                                  field="objective") from exc
        return target(**dict(params or {}))


@lru_cache(maxsize=1)
def default_registry() -> ObjectiveRegistry:
    """The registry of installed objectives (read from metadata once, on first use)."""
    return ObjectiveRegistry()


def get_objective(name: str, params: Mapping[str, Any] | None = None) -> Any:
    return default_registry().create(name, params)


def available_objectives() -> list[str]:
    return default_registry().available()


def _convert(value: Any, typ: Any, key: str, owner: str) -> Any:
    if not isinstance(value, str):
        return value
    t = typ if isinstance(typ, type) else {"float": float, "int": int, "bool": bool, "str": str}.get(str(typ), str)
    try:
        if t is bool:
            low = value.strip().lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError(value)
        return t(value)
    except ValueError:
        raise PluginError(f"objective '{owner}': option '{key}' expects {getattr(t, '__name__', t)}, got '{value}'",
                          field=f"objective-opt {key}") from None


def parse_params(cls: type, options: Mapping[str, Any], owner: str) -> Any:
    """Options dict (e.g. from ``--objective-opt key=value``) -> dataclass ``cls``;
    an unknown key raises :class:`PluginError` listing the known ones."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kw = {}
    for k, v in options.items():
        key = k.replace("-", "_")
        if key not in fields:
            raise PluginError(f"objective '{owner}' has no option '{k}'; options: {', '.join(sorted(fields))}",
                              field=f"objective-opt {k}")
        kw[key] = _convert(v, fields[key].type, k, owner)
    return cls(**kw)
