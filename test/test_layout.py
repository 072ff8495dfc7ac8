"""The package's architecture, checked by walking the imports of every module (no import runs).

- ``gr_drl_ros.core`` (the mathematics) imports neither rclpy nor message packages nor any other
  part of the project, so the live node and the offline evaluator share it and it tests alone;
- ``sim_bridge`` (the world) imports nothing of ``gr_drl_ros``: the world sits below the package
  that runs it, and the two never import each other in a circle;
- the training, bag and evaluation rooms import no ROS node code;
- no function of the package is over about 80 lines, and a module over about 500 lines says
  why it stays whole (a ``Size:`` paragraph in its docstring).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "gr_drl_ros"

#: top-level names that mean "ROS": the client library and generated message packages
ROS_ROOTS = ("rclpy", "rosidl_runtime_py", "builtin_interfaces", "rosgraph_msgs", "launch", "launch_ros")


def _is_ros(module: str) -> bool:
    root = module.split(".")[0]
    return root in ROS_ROOTS or root.endswith("_msgs") or root.endswith("_interfaces")


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the import nodes inside ``if TYPE_CHECKING:`` blocks (never run)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for sub in node.body:
                for inner in ast.walk(sub):
                    out.add(id(inner))
    return out


def runtime_imports(path: Path) -> set[str]:
    """Every module a file imports at run time (also inside functions), absolute names."""
    tree = ast.parse(path.read_text(), filename=str(path))
    skip = _type_checking_nodes(tree)
    rel = path.relative_to(REPO).with_suffix("")
    pkg_parts = list(rel.parts[:-1])
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg_parts[: len(pkg_parts) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            # ``from gr_drl_ros import paths`` imports the module gr_drl_ros.paths
            found.update(f"{mod}.{alias.name}" for alias in node.names)
    return found


def _modules(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def test_walker_sees_function_level_and_relative_imports(tmp_path):
    probe = PACKAGE / "core" / "_probe_for_test.py"
    probe.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import rclpy\n"
                     "def f():\n    from gr_drl_ros.nodes import qos\n    from . import state\n")
    try:
        found = runtime_imports(probe)
    finally:
        probe.unlink()
    assert "gr_drl_ros.nodes.qos" in found and "gr_drl_ros.core.state" in found
    assert "rclpy" not in found


@pytest.mark.parametrize("path", _modules(PACKAGE / "core"), ids=lambda p: p.name)
def test_core_imports_no_ros_and_no_other_room(path):
    bad = []
    for mod in runtime_imports(path):
        if _is_ros(mod):
            bad.append(mod)
        elif mod.startswith("gr_drl_ros") and mod not in ("gr_drl_ros", "gr_drl_ros.core") \
                and not mod.startswith("gr_drl_ros.core."):
            bad.append(mod)
        elif mod.split(".")[0] == "sim_bridge":
            bad.append(mod)
    assert not bad, f"{path.relative_to(REPO)} imports {sorted(bad)}"


@pytest.mark.parametrize("path", _modules(REPO / "sim_bridge"), ids=lambda p: p.name)
def test_sim_bridge_imports_nothing_of_gr_drl_ros(path):
    bad = sorted(m for m in runtime_imports(path) if m.split(".")[0] == "gr_drl_ros" or _is_ros(m))
    assert not bad, f"{path.relative_to(REPO)} imports {bad}"


@pytest.mark.parametrize("room", ["training", "evaluation", "bags"])
def test_offline_rooms_import_no_node(room):
    for path in _modules(PACKAGE / room):
        bad = sorted(m for m in runtime_imports(path) if m.startswith("gr_drl_ros.nodes.")
                     and m.split(".")[2].endswith("_node"))
        assert not bad, f"{path.relative_to(REPO)} imports node modules {bad}"


def test_every_room_is_a_package():
    for room in ("core", "nodes", "bags", "evaluation", "training", "benchmarks"):
        assert (PACKAGE / room / "__init__.py").is_file(), room


#: the lines a function may have, and a module without a ``Size:`` paragraph ("about" 80 and 500)
MAX_FUNCTION_LINES = 85
MAX_MODULE_LINES = 520
#: modules still over the size without a reason, each with the work that splits it; an entry
#: whose module has come under the size (or got its reason) fails, so the list only shrinks
SIZE_PENDING = {
}


def _package_modules() -> list[Path]:
    return [p for root in (PACKAGE, REPO / "sim_bridge", REPO / "launch") for p in _modules(root)]


def _module_needs_reason(path: Path) -> bool:
    text = path.read_text()
    doc = ast.get_docstring(ast.parse(text)) or ""
    return len(text.splitlines()) > MAX_MODULE_LINES and "Size:" not in doc


@pytest.mark.parametrize("path", _package_modules(), ids=lambda p: str(p.relative_to(REPO)))
def test_functions_stay_short(path):
    long = [f"{node.name} ({node.end_lineno - node.lineno + 1} lines, line {node.lineno})"
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"{path.relative_to(REPO)}: functions over {MAX_FUNCTION_LINES} lines: {long}"


def test_long_modules_say_why():
    over = {str(p.relative_to(REPO)) for p in _package_modules() if _module_needs_reason(p)}
    unexplained = sorted(over - set(SIZE_PENDING))
    assert not unexplained, (f"modules over {MAX_MODULE_LINES} lines without a 'Size:' paragraph in their "
                             f"docstring: {unexplained}")
    done = sorted(set(SIZE_PENDING) - over)
    assert not done, f"no longer over the size or explained now, remove from SIZE_PENDING: {done}"
