"""The package layout (docs/architecture.md §2): no import circles, no module past ~400 lines,
and every method subpackage of a study holds the same role names.

The import graph is read from the source (ast), not by importing it: every `import` and
`from ... import` anywhere in a module counts, those inside functions too, because a lazy
import is still a dependency a reader has to follow.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "cbtools"
MAX_LINES = 400
STUDIES = ("pose", "lfd", "ctrl")


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules(root: Path = ROOT) -> dict[str, Path]:
    return {module_name(p, root): p for p in sorted(root.rglob("*.py"))}


def imported(path: Path, name: str, known: set[str]) -> set[str]:
    """The cbtools modules that `name` (at `path`) imports, resolved to modules in `known`."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{a.name}" for a in node.names]
        for target in targets:
            # `from pkg import mod` depends on the module (Python runs pkg/__init__ first, but
            # a package importing its own modules is not a circle); `from mod import func`
            # depends on mod.
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name and target.startswith("cbtools"):
                found.add(target)
    return found


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    mods = modules(root)
    known = set(mods)
    graph = {name: imported(path, name, known) for name, path in mods.items()}
    # A package's __init__ runs before any of its modules; a module importing its own
    # package (to reach a sibling) is not a circle through __init__ unless __init__ imports.
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as [a, b, ..., a], or None (iterative DFS, deterministic order)."""
    state: dict[str, int] = {}
    for start in sorted(graph):
        if state.get(start):
            continue
        stack = [(start, iter(sorted(graph[start])))]
        path = [start]
        state[start] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                state[node] = 2
                stack.pop()
                path.pop()
            elif state.get(child) == 1:
                return path[path.index(child):] + [child]
            elif not state.get(child):
                state[child] = 1
                path.append(child)
                stack.append((child, iter(sorted(graph.get(child, ())))))
    return None


def test_the_cycle_finder_finds_a_planted_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycle(graph) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_the_graph_sees_lazy_and_relative_imports(tmp_path):
    pkg = tmp_path / "cbtools" / "x"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from cbtools.x.b import g\n    return g\n")
    (pkg / "b.py").write_text("from . import a\n")
    graph = import_graph(tmp_path / "cbtools")
    assert graph["cbtools.x.a"] == {"cbtools.x.b"}
    assert graph["cbtools.x.b"] == {"cbtools.x.a"}


def test_no_import_circles():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_lfd_never_imports_ctrl():
    """The tables read CTRL's trial and translation logs, not its code."""
    graph = import_graph()
    bad = sorted(f"{m} -> {t}" for m, ts in graph.items() if m.startswith("cbtools.lfd")
                 for t in ts if t.startswith("cbtools.ctrl"))
    assert not bad, "lfd imports ctrl: " + "; ".join(bad)


@pytest.mark.parametrize("path", sorted(ROOT.rglob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_module_size(path):
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_LINES, f"{path.relative_to(ROOT.parent)} has {lines} lines (at most {MAX_LINES})"


def test_study_subpackages_share_role_names():
    """Each method subpackage of a study has config.py and stages.py; the study itself keeps
    only its shared modules and commands.py, no stages of its own."""
    for study in STUDIES:
        base = ROOT / study
        assert not (base / "stages.py").exists(), f"{study}/stages.py: stages live in methods"
        assert not list(base.glob("stages_*.py")), f"{study}: stages_*.py left at the top"
        methods = [p for p in base.iterdir() if (p / "__init__.py").exists()]
        assert methods, f"cbtools/{study} has no method subpackages"
        for method in methods:
            for role in ("config.py", "stages.py"):
                assert (method / role).exists(), f"cbtools/{study}/{method.name}/{role} is missing"


def test_no_method_imports_another_methods_stages():
    """A stages.py is an adapter, reached through discovery (and its own study's commands);
    what another method needs from it belongs in that method's logio.py or core."""
    graph = import_graph()
    bad = []
    for module, targets in graph.items():
        for target in targets:
            if not target.endswith(".stages") or module == "cbtools.stage":
                continue
            owner = target.rpartition(".")[0]
            if not (module.startswith(owner + ".") or module == owner
                    or module == owner.rpartition(".")[0] + ".commands"):
                bad.append(f"{module} -> {target}")
    assert not bad, "stages imported across methods: " + "; ".join(sorted(bad))
