"""Search strategies by name, fed by the entry-point group ``hybrid.search``.

A third-party package adds a strategy by declaring, in its pyproject.toml,
``[project.entry-points."hybrid.search"] my-search = "pkg.module:MySearch"``;
nothing here changes. Entry points are listed lazily and a class is imported
only when asked for (like unified-planning's engine factory), so ``hybrid
--help`` never imports every strategy. Scripts and tests may also
:meth:`StrategyRegistry.register` a class directly. An unknown name is a
:class:`PluginError` that lists the known ones.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from functools import lru_cache
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from hybrid.errors import PluginError

GROUP = "hybrid.search"


def _installed_entry_points() -> Iterable[EntryPoint]:
    return entry_points(group=GROUP)


class StrategyRegistry:
    """Name -> strategy class, from entry points plus explicit registrations."""

    def __init__(self, entry_points: Callable[[], Iterable[EntryPoint]] | None
                 = _installed_entry_points) -> None:
        self._ep_source = entry_points
        self._eps: dict[str, EntryPoint] | None = None
        self._explicit: dict[str, type] = {}
        self._loaded: dict[str, type] = {}

    def _entry_points(self) -> dict[str, EntryPoint]:
        if self._eps is None:
            eps: dict[str, EntryPoint] = {}
            for ep in (self._ep_source() if self._ep_source else ()):
                eps.setdefault(ep.name, ep)  # first on sys.path wins, as for imports
            self._eps = eps
        return self._eps

    def register(self, name: str, cls: type, *, replace: bool = False) -> None:
        if not replace and name in self.names():
            raise PluginError(f"search strategy '{name}' is already registered")
        _check_strategy(name, cls)
        self._explicit[name] = cls
        self._loaded.pop(name, None)

    def names(self) -> list[str]:
        return sorted(set(self._explicit) | set(self._entry_points()))

    def get(self, name: str) -> type:
        if name in self._explicit:
            return self._explicit[name]
        if name in self._loaded:
            return self._loaded[name]
        ep = self._entry_points().get(name)
        if ep is None:
            avail = ", ".join(self.names()) or "(none installed)"
            raise PluginError(f"unknown search strategy '{name}'; available: {avail}",
                              field="--search")
        try:
            cls = ep.load()
        except Exception as exc:  # a broken plugin must not crash the CLI with a traceback
            raise PluginError(f"search strategy '{name}' ({ep.value}) failed to load: "
                              f"{type(exc).__name__}: {exc}", field="--search") from exc
        _check_strategy(name, cls)
        self._loaded[name] = cls
        return cls

    def create(self, name: str, options: Any | Sequence[str] | Mapping[str, Any] | None = None
               ) -> Any:
        """An instance of strategy ``name`` with options (strings ``key=value`` accepted)."""
        return self.get(name)(options)


def _check_strategy(name: str, cls: Any) -> None:
    if not isinstance(cls, type) or not callable(getattr(cls, "search", None)):
        raise PluginError(f"search strategy '{name}' is not a class with a search() method: "
                          f"{cls!r}",
                          field="--search")


@lru_cache(maxsize=1)
def default_registry() -> StrategyRegistry:
    """The process-wide registry of installed strategies (entry points)."""
    return StrategyRegistry()


def get_strategy(name: str) -> type:
    return default_registry().get(name)


def available_strategies() -> list[str]:
    return default_registry().names()


def make_strategy(name: str, options: Any | Sequence[str] | Mapping[str, Any] | None = None) -> Any:
    return default_registry().create(name, options)
