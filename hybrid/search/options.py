"""Typed strategy options, settable from the CLI's ``--search-opt key=value`` strings.

Each strategy declares a dataclass of options; this module turns strings (or a
mapping from a config file) into an instance, checking names and types so a
typo is one clear :class:`InputError` naming the option and what it expects,
never a silently ignored setting. ``field(metadata={"help": ...})`` documents
an option; :func:`describe_options` lists them for ``--help`` texts.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, Literal, TypeVar, Union

from hybrid.errors import InputError

T = TypeVar("T")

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


def _convert(value: Any, tp: Any, where: str) -> Any:
    """Convert a string (or check a Python value) against a type hint."""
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
            except InputError:
                continue
        raise InputError(f"{where}: expected {_type_name(tp)}, got {value!r}")
    if origin is Literal:
        choices = typing.get_args(tp)
        v = value.strip() if isinstance(value, str) else value
        if v in choices:
            return v
        raise InputError(f"{where}: expected {_type_name(tp)}, got {value!r}")
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in _TRUE | _FALSE:
            return value.strip().lower() in _TRUE
        raise InputError(f"{where}: expected a boolean (true/false), got {value!r}")
    if tp is int:
        if isinstance(value, bool):
            raise InputError(f"{where}: expected an integer, got {value!r}")
        if isinstance(value, int):
            return value
        if isinstance(value, str):
            try:
                return int(value.strip())
            except ValueError:
                pass
        raise InputError(f"{where}: expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out = float(value)
        elif isinstance(value, str):
            try:
                out = float(value.strip())
            except ValueError:
                raise InputError(f"{where}: expected a number, got {value!r}") from None
        else:
            raise InputError(f"{where}: expected a number, got {value!r}")
        if math.isnan(out):
            raise InputError(f"{where}: expected a number, got NaN")
        return out
    if tp is str:
        if isinstance(value, str):
            return value
        raise InputError(f"{where}: expected a string, got {value!r}")
    raise TypeError(f"unsupported option type {tp!r}")  # a bug in a strategy, not user input


def split_items(items: Sequence[str], field_name: str = "--search-opt") -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}`` (later items win)."""
    out: dict[str, str] = {}
    for item in items:
        if "=" not in item:
            raise InputError(f"expected key=value, got {item!r}", field=field_name)
        key, value = item.split("=", 1)
        key = key.strip()
        if not key:
            raise InputError(f"empty option name in {item!r}", field=field_name)
        out[key] = value
    return out


def parse_options(cls: type[T], items: Sequence[str] | Mapping[str, Any] | None = None, *,
                  owner: str = "strategy", field_name: str = "--search-opt") -> T:
    """Build options dataclass ``cls`` from ``key=value`` strings or a mapping.

    Keys may use '-' for '_'. Unknown keys and bad values raise InputError naming
    the valid options; checks in ``cls.__post_init__`` run as usual.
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
        name = key.replace("-", "_")
        if name not in fields:
            raise InputError(f"unknown option '{key}' for {owner}; valid options: "
                             f"{', '.join(sorted(fields))}", field=field_name)
        try:
            kwargs[name] = _convert(raw[key], hints[name], f"option '{name}' of {owner}")
        except InputError as e:
            e.field = field_name
            raise
    try:
        return cls(**kwargs)
    except InputError as e:
        if e.field is None:
            e.field = field_name
        raise


def options_dict(opts: Any) -> dict[str, Any]:
    return dataclasses.asdict(opts) if dataclasses.is_dataclass(opts) else {}


def describe_options(cls: type) -> list[str]:
    """One line per option: name, type, default, help."""
    hints = typing.get_type_hints(cls)
    lines = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else "-"
        help_ = f.metadata.get("help", "")
        lines.append(f"{f.name} ({_type_name(hints[f.name])}, default {default!r}): {help_}")
    return lines
