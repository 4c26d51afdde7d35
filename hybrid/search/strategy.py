"""The strategy plugin contract.

A strategy is a class with a ``name``, an ``Options`` dataclass, a constructor
taking options (an ``Options`` instance, ``key=value`` strings or a mapping)
and ``search(problem) -> SearchResult``. Subclassing :class:`Strategy` is the
easy way; the registry only checks for ``search`` and ``Options``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from hybrid.search.core import SearchProblem, SearchResult
from hybrid.search.options import options_dict, parse_options


@dataclass
class NoOptions:
    pass


class Strategy:
    name: ClassVar[str] = "strategy"
    Options: ClassVar[type] = NoOptions
    # whether hybrid.plan's default patience (stop once the best stops improving) suits
    # it: a strategy whose improvements come in late bursts (beam, as it widens) says no
    patient: ClassVar[bool] = True

    def __init__(self, options: Any | Sequence[str] | Mapping[str, Any] | None = None) -> None:
        if isinstance(options, self.Options):
            self.options = options
        else:
            self.options = parse_options(self.Options, options,
                                         owner=f"search strategy '{self.name}'")

    def options_dict(self) -> dict[str, Any]:
        return options_dict(self.options)

    def search(self, problem: SearchProblem) -> SearchResult:  # pragma: no cover - abstract
        raise NotImplementedError
