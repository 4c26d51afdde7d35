"""The package's import rules (docs/architecture.md, "Import rules"), read from the
code itself: every ``import`` and ``from ... import`` in ``hybrid/``, lazy ones
inside functions included (those under ``if TYPE_CHECKING:`` name types only and
are left out), so a shortcut across a seam fails here."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "hybrid"

# importer (a module or package prefix) -> prefixes it must never import, and why
FORBIDDEN: dict[str, tuple[tuple[str, ...], str]] = {
    "hybrid.symbolic": (("hybrid.world", "hybrid.komo", "hybrid.lgp", "hybrid.motion", "hybrid.search",
                         "hybrid.objectives", "hybrid.api", "hybrid.viz", "hybrid.cli"),
                        "PDDL knows nothing of geometry or search"),
    "hybrid.world": (("hybrid.komo", "hybrid.lgp", "hybrid.motion", "hybrid.search", "hybrid.objectives",
                      "hybrid.api", "hybrid.viz", "hybrid.cli"),
                     "the world model is below every solver"),
    "hybrid.komo": (("hybrid.lgp", "hybrid.motion", "hybrid.search", "hybrid.objectives", "hybrid.symbolic",
                     "hybrid.api", "hybrid.viz", "hybrid.cli"),
                    "problems are data, solvers adapters: KOMO knows nothing of skeletons"),
    "hybrid.lgp.level1": (("hybrid.objectives", "hybrid.search", "hybrid.motion", "hybrid.lgp.default"),
                          "level 1 is called by objectives and the backend, never the reverse"),
    "hybrid.objectives": (("hybrid.search", "hybrid.motion", "hybrid.komo", "hybrid.lgp.default", "hybrid.api"),
                          "an objective needs no level-1 internals beyond its blocks"),
    "hybrid.motion": (("hybrid.search", "hybrid.objectives", "hybrid.api", "hybrid.viz", "hybrid.cli"),
                      "levels 2 and 3 import komo and world, never what drives them"),
    "hybrid.search": (("hybrid.komo", "hybrid.motion", "hybrid.world", "hybrid.objectives", "hybrid.api",
                       "hybrid.viz", "hybrid.cli", "hybrid.bench", "hybrid.lgp.level1"),
                      "search sees geometry only through the Backend Protocol"),
    "hybrid.validation": (("hybrid.komo", "hybrid.motion", "hybrid.lgp", "hybrid.objectives", "hybrid.search"),
                          "the validator shares no code with the solver"),
}
ONLY_CLI = ("hybrid.cli", "hybrid.bench")  # commands and benchmarks: nothing below imports them


def _module(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _runtime_nodes(tree: ast.AST):
    """Every node except those under ``if TYPE_CHECKING:`` (annotations only: naming
    a type across a seam couples no code)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and isinstance(child.test, ast.Name) and child.test.id == "TYPE_CHECKING":
                stack.extend(child.orelse)
                continue
            stack.append(child)


def _imports(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in _runtime_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
    return [(n, m) for n, m in out if m == "hybrid" or m.startswith("hybrid.")]


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


MODULES = sorted((_module(p), p) for p in PKG.rglob("*.py"))


def test_the_rules_name_real_packages():
    names = {m for m, _ in MODULES}
    for prefix in [*FORBIDDEN, *ONLY_CLI]:
        assert any(_under(n, prefix) for n in names), prefix


@pytest.mark.parametrize("importer", sorted(FORBIDDEN))
def test_import_rules(importer):
    banned, why = FORBIDDEN[importer]
    bad = [f"{p.relative_to(PKG.parent)}:{line} imports {m}"
           for mod, p in MODULES if _under(mod, importer)
           for line, m in _imports(p) if any(_under(m, b) for b in banned)]
    assert not bad, f"{why}:\n" + "\n".join(bad)


def test_commands_and_benchmarks_are_imported_by_nothing_below_them():
    bad = [f"{p.relative_to(PKG.parent)}:{line} imports {m}"
           for mod, p in MODULES if not any(_under(mod, c) for c in ONLY_CLI) and mod != "hybrid.__main__"
           for line, m in _imports(p) if any(_under(m, c) for c in ONLY_CLI)]
    assert not bad, "\n".join(bad)
