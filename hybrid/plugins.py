"""One plugin mechanism for search strategies, objectives, backends and instance generators.

Why one: two registries had grown apart (one refused duplicates, one replaced
silently; one caught every exception, one only import errors; two option
parsers; two error types for one mistake). Here every kind of plugin is a
:class:`Registry` with the same rules:

- **Where names come from.** :data:`BUILTINS` (this package's own plugins: one
  list, so a source checkout whose installed metadata is stale still finds
  them), entry points of the kind's group (third-party packages declare
  ``[project.entry-points."hybrid.search"] my-search = "pkg.mod:MySearch"``),
  and :meth:`Registry.register` (scripts, tests). Entries are ``module:Attr``
  strings imported on first use only (like unified-planning's engine factory),
  so ``hybrid --help`` imports no plugin.
- **Duplicates.** A builtin name always means the builtin. Entry points of this
  distribution (``hybrid``) are ignored: the builtin list says the same, and
  stale metadata cannot contradict it. A third-party entry point that takes a
  builtin's name, or two third-party entry points that give one name different
  targets, make that name a :class:`~hybrid.errors.PluginError` naming both
  sources (the other names keep working). ``register`` refuses a known name
  with another target unless ``replace=True``; the same target again is a no-op.
- **Errors.** One type, :class:`~hybrid.errors.PluginError` (an ``InputError``:
  the CLI exits 2): an unknown name lists the known ones; a plugin that fails
  to import names its entry and the exception, never a traceback.
- **Options.** :func:`parse_options` turns ``key=value`` strings (or a mapping)
  into a plugin's options dataclass, typed by its annotations.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import types
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from importlib.metadata import EntryPoint, entry_points
from typing import Any, Literal, TypeVar, Union

from hybrid.errors import InputError, PluginError

T = TypeVar("T")

DISTRIBUTION = "hybrid"  # this package's distribution: its entry points repeat BUILTINS

# The package's own plugins, by entry-point group. The one list: pyproject.toml
# declares none of these (a third party's pyproject declares theirs).
BUILTINS: dict[str, dict[str, str]] = {
    "hybrid.search": {
        "mcts": "hybrid.search.mcts:MCTS",
        "best-first": "hybrid.search.best_first:BestFirst",
        "beam": "hybrid.search.beam:Beam",
        "mcts-parallel": "hybrid.search.mcts_parallel:ParallelMCTS",
        "fast-downward": "hybrid.search.fast_downward:FastDownward",
    },
    "hybrid.objectives": {
        "tower": "hybrid.objectives.tower:TowerObjective",
        "cup-height": "hybrid.objectives.cup:CupHeightObjective",
        "goal": "hybrid.objectives.goal:GoalObjective",
    },
    "hybrid.backends": {
        "default": "hybrid.lgp.default:DefaultBackend",
        "symbolic": "hybrid.lgp.default:SymbolicBackend",
    },
    "hybrid.instances": {
        "tower": "hybrid.scale.generated:TowerGenerator",
        "blocksworld": "hybrid.scale.generated:BlocksworldGenerator",
        "cup": "hybrid.scale.generated:CupGenerator",
    },
}


@dataclass(frozen=True)
class Kind:
    """What one registry holds: the words its messages use and where its names come from."""

    noun: str  # "search strategy"
    group: str  # the entry-point group, "hybrid.search"
    field: str  # the CLI option naming one, "--search"
    check: Callable[[str, Any], None] | None = None  # raises PluginError on a wrong object


@dataclass(frozen=True)
class Entry:
    name: str
    target: str | Any  # "module:Attr", or the object itself (registered)
    source: str  # "builtin", "entry point of <dist>", "registered"


def _installed(group: str) -> Iterable[EntryPoint]:
    return entry_points(group=group)


def _dist(ep: EntryPoint) -> str | None:
    d = getattr(ep, "dist", None)
    return None if d is None else d.metadata["Name"]


class Registry:
    """Name -> plugin for one :class:`Kind` (see the module docstring for the rules).

    An instance, not module state: tests and embedding applications can hold
    their own (``builtins={}``, ``entry_points=lambda: [...]``)."""

    def __init__(self, kind: Kind, builtins: Mapping[str, str] | None = None,
                 entry_points: Callable[[], Iterable[EntryPoint]] | None = None) -> None:
        self.kind = kind
        self._builtins = dict(BUILTINS.get(kind.group, {}) if builtins is None else builtins)
        self._ep_source = entry_points if entry_points is not None else (
            lambda: _installed(kind.group))
        self._entries: dict[str, Entry] | None = None
        self._clashes: dict[str, str] = {}  # name -> why it is refused
        self._registered: dict[str, Entry] = {}
        self._loaded: dict[str, Any] = {}

    # --- names ---------------------------------------------------------------------
    def _scan(self) -> dict[str, Entry]:
        if self._entries is not None:
            return self._entries
        out = {n: Entry(n, t, "builtin") for n, t in self._builtins.items()}
        for ep in self._ep_source():
            dist = _dist(ep)
            if dist == DISTRIBUTION:
                continue  # ours: BUILTINS is the authority
            src = f"entry point of {dist or 'an unknown distribution'}"
            old = out.get(ep.name)
            if old is None:
                out[ep.name] = Entry(ep.name, ep.value, src)
            elif old.target != ep.value:
                self._clashes[ep.name] = (
                    f"{self.kind.noun} '{ep.name}' is declared twice: {old.source} "
                    f"'{old.target}' and {src} '{ep.value}'; uninstall one of them "
                    f"or rename the entry point")
        self._entries = out
        return out

    def names(self) -> list[str]:
        return sorted((set(self._scan()) | set(self._registered)) - set(self._clashes))

    def entry(self, name: str) -> Entry:
        """Where ``name`` comes from (a PluginError listing the known names if nowhere)."""
        if name in self._registered:
            return self._registered[name]
        scanned = self._scan()
        if name in self._clashes:
            raise PluginError(self._clashes[name], field=self.kind.field)
        if name not in scanned:
            known = ", ".join(self.names()) or "(none installed)"
            raise PluginError(f"unknown {self.kind.noun} '{name}'; available: {known}",
                              field=self.kind.field)
        return scanned[name]

    # --- changes -------------------------------------------------------------------
    def register(self, name: str, target: str | Any, *, replace: bool = False) -> None:
        """Add ``target`` (a ``'module:Attr'`` string or the object) as ``name``."""
        if not isinstance(target, str) and self.kind.check is not None:
            self.kind.check(name, target)
        try:
            old = self.entry(name)
        except PluginError:
            old = None
        if old is not None and not replace and old.target is not target \
                and old.target != target:
            raise PluginError(f"{self.kind.noun} '{name}' is already registered "
                              f"({old.source} '{_label(old.target)}'); pass replace=True to "
                              "replace it", field=self.kind.field)
        self._clashes.pop(name, None)
        self._registered[name] = Entry(name, target, "registered")
        self._loaded.pop(name, None)

    # --- loading -------------------------------------------------------------------
    def get(self, name: str) -> Any:
        """The plugin object (class or factory) named ``name``, imported on first use."""
        if name in self._loaded:
            return self._loaded[name]
        e = self.entry(name)
        obj = _load(e, self.kind) if isinstance(e.target, str) else e.target
        if self.kind.check is not None:
            self.kind.check(name, obj)
        self._loaded[name] = obj
        return obj


def _label(target: Any) -> str:
    return target if isinstance(target, str) else getattr(target, "__qualname__", repr(target))


def _load(e: Entry, kind: Kind) -> Any:
    mod_name, _, attr = e.target.partition(":")
    where = f"{kind.noun} '{e.name}' ({e.source} '{e.target}')"
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise PluginError(f"{where} cannot be loaded: {type(exc).__name__}: {exc}",
                          field=kind.field) from exc
    except Exception as exc:  # a plugin's module failing at import: any error
        raise PluginError(f"{where} failed while importing '{mod_name}': "
                          f"{type(exc).__name__}: {exc}", field=kind.field) from exc
    obj: Any = mod
    for part in attr.split(".") if attr else ():
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PluginError(f"{where} cannot be loaded: module '{mod_name}' has no "
                              f"attribute '{attr}'", field=kind.field) from None
    if not attr:
        raise PluginError(f"{where} is not of the form 'module:Attr'", field=kind.field)
    return obj


# ----------------------------------------------------------------------------- the kinds


def _check_strategy(name: str, obj: Any) -> None:
    if not isinstance(obj, type) or not callable(getattr(obj, "search", None)):
        raise PluginError(f"search strategy '{name}' is not a class with a search() method: "
                          f"{obj!r}", field="--search")


def _check_callable(noun: str, field: str) -> Callable[[str, Any], None]:
    def check(name: str, obj: Any) -> None:
        if not callable(obj):
            raise PluginError(f"{noun} '{name}' is not callable: {obj!r}", field=field)
    return check


STRATEGIES = Kind("search strategy", "hybrid.search", "--search", _check_strategy)
OBJECTIVES = Kind("objective", "hybrid.objectives", "--objective",
                  _check_callable("objective", "--objective"))
BACKENDS = Kind("backend", "hybrid.backends", "backend", _check_callable("backend", "backend"))
INSTANCES = Kind("instance generator", "hybrid.instances", "--instances",
                 _check_callable("instance generator", "--instances"))


@cache
def registry(group: str) -> Registry:
    """The process-wide registry of one group (entry points read once, on first use)."""
    kinds = {k.group: k for k in (STRATEGIES, OBJECTIVES, BACKENDS, INSTANCES)}
    if group not in kinds:
        raise KeyError(group)
    return Registry(kinds[group])


def strategies() -> Registry:
    return registry(STRATEGIES.group)


def objectives() -> Registry:
    return registry(OBJECTIVES.group)


def backends() -> Registry:
    return registry(BACKENDS.group)


def instances() -> Registry:
    return registry(INSTANCES.group)


# ----------------------------------------------------------------------------- options

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    names = {type(None): "none", int: "an integer", float: "a number", bool: "a boolean",
             str: "a string"}
    return names.get(tp, getattr(tp, "__name__", str(tp)))


def _bad(where: str, tp: Any, value: Any) -> PluginError:
    return PluginError(f"{where}: expected {_type_name(tp)}, got {value!r}")


def _convert(value: Any, tp: Any, where: str) -> Any:
    """A string converted to (or a Python value checked against) a type hint."""
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = typing.get_args(tp)
        if type(None) in args and (value is None or (isinstance(value, str)
                                                    and value.strip().lower() == "none")):
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(value, a, where)
            except PluginError:
                continue
        raise _bad(where, tp, value)
    if origin is Literal:
        v = value.strip() if isinstance(value, str) else value
        if v in typing.get_args(tp):
            return v
        raise _bad(where, tp, value)
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in _TRUE | _FALSE:
            return value.strip().lower() in _TRUE
        raise PluginError(f"{where}: expected a boolean (true/false), got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, str):
            try:
                return int(value.strip())
            except ValueError:
                pass
        raise _bad(where, tp, value)
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out = float(value)
        elif isinstance(value, str):
            try:
                out = float(value.strip())
            except ValueError:
                raise _bad(where, tp, value) from None
        else:
            raise _bad(where, tp, value)
        if math.isnan(out):
            raise PluginError(f"{where}: expected a number, got NaN")
        return out
    if tp is str:
        if isinstance(value, str):
            return value
        raise _bad(where, tp, value)
    raise TypeError(f"unsupported option type {tp!r}")  # a bug in a plugin, not user input


def split_items(items: Sequence[str], field_name: str = "--search-opt") -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}`` (later items win)."""
    out: dict[str, str] = {}
    for item in items:
        if "=" not in item:
            raise PluginError(f"expected key=value, got {item!r}", field=field_name)
        key, value = item.split("=", 1)
        key = key.strip()
        if not key:
            raise PluginError(f"empty option name in {item!r}", field=field_name)
        out[key] = value
    return out


