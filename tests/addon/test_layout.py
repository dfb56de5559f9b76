"""The add-on's layout: no import cycles, operators that hold only operator classes, and the
logic modules that need no Blender import without it."""

import ast
import importlib
import os

import pytest

from conftest import ADDON, BPY_FREE, PACKAGE


def addon_modules():
    """{'operators.build': path, 'props': path, ...} for every module of addon/."""
    modules = {}
    for folder, _, files in os.walk(ADDON):
        if "_vendor" in folder or "__pycache__" in folder:
            continue
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                parts = os.path.relpath(path, ADDON)[:-3].split(os.sep)
                if parts[-1] == "__init__":
                    parts = parts[:-1]
                modules[".".join(parts)] = path
    return modules


def imports_of(name, path, modules):
    """The addon modules ``name`` imports (any import anywhere in the file, late ones included)."""
    package = name.split(".") if os.path.basename(path) == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(open(path).read())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[:len(package) - node.level + 1] if node.level > 1 else list(package)
            target = ".".join(base + ([node.module] if node.module else []))
            # "from . import x" names the package ("", never a cycle: nothing imports it) and x.
            candidates = ([target] if target else []) + \
                ["{}.{}".format(target, a.name).strip(".") for a in node.names]
            found.update(c for c in candidates if c in modules and c != name)
    return found


def find_cycle(graph):
    state = {}

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt, path + [nxt])
                if cycle:
                    return cycle
        state[node] = "done"
        return None

    for start in sorted(graph):
        if start not in state:
            cycle = visit(start, [start])
            if cycle:
                return cycle
    return None


def test_no_import_cycles():
    modules = addon_modules()
    graph = {name: imports_of(name, path, modules) for name, path in modules.items()}
    assert "collisions" in graph["props"] and "props" not in graph["collisions"]  # read right
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_the_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_operator_modules_hold_only_operator_classes():
    for name in ("boxes", "build", "collide", "cost", "pick", "preview", "report"):
        path = os.path.join(ADDON, "operators", name + ".py")
        tree = ast.parse(open(path).read())
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                pytest.fail("operators/{}.py defines the function {}(): logic belongs in its "
                            "module".format(name, node.name))
            if isinstance(node, ast.ClassDef):
                bases = [ast.unparse(b) for b in node.bases]
                assert bases == ["bpy.types.Operator"] and node.name.startswith("KDCAST_OT_"), \
                    (name, node.name, bases)


def test_each_operator_module_names_its_logic():
    """The operators' package docstring maps every operator module to a file that exists."""
    import re
    doc = ast.get_docstring(ast.parse(open(os.path.join(ADDON, "operators", "__init__.py")).read()))
    rows = [line.split() for line in doc.splitlines() if re.match(r"\s+\w+\.py\s", line)]
    named = {row[0] for row in rows}
    assert named == {"boxes.py", "build.py", "collide.py", "cost.py", "pick.py", "preview.py", "report.py"}
    for row in rows:
        for logic in re.findall(r"(\w+\.py)", " ".join(row[row.index("->") + 1:])):
            assert os.path.isfile(os.path.join(ADDON, logic)), logic


@pytest.mark.parametrize("name", BPY_FREE)
def test_logic_modules_import_without_blender(name):
    importlib.import_module("{}.{}".format(PACKAGE, name))


def test_blender_is_really_missing_here():
    with pytest.raises(ImportError):
        importlib.import_module("{}.export".format(PACKAGE))
