"""The package's layers run one way (docs/method.md, "Package layout" in the README).

    model -> kinematics -> certify -> uncertainty -> analysis, report
          -> workspace -> messages -> replay -> ros -> cli

Every import in ``cdpr_accuracy/`` (function-local ones included) is read from the
source with ``ast``. A module may import modules of its own layer or of a lower
one, never of a higher one; no import cycle between modules; no
``from module import _private`` (nor ``module._private``) across modules; rclpy
and ROS interface packages only under ``ros/``. The checker itself is tested on
small synthetic trees, one per rule, so that a checker that stopped seeing
violations would fail here.
"""

from __future__ import annotations

import ast
import pathlib
from dataclasses import dataclass

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = "cdpr_accuracy"

# first component below the package -> rank; the package's __init__ is on top
LAYERS: dict[str, int] = {
    "model": 0, "kinematics": 1, "certify": 2, "uncertainty": 3,
    "analysis": 4, "report": 4,
    "workspace": 5, "messages": 6, "replay": 7, "ros": 8, "cli": 9,
    "__init__": 10, "__main__": 10,
}
ROS_ONLY = ("ros",)
ROS_MODULES = ("rclpy", "rosidl", "builtin_interfaces", "rcl_interfaces", "launch",
               "launch_ros", "ament_index_python")


@dataclass(frozen=True)
class Import:
    """One import statement: ``source`` imports ``target`` (dotted module names)."""

    source: str
    target: str
    line: int
    names: tuple[str, ...] = ()
    typing_only: bool = False       # under ``if TYPE_CHECKING:``


def module_name(root: pathlib.Path, path: pathlib.Path) -> str:
    """Dotted name of a source file below ``root`` (the folder holding the package)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def collect(root: pathlib.Path, package: str = PACKAGE) -> tuple[set[str], list[Import]]:
    """All modules of ``package`` below ``root`` and every import in them."""
    files = sorted((root / package).rglob("*.py"))
    modules = {module_name(root, f) for f in files}
    imports: list[Import] = []
    for f in files:
        mod = module_name(root, f)
        is_pkg = f.name == "__init__.py"
        tree = ast.parse(f.read_text(), filename=str(f))
        typing_lines = {n.lineno for block in ast.walk(tree)
                        if isinstance(block, ast.If) and _is_type_checking(block.test)
                        for stmt in block.body for n in ast.walk(stmt) if hasattr(n, "lineno")}
        for node in ast.walk(tree):
            typing_only = getattr(node, "lineno", 0) in typing_lines
            if isinstance(node, ast.Import):
                imports += [Import(mod, a.name, node.lineno, (), typing_only)
                            for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                target = _from_target(node, mod, is_pkg)
                names = tuple(a.name for a in node.names)
                # `from pkg import submodule` imports the submodule
                subs = [n for n in names if f"{target}.{n}" in modules]
                rest = tuple(n for n in names if f"{target}.{n}" not in modules)
                imports += [Import(mod, f"{target}.{n}", node.lineno, (), typing_only)
                            for n in subs]
                if rest or not subs:
                    imports.append(Import(mod, target, node.lineno, rest, typing_only))
    return modules, imports


def _from_target(node: ast.ImportFrom, mod: str, is_pkg: bool) -> str:
    """The absolute module a ``from ... import`` in module ``mod`` reads from."""
    if not node.level:
        return node.module or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[:len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _is_type_checking(test: ast.expr) -> bool:
    return ((isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
            or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


def layer(module: str, package: str = PACKAGE) -> str:
    """The layer of a module: its first component below the package."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def layer_violations(root: pathlib.Path, package: str = PACKAGE) -> list[str]:
    """Imports of a higher layer, and modules in no known layer."""
    modules, imports = collect(root, package)
    out = [f"{m}: not in any layer of LAYERS" for m in sorted(modules)
           if layer(m, package) not in LAYERS]
    for imp in imports:
        if not imp.target.startswith(package + ".") and imp.target != package:
            continue
        src, dst = layer(imp.source, package), layer(imp.target, package)
        if src in LAYERS and dst in LAYERS and LAYERS[dst] > LAYERS[src]:
            out.append(f"{imp.source}:{imp.line} imports {imp.target} "
                       f"(layer {dst} is above {src})")
    return out


def cycles(root: pathlib.Path, package: str = PACKAGE) -> list[list[str]]:
    """Import cycles between modules of the package (function-local imports count,
    imports only for type checkers do not: they never run).

    An import of a package's ``__init__`` counts as an edge to it; importing a
    submodule ``a.b`` also runs ``a/__init__``, which is not an edge of its own
    (the package's own re-exports would make every submodule a cycle)."""
    modules, imports = collect(root, package)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for imp in imports:
        if imp.target in modules and imp.target != imp.source and not imp.typing_only:
            if imp.source.startswith(imp.target + "."):
                continue        # a submodule importing its own package's __init__
            graph[imp.source].add(imp.target)
    found: list[list[str]] = []
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                found.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return found


def private_imports(root: pathlib.Path, package: str = PACKAGE) -> list[str]:
    """``from module import _name`` and ``module._name`` across modules."""
    modules, imports = collect(root, package)
    out = [f"{imp.source}:{imp.line} imports {n} from {imp.target}"
           for imp in imports if imp.target != imp.source
           for n in imp.names if n.startswith("_") and not n.startswith("__")]
    for f in sorted((root / package).rglob("*.py")):
        mod = module_name(root, f)
        tree = ast.parse(f.read_text())
        aliases = _module_aliases(tree, mod, modules, f.name == "__init__.py")
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                out.append(f"{mod}:{node.lineno} uses {aliases[node.value.id]}.{node.attr}")
    return out


