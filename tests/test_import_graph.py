"""The project's import graph has no cycles, and no module uses another project module's private names.

Static (ast over lerobot_uncgrasp/** and lerobot_policy_uncgrasp/**), so it sees what a run may never
reach. Every import counts, the ones inside functions and under TYPE_CHECKING too: a lazy import
only postpones a cycle (module A needs B and B needs A is still one tangle, and the order in which
they are first imported then decides whether it works). Not counted: an `if __name__ == "__main__":`
block, which runs only when the file is the program (module `__main__`). An edge goes to the module an import
names (`import a.b`, `from a.b import c`, and `a.b.c` when `c` is a submodule); the implicit
import of a module's own parent packages is not an edge, since Python runs a package's
`__init__` before any of its modules whatever they import and none of them reads names from it.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("lerobot_uncgrasp", "lerobot_policy_uncgrasp")


def project_modules() -> dict[str, tuple[Path, bool]]:
    """Dotted name -> (file, is a package)."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            modules[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return modules


def _is_main_block(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return (
        isinstance(node, ast.If)
        and isinstance(test, ast.Compare)
        and ast.unparse(test).replace("'", '"') in ('__name__ == "__main__"', '"__main__" == __name__')
    )


def _walk_without_main_blocks(tree: ast.AST):
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        stack.extend(child for child in ast.iter_child_nodes(node) if not _is_main_block(child))


def imported_names(module: str, is_package: bool, tree: ast.AST) -> list[tuple[str, list[str], int]]:
    """(module named, names imported from it, line) for every import statement anywhere in `tree`
    but under `if __name__ == "__main__":`, which runs only when the file is the program (as the
    module `__main__`), never when the module is imported."""
    out = []
    for node in _walk_without_main_blocks(tree):
        if isinstance(node, ast.Import):
            out.extend((alias.name, [], node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.append((target, [alias.name for alias in node.names], node.lineno))
    return out


def import_graph() -> dict[str, dict[str, int]]:
    """module -> {project module it imports: line of the first such import}."""
    modules = project_modules()
    graph = {}
    for module, (path, is_package) in modules.items():
        edges: dict[str, int] = {}
        for target, names, line in imported_names(module, is_package, ast.parse(path.read_text())):
            named = [target] + [f"{target}.{n}" for n in names if f"{target}.{n}" in modules]
            for t in named:
                if t in modules and t != module:
                    edges.setdefault(t, line)
        graph[module] = edges
    return graph


def strongly_connected(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """Tarjan's components of more than one module (or a module importing itself)."""
    index, low, stack, on_stack, components = {}, {}, [], set(), []
    counter = iter(range(10**9))

    def visit(v):
        index[v] = low[v] = next(counter)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return components


def test_the_finder_sees_a_cycle():
    graph = {"a": {"b": 1}, "b": {"c": 2}, "c": {"a": 3}, "d": {"a": 4}}
    assert strongly_connected(graph) == [["a", "b", "c"]]
    assert strongly_connected({"a": {"b": 1}, "b": {}}) == []


def test_the_graph_holds_the_lazy_imports():
    graph = import_graph()
    assert len(graph) > 50
    # robot/env.py imports make_robot_from_config only inside CellRobotEnv.__init__; the robot
    # modules import their drivers on connect(): function-level imports are edges here.
    assert "lerobot_uncgrasp.cell.grasp" in graph["lerobot_uncgrasp.robot.env"]
    assert "lerobot_uncgrasp.robot.calibrate" in graph["lerobot_uncgrasp.robot.franka_suction_cell"]
    assert "lerobot_uncgrasp.sim.scene" in graph["lerobot_uncgrasp.robot.franka_suction_cell_sim"]


def test_no_import_cycles():
    graph = import_graph()
    cycles = strongly_connected(graph)
    detail = [
        " <-> ".join(f"{a} (line {graph[a][b]} imports {b})" for a in c for b in c if b in graph[a]) for c in cycles
    ]
    assert cycles == [], "import cycles:\n" + "\n".join(detail)


# Private names of third-party objects that collide with a project module's own private name.
THIRD_PARTY_PRIVATE = {
    # robosuite's MjSim hands out the raw MuJoCo model only as `sim.model._model` (its own code reads
    # it so); sim/camera.py happens to call its renderer's model `_model` too.
    ("lerobot_uncgrasp.sim.arm", "task.sim.model._model"),
}


def _on_self(node: ast.Attribute) -> bool:
    value = node.value
    if isinstance(value, ast.Name) and value.id in ("self", "cls"):
        return True
    return isinstance(value, ast.Call) and isinstance(value.func, ast.Name) and value.func.id == "super"


def _defined_private_names(tree: ast.AST) -> set[str]:
    """The `_name`s a module defines: functions, classes, variables, arguments and `self._name` attributes."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) and _on_self(node):
            names.add(node.attr)  # `other._x = ...` sets someone else's private name: not a definition
        elif isinstance(node, ast.arg):
            names.add(node.arg)
    return {n for n in names if n.startswith("_") and not n.startswith("__")}


def test_no_module_uses_a_siblings_private_names():
    """`from lerobot_uncgrasp.x import _y`, or `obj._y` where `_y` is defined by another project
    module and not by this one (what belongs to third-party packages is not checked here)."""
    modules = project_modules()
    trees = {m: ast.parse(path.read_text()) for m, (path, _) in modules.items()}
    defined = {m: _defined_private_names(t) for m, t in trees.items()}
    everywhere = set().union(*defined.values())
    found = []
    for module, tree in trees.items():
        _, is_package = modules[module]
        for target, names, line in imported_names(module, is_package, tree):
            if target and target.partition(".")[0] in PACKAGES:
                found += [f"{module}:{line} imports {target}.{n}" for n in names if n.startswith("_") and not n.startswith("__")]
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")):
                continue
            if _on_self(node) or (module, ast.unparse(node)) in THIRD_PARTY_PRIVATE:
                continue
            if node.attr in everywhere and node.attr not in defined[module]:
                found.append(f"{module}:{node.lineno} uses {ast.unparse(node)}")
    assert found == [], "private names used across modules:\n" + "\n".join(found)
