"""The test tiers and the optional extras, read from pyproject.toml, .ci/run and the test sources.

- ``pytest -q`` is the quick tier: the ``slow`` marker is registered, markers are strict (a typo
  in a marker name is a collection error, not a test that silently joins the quick tier) and the
  default options deselect ``slow``; ``pytest -q -m slow`` (a command-line ``-m`` replaces the
  default one) runs the rest. CI runs both, and the quick tier once more in a core + dev install.
- A core + dev install (``pip install -e ".[dev]"``, no ``rl`` or ``scale`` extra) passes the
  suite: a test that imports a module of an extra, directly or through a project module that
  imports one at module level (``agents.callbacks`` imports stable_baselines3), is guarded
  before that import, in its own function or at module level, by ``pytest.importorskip`` of a
  module of the same extra or by an ``importlib.util.find_spec`` check of one.
"""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import pytest
from test_architecture import PACKAGES
from test_architecture import modules as project_sources

ROOT = Path(__file__).resolve().parents[1]

EXTRA_MODULES: dict[str, tuple[str, ...]] = {
    "rl": ("stable_baselines3", "torch", "rich", "tensorboard", "minari", "h5py", "sb3_contrib"),
    "scale": ("ray", "optuna"),
}
"""Import names of the extras' packages (h5py comes with minari[hdf5]; sb3_contrib is in no extra
and would need a guard all the same)."""

EXTRA_OF = {module: extra for extra, names in EXTRA_MODULES.items() for module in names}


def test_slow_is_a_registered_strict_marker_and_the_default_run_deselects_it(pytestconfig):
    markers = {line.split(":")[0].strip() for line in pytestconfig.getini("markers")}
    assert "slow" in markers
    addopts = pytestconfig.getini("addopts")  # split as a shell does
    assert "--strict-markers" in addopts
    assert [addopts[i + 1] for i, a in enumerate(addopts[:-1]) if a == "-m"] == ["not slow"]


def test_ci_runs_both_tiers_and_the_quick_tier_in_a_core_install():
    script = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    commands = [re.sub(r"^(\w+=\S+ )+", "", line.strip()) for line in script.splitlines()]
    assert "pytest -q" in commands and "pytest -q -m slow" in commands
    assert commands.index("pytest -q") < commands.index("pytest -q -m slow")
    assert re.search(r"""pip install [^\n]*-e "?\.\[dev\]"?""", script), "no core + dev install in .ci/run"
    assert commands.count("pytest -q") >= 2, "the quick tier is not run in the core + dev install"


def test_every_distribution_of_the_extras_has_its_import_name_listed():
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "optional-dependencies"
    ]
    for extra, listed in EXTRA_MODULES.items():
        names = {re.split(r"[\[<>=!~ ]", req, maxsplit=1)[0].replace("-", "_") for req in extras[extra]}
        assert names <= set(listed), f"extra {extra!r}: {sorted(names - set(listed))} not in EXTRA_MODULES"


def _module_level_nodes(t: ast.Module):
    """The nodes run on import: everything outside function bodies."""
    work = list(t.body)
    while work:
        node = work.pop()
        yield node
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            work.extend(ast.iter_child_nodes(node))


def _targets(node: ast.Import | ast.ImportFrom) -> list[str]:
    """The dotted modules an import statement may load (and, through them, their parents)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level or not node.module:
        return []
    return [node.module, *(f"{node.module}.{a.name}" for a in node.names)]


def _parents(dotted: str) -> list[str]:
    parts = dotted.split(".")
    return [".".join(parts[: i + 1]) for i in range(len(parts))]




@cache
def _loads(module: str) -> tuple[frozenset[str], frozenset[str]]:
    """(project modules, extras) that the module-level imports of project module ``module`` name."""
    t = ast.parse(project_sources()[module].read_text(encoding="utf-8"))
    mods, extras = set(), set()
    for node in _module_level_nodes(t):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            for target in _targets(node):
                root = target.split(".")[0]
                if root in EXTRA_OF:
                    extras.add(EXTRA_OF[root])
                elif root in PACKAGES:
                    mods.update(m for m in _parents(target) if m in project_sources())
    return frozenset(mods), frozenset(extras)


@cache
def extras_of_target(target: str) -> frozenset[str]:
    """The extras that importing ``target`` needs: an extra's module itself or a project module
    whose module-level imports load one (transitively, parents included)."""
    root = target.split(".")[0]
    if root in EXTRA_OF:
        return frozenset({EXTRA_OF[root]})
    todo = [m for m in _parents(target) if m in project_sources()] if root in PACKAGES else []
    seen, needed = set(todo), set()
    while todo:
        mods, extras = _loads(todo.pop())
        needed |= extras
        todo.extend(mods - seen)
        seen |= mods
    return frozenset(needed)


@cache
def _needing_names() -> frozenset[str]:
    """The extras' modules and the project modules that need one on import."""
    return frozenset(EXTRA_OF) | {m for m in project_sources() if extras_of_target(m)}


