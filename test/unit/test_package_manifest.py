"""package.xml lists every package the code imports (no ROS needed).

Every module outside the standard library imported anywhere in ``cdpr_accuracy/`` or
``launch/`` (module level or function-local, read from the AST) maps to a dependency
of package.xml, except the optional ones, which are imported only inside a function
(only the feature that needs them fails without them).
"""

import ast
import pathlib
import sys
import xml.etree.ElementTree as ET

REPO = pathlib.Path(__file__).resolve().parents[2]
#: Python module -> the rosdep key of package.xml
PYTHON_KEYS = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'numba': 'python3-numba',
    'llvmlite': 'python3-numba',          # numba's code generator, installed with it
    'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm',
    'rosbags': 'python3-rosbags',
}
#: imported only where the optional feature runs (a function-local import)
OPTIONAL = {'distributed': 'the Dask executor of the workspace (--dask)',
            'tf2_msgs': 'the platform frame on /tf'}
OWN = {'cdpr_accuracy'}


def imports(paths):
    """{top-level module: [(file, line, module_level)]} of the given Python files."""
    out: dict[str, list] = {}
    for path in paths:
        tree = ast.parse(path.read_text(), str(path))
        top_level = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                out.setdefault(name.split('.')[0], []).append(
                    (path.name, node.lineno, id(node) in top_level))
    return out


def manifest_dependencies():
    root = ET.parse(REPO / 'package.xml').getroot()
    tags = ('depend', 'exec_depend', 'build_depend', 'build_export_depend')
    return {el.text.strip() for tag in tags for el in root.iter(tag)}


def test_every_import_is_a_dependency_of_the_package():
    files = sorted((REPO / 'cdpr_accuracy').rglob('*.py')) + sorted(
        (REPO / 'launch').glob('*.py'))
    found = imports(files)
    assert 'rclpy' in found and 'numpy' in found      # the scan reads the code
    deps = manifest_dependencies()
    missing, eager = [], []
    for module, where in sorted(found.items()):
        if module in sys.stdlib_module_names or module in OWN:
            continue
        key = PYTHON_KEYS.get(module, module)
        if key not in deps and module not in OPTIONAL:
            missing.append(f'{module} (as {key}; e.g. {where[0][0]}:{where[0][1]})')
        if module in OPTIONAL:
            eager += [f'{module} at {f}:{line}' for f, line, top in where if top]
    assert not missing, 'package.xml lacks: ' + ', '.join(missing)
    assert not eager, 'optional modules imported at module level: ' + ', '.join(eager)


def test_the_manifest_lists_no_stale_python_dependency():
    files = sorted((REPO / 'cdpr_accuracy').rglob('*.py'))
    used = {PYTHON_KEYS.get(m, m) for m in imports(files)}
    python_keys = {d for d in manifest_dependencies() if d.startswith('python3-')}
    assert python_keys - used - {'python3-pytest'} == set()


def test_the_check_fails_on_a_missing_dependency(tmp_path):
    """The scan would catch an import package.xml does not list."""
    probe = tmp_path / 'probe.py'
    probe.write_text('import numpy\n\n\ndef f():\n    import shapely.geometry\n')
    found = imports([probe])
    assert found['shapely'] == [('probe.py', 5, False)] and found['numpy'][0][2]
    assert 'shapely' not in manifest_dependencies()
