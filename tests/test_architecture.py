"""The package's structure, read from its source (docs/design.md §2, "Layers"): the import graph of
``hubev_gym``, ``agents`` and ``baselines`` has no circle and at most one import from a lower
layer up to a higher one; no module reads another's private names; no function is longer than
60 lines; ``import hubev_gym`` reads no configuration file.

An import counts wherever it stands (module level or inside a function), except under
``if TYPE_CHECKING:``; ``import_module`` strings (entry points, the family discovery) are not
imports of the importer.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hubev_gym", "agents", "baselines")

LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("hubev_gym._numba", "hubev_gym._lazy", "hubev_gym.detmath", "hubev_gym.status",
                    "hubev_gym.slots", "hubev_gym.extras", "hubev_gym.text_tables", "hubev_gym.config",
                    "hubev_gym.context")),
    ("physics", ("hubev_gym.plant", "hubev_gym.control", "hubev_gym.maneuvers", "hubev_gym.metrics",
                 "hubev_gym.criteria", "hubev_gym.actions")),
    ("loop", ("hubev_gym.loop_stages", "hubev_gym.simulation", "hubev_gym.loop_batch")),
    ("policies", ("hubev_gym.policy", "hubev_gym.registry", "baselines")),
    ("envs", ("hubev_gym.envs", "hubev_gym")),
    ("tools", ("hubev_gym.tools",)),
    ("families", ("hubev_gym.families",)),
    ("agents", ("agents",)),
    ("cli", ("hubev_gym.cli",)),
)
"""Bottom to top: a module belongs to the layer of its longest matching prefix."""

UPWARD_ALLOWED = 1
MAX_FUNCTION_LINES = 60
# private names of other libraries' objects that their APIs document or require
FOREIGN_PRIVATE = {"_fields", "_make", "_replace", "_asdict", "_cache", "_locator_classes", "_predict",
                   "_custom_logger", "_init_callback", "_on_step", "_exit"}


@cache
def modules() -> dict[str, Path]:
    """Dotted module name → source file."""
    found = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            found[".".join(parts)] = path
    return found


@cache
def tree(name: str) -> ast.Module:
    return ast.parse(modules()[name].read_text(encoding="utf-8"))


def _owner(dotted: str) -> str | None:
    """The module that defines ``dotted`` (a module or a name in one)."""
    while dotted and dotted not in modules():
        dotted = dotted.rpartition(".")[0]
    return dotted or None


def _type_checking_nodes(t: ast.Module) -> set[int]:
    skip = set()
    for node in ast.walk(t):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for n in ast.walk(node))
    return skip


@cache
def imports() -> dict[str, frozenset[str]]:
    """Module → the project modules it imports."""
    graph = {}
    for name in modules():
        t, out = tree(name), set()
        skip = _type_checking_nodes(t)
        for node in ast.walk(t):
            if id(node) in skip:
                continue
            if isinstance(node, ast.Import):
                out.update(_owner(a.name) for a in node.names if a.name.split(".")[0] in PACKAGES)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                    and node.module.split(".")[0] in PACKAGES:
                for a in node.names:
                    full = f"{node.module}.{a.name}"
                    out.add(full if full in modules() else _owner(node.module))
        out.discard(None)
        out.discard(name)
        graph[name] = frozenset(out)
    return graph


def layer(name: str) -> int:
    best = (-1, -1)
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (name == p or name.startswith(p + ".")) and len(p) > best[1]:
                best = (i, len(p))
    assert best[0] >= 0, f"module {name} is in no layer of LAYERS: add it"
    return best[0]


def _circles(graph: dict[str, frozenset[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_the_import_graph_has_no_circle():
    assert _circles(dict(imports())) == []


def test_the_circle_finder_finds_one():
    assert _circles({"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset({"a"}), "d": frozenset()}) \
        == [["a", "b", "c"]]


def test_imports_run_down_the_layers():
    up = sorted(f"{m} ({LAYERS[layer(m)][0]}) -> {t} ({LAYERS[layer(t)][0]})"
                for m, targets in imports().items() for t in targets if layer(t) > layer(m))
    assert len(up) <= UPWARD_ALLOWED, "imports from a lower layer up:\n" + "\n".join(up)


def _private_reads(name: str) -> list[str]:
    found = []
    for node in ast.walk(tree(name)):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            owner = node.value
            if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                continue
            if isinstance(owner, ast.Call) and ast.unparse(owner.func) == "super":
                continue
            if node.attr not in FOREIGN_PRIVATE:
                found.append(f"{name}:{node.lineno} {ast.unparse(node)}")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in PACKAGES:
            found += [f"{name}:{node.lineno} from {node.module} import {a.name}"
                      for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
    return found


def test_no_module_reads_another_ones_private_names():
    found = [r for name in modules() for r in _private_reads(name)]
    assert found == [], "private names read from outside:\n" + "\n".join(found)


def test_no_function_is_longer_than_60_lines():
    long = [f"{name}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for name in modules() for node in ast.walk(tree(name))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]
    assert long == [], "\n".join(long)


IMPORT_PROBE = """
import sys
opened = []
sys.addaudithook(lambda event, args: opened.append(str(args[0])) if event == "open" else None)
import gymnasium as gym
import hubev_gym
spec = gym.spec("HubEV-DLC-LowMu-v0")
heavy = sorted(m for m in ("numba", "piqp", "torch", "yaml", "scipy", "matplotlib", "hubev_gym.simulation",
                           "hubev_gym.plant.vehicle", "hubev_gym.envs.hubev_env") if m in sys.modules)
configs = sorted(p for p in opened if p.endswith((".yaml", ".yml", ".npz")))
print(heavy, configs)
"""


def test_import_loads_no_engine_and_reads_no_config_file():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-c", IMPORT_PROBE], env=env, capture_output=True, text=True,
                         timeout=300, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[] []", run.stdout