def _name(node: ast.AST) -> str | None:
    """The last part of a (dotted) name: ``pytest.importorskip`` → ``importorskip``."""
    return node.attr if isinstance(node, ast.Attribute) else node.id if isinstance(node, ast.Name) else None


def _guards(t: ast.Module) -> dict[int, list[tuple[int, str]]]:
    """id(scope) → (line, extra) of each ``importorskip("m")`` / ``find_spec("m")`` of an extra's
    module in that scope (the module, or a function: its nested functions are scopes of their own)."""
    out: dict[int, list[tuple[int, str]]] = {}

    def visit(node: ast.AST, scope: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            inner = child if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else scope
            if (
                isinstance(child, ast.Call)
                and child.args
                and isinstance(child.args[0], ast.Constant)
                and isinstance(child.args[0].value, str)
                and _name(child.func) in ("importorskip", "find_spec")
            ):
                root = child.args[0].value.split(".")[0]
                if root in EXTRA_OF:
                    out.setdefault(id(scope), []).append((child.lineno, EXTRA_OF[root]))
            visit(child, inner)

    visit(t, t)
    return out


def unguarded_imports(path: Path) -> list[str]:
    """``file:line: import`` of each import of an extra's module (direct, or through a project
    module) with no guard before it in its own scope or an enclosing one."""
    text = path.read_text(encoding="utf-8")
    if not any(name in text for name in _needing_names()):
        return []
    t = ast.parse(text)
    guards, found = _guards(t), []

    def visit(node: ast.AST, chain: tuple[ast.AST, ...]) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _name(child.test) == "TYPE_CHECKING":
                continue
            inner = (*chain, child) if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else chain
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                needed = set().union(*(extras_of_target(t) for t in _targets(child)))
                have = {
                    extra
                    for scope in chain
                    for line, extra in guards.get(id(scope), ())
                    if line < child.lineno
                }
                if needed - have:
                    found.append(
                        f"{path.name}:{child.lineno}: {ast.unparse(child)} "
                        f"(needs the {'/'.join(sorted(needed - have))} extra)"
                    )
            visit(child, inner)

    visit(t, (t,))
    return found


def test_the_scan_finds_direct_and_indirect_imports_and_their_guards(tmp_path):
    source = tmp_path / "test_example.py"
    source.write_text(
        "import pytest\n"
        "def test_a():\n    from stable_baselines3 import PPO\n"
        "def test_b():\n    pytest.importorskip('stable_baselines3')\n    import torch\n"
        "def test_c():\n    import agents.callbacks\n"
        "def test_d():\n    pytest.importorskip('ray')\n    import torch\n"
        "def test_e():\n    if importlib.util.find_spec('optuna'):\n        import optuna\n",
        encoding="utf-8",
    )
    assert [line.split(": ")[0] for line in unguarded_imports(source)] == [
        "test_example.py:3",
        "test_example.py:8",
        "test_example.py:11",
    ]
    assert extras_of_target("agents.callbacks.EtaCallback") == {"rl"}
    assert extras_of_target("hubev_gym") == extras_of_target("agents.train") == set()


def test_every_import_of_an_extra_in_the_tests_is_guarded():
    sources = sorted((ROOT / "tests").glob("test_*.py")) + [ROOT / "tests" / "conftest.py"]
    found = [line for path in sources for line in unguarded_imports(path)]
    assert not found, (
        "imports of an optional extra that a core + dev install fails on: put "
        "pytest.importorskip('<module>') before each\n" + "\n".join(found)
    )