def parse_options(cls: type[T], items: Sequence[str] | Mapping[str, Any] | None = None, *,
                  owner: str = "plugin", field_name: str = "--search-opt") -> T:
    """Options dataclass ``cls`` from ``key=value`` strings or a mapping.

    Keys may use '-' for '_'. An unknown key or a bad value is a PluginError naming
    the option, what it expects and the valid options; ``cls.__post_init__``'s own
    checks run as usual (their InputError gets ``field_name`` when it has no field).
    """
    if items is None:
        raw: Mapping[str, Any] = {}
    elif isinstance(items, Mapping):
        raw = items
    else:
        raw = split_items(items, field_name)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for key in sorted(raw):
        name = str(key).replace("-", "_")
        if name not in fields:
            raise PluginError(f"unknown option '{key}' for {owner}; valid options: "
                              f"{', '.join(sorted(fields))}", field=field_name)
        try:
            kwargs[name] = _convert(raw[key], hints[name], f"option '{name}' of {owner}")
        except PluginError as e:
            e.field = field_name
            raise
    try:
        return cls(**kwargs)
    except InputError as e:
        if e.field is None:
            e.field = field_name
        raise


def options_dict(opts: Any) -> dict[str, Any]:
    return dataclasses.asdict(opts) if dataclasses.is_dataclass(opts) and not isinstance(opts, type) else {}


def describe_options(cls: type) -> list[str]:
    """One line per option: name, type, default, help (for ``--help`` texts)."""
    hints = typing.get_type_hints(cls)
    lines = []
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        default = f.default if f.default is not dataclasses.MISSING else "-"
        help_ = f.metadata.get("help", "")
        lines.append(f"{f.name} ({_type_name(hints[f.name])}, default {default!r}): {help_}")
    return lines