def _module_aliases(tree: ast.AST, mod: str, modules: set[str], is_pkg: bool
                    ) -> dict[str, str]:
    """Local names bound to other modules of the package (``from . import x as y``)."""
    out: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = _from_target(node, mod, is_pkg)
            for a in node.names:
                if f"{target}.{a.name}" in modules:
                    out[a.asname or a.name] = f"{target}.{a.name}"
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name in modules and a.asname:
                    out[a.asname] = a.name
    return {k: v for k, v in out.items() if v != mod}


def ros_outside_ros(root: pathlib.Path, package: str = PACKAGE) -> list[str]:
    """rclpy or ROS interface packages imported outside ``ros/``."""
    _, imports = collect(root, package)
    out = []
    for imp in imports:
        top = imp.target.split(".")[0]
        is_ros = top in ROS_MODULES or top.endswith("_msgs") or top.endswith("_srvs")
        if is_ros and layer(imp.source, package) not in ROS_ONLY:
            out.append(f"{imp.source}:{imp.line} imports {imp.target}")
    return out


# -- the package itself -----------------------------------------------------------------

def test_no_module_imports_a_higher_layer():
    assert layer_violations(REPO) == []


def test_no_import_cycle_between_modules():
    assert cycles(REPO) == []


def test_no_private_name_crosses_a_module():
    assert private_imports(REPO) == []


def test_rclpy_only_under_ros():
    assert ros_outside_ros(REPO) == []


def test_the_checker_sees_the_real_imports():
    """The checker reads what the package really imports (a checker that read nothing
    would pass every rule above)."""
    modules, imports = collect(REPO)
    assert f"{PACKAGE}.analysis" in modules and f"{PACKAGE}.ros.node" in modules
    edges = {(i.source, i.target) for i in imports}
    assert (f"{PACKAGE}.analysis", f"{PACKAGE}.uncertainty.walk") in edges
    assert any(s == f"{PACKAGE}.ros.node" and t == "rclpy" for s, t in edges)
    assert len(imports) > 200


# -- the checker, on synthetic trees -----------------------------------------------------

def _tree(tmp_path: pathlib.Path, files: dict[str, str]) -> pathlib.Path:
    for name, text in files.items():
        p = tmp_path / PACKAGE / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    for d in {p.parent for p in (tmp_path / PACKAGE).rglob("*.py")}:
        (d / "__init__.py").touch()
    return tmp_path


BASE = {"model/robot.py": "X = 1\n", "certify/box.py": "from ..model.robot import X\n"}


def test_checker_flags_an_upward_import_also_inside_a_function(tmp_path):
    root = _tree(tmp_path, dict(BASE, **{
        "model/cable.py": "def f():\n    from ..certify.box import X\n    return X\n"}))
    bad = layer_violations(root)
    assert len(bad) == 1 and "cdpr_accuracy.model.cable:2" in bad[0] and "certify" in bad[0]


def test_checker_flags_a_cycle(tmp_path):
    root = _tree(tmp_path, dict(BASE, **{
        "certify/a.py": "from . import b\n", "certify/b.py": "from .a import f\n"}))
    assert cycles(root) == [["cdpr_accuracy.certify.a", "cdpr_accuracy.certify.b",
                             "cdpr_accuracy.certify.a"]]


def test_checker_ignores_cycles_through_type_checking_imports(tmp_path):
    root = _tree(tmp_path, dict(BASE, **{
        "certify/a.py": "from . import b\n",
        "certify/b.py": ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                         "    from .a import f\n")}))
    assert cycles(root) == []


def test_checker_flags_private_names_across_modules(tmp_path):
    root = _tree(tmp_path, dict(BASE, **{
        "certify/a.py": "from .box import _helper\n",
        "certify/b.py": "from . import box\ny = box._helper\n",
        "certify/c.py": "def _own():\n    pass\n_own()\n"}))
    bad = private_imports(root)
    assert len(bad) == 2
    assert "certify.a:1 imports _helper" in bad[0] and "certify.b:2 uses" in bad[1]


def test_checker_flags_rclpy_outside_ros(tmp_path):
    root = _tree(tmp_path, dict(BASE, **{
        "messages/fields.py": "import rclpy\nfrom sensor_msgs.msg import JointState\n",
        "ros/node.py": "import rclpy\n"}))
    bad = ros_outside_ros(root)
    assert len(bad) == 2 and all("messages.fields" in b for b in bad)


def test_checker_flags_a_module_in_no_layer(tmp_path):
    root = _tree(tmp_path, dict(BASE, **{"extras/tool.py": "Y = 2\n"}))
    assert layer_violations(root) == ["cdpr_accuracy.extras: not in any layer of LAYERS",
                                      "cdpr_accuracy.extras.tool: not in any layer of LAYERS"]


@pytest.mark.parametrize("text", ["from .model.robot import X\n",
                                  "from .certify import box\n"])
def test_the_package_init_may_import_every_layer(tmp_path, text):
    root = _tree(tmp_path, dict(BASE))
    (root / PACKAGE / "__init__.py").write_text(text)
    assert layer_violations(root) == [] and cycles(root) == []
