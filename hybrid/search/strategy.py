"""The strategy plugin contract.

A strategy is a class with a ``name``, an ``Options`` dataclass, a constructor
taking options (an ``Options`` instance, ``key=value`` strings or a mapping)
and ``search(problem) -> SearchResult``. Subclassing :class:`Strategy` is the
easy way; the registry (:func:`hybrid.plugins.strategies`) only checks for a
class with ``search``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, TypeVar, cast

from hybrid.plugins import Registry, options_dict, parse_options, strategies
from hybrid.search.core import SearchProblem, SearchResult


@dataclass
class NoOptions:
    pass


O = TypeVar("O")


class Strategy(Generic[O]):
    """``Strategy[BestFirstOptions]``: ``self.options`` is typed by the strategy's own options."""

    name: ClassVar[str] = "strategy"
    Options: ClassVar[type[Any]] = NoOptions
    options: O
    # whether hybrid.plan's default patience (stop once the best stops improving) suits
    # it: a strategy whose improvements come in late bursts (beam, as it widens) says no
    patient: ClassVar[bool] = True

    def __init__(self, options: Any | Sequence[str] | Mapping[str, Any] | None = None) -> None:
        if isinstance(options, self.Options):
            self.options = cast(O, options)
        else:
            self.options = cast(O, parse_options(self.Options, options,
                                                 owner=f"search strategy '{self.name}'"))

    def options_dict(self) -> dict[str, Any]:
        return options_dict(self.options)

    def search(self, problem: SearchProblem) -> SearchResult:  # pragma: no cover - abstract
        raise NotImplementedError


def get_strategy(name: str, registry: Registry | None = None) -> type:
    """The strategy class ``name`` (a PluginError listing the known names if unknown)."""
    return (registry or strategies()).get(name)


def available_strategies(registry: Registry | None = None) -> list[str]:
    return (registry or strategies()).names()


def make_strategy(name: str, options: Any | Sequence[str] | Mapping[str, Any] | None = None,
                  registry: Registry | None = None) -> Any:
    """An instance of strategy ``name`` with options (``key=value`` strings accepted)."""
    return get_strategy(name, registry)(options)
