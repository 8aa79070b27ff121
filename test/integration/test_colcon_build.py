"""A plain `colcon build` (and `--symlink-install`) from the repository root builds
both packages against the venv underlay, and the node and messages work from the
overlay.

Slow (about a minute per build): `make test-slow` installs colcon first
(tools/bootstrap.sh --colcon); `make test` needs no colcon.
"""

import os
import pathlib
import shutil
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.ros]

REPO = pathlib.Path(__file__).resolve().parents[2]
WORKSPACE_FILES = ['package.xml', 'setup.py', 'setup.cfg', 'colcon_defaults.yaml',
                   'resource', 'cdpr_accuracy', 'config', 'launch', 'rviz', 'msg_defs']


@pytest.fixture
def workspace(tmp_path):
    """A copy of the repository's package files, without caches or build output."""
    root = tmp_path / 'cdpr_accuracy'
    root.mkdir()
    ignore = shutil.ignore_patterns('__pycache__', '*.egg-info')
    for name in WORKSPACE_FILES:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, root / name, ignore=ignore)
        else:
            shutil.copy2(src, root / name)
    return root


@pytest.mark.parametrize('options', [[], ['--symlink-install']], ids=['copy', 'symlink'])
def test_colcon_build_from_root(workspace, tmp_path, options):
    colcon = os.path.join(sys.prefix, 'bin', 'colcon')
    assert os.access(colcon, os.X_OK), 'colcon missing: run tools/bootstrap.sh --colcon'
    env = dict(os.environ)
    env.update(PATH=os.path.join(sys.prefix, 'bin') + os.pathsep + env['PATH'],
               AMENT_PREFIX_PATH=sys.prefix, COLCON_HOME=str(tmp_path / 'colcon_home'))
    build = subprocess.run([colcon, 'build', '--event-handlers', 'console_direct-', *options],
                           cwd=workspace, env=env, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout[-5000:] + build.stderr[-5000:]
    assert '2 packages finished' in build.stdout, build.stdout

    install = workspace / 'install'
    node = install / 'cdpr_accuracy' / 'lib' / 'cdpr_accuracy' / 'cdpr_accuracy_node'
    assert os.access(node, os.X_OK)
    assert (install / 'cdpr_accuracy' / 'share' / 'cdpr_accuracy' / 'config'
            / 'merlet2019_planar_node.yaml').is_file()

    # The overlay's message package and library shadow the venv's once sourced.
    check = (
        'import cdpr_accuracy, cdpr_accuracy_msgs.msg as m; '
        'from ament_index_python.packages import get_package_share_directory as share; '
        'print(m.__file__); print(cdpr_accuracy.__file__); print(share("cdpr_accuracy"))')
    script = f'source "{install}/setup.bash" && "{sys.executable}" -c \'{check}\''
    run = subprocess.run(['bash', '-c', script], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    # Not the venv's editable install of the work tree: the overlay's copy (or,
    # with --symlink-install, the workspace's own sources).
    expected = str(workspace if options else install)
    lines = run.stdout.split()
    assert all(line.startswith(expected) for line in lines[-3:]), run.stdout


def test_native_path_as_the_readme_gives_it(workspace, tmp_path):
    """After `colcon build` and `source install/setup.bash` in a fresh shell, the node
    and the CLI run from the executables `ros2 run cdpr_accuracy <exe>` resolves (the
    package prefix's lib/cdpr_accuracy/, found through the ament index as ros2run does;
    the ros2 command itself is not among the pip wheels), with the installed
    parameter file, scenario, launch file and RViz configuration.
    """
    colcon = os.path.join(sys.prefix, 'bin', 'colcon')
    assert os.access(colcon, os.X_OK), 'colcon missing: run tools/bootstrap.sh --colcon'
    env = dict(os.environ)
    env.update(PATH=os.path.join(sys.prefix, 'bin') + os.pathsep + env['PATH'],
               AMENT_PREFIX_PATH=sys.prefix, COLCON_HOME=str(tmp_path / 'colcon_home'))
    build = subprocess.run([colcon, 'build', '--event-handlers', 'console_direct-'],
                           cwd=workspace, env=env, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout[-5000:] + build.stderr[-5000:]
    install = workspace / 'install'
    # what `ros2 run cdpr_accuracy EXE` executes: <prefix>/lib/cdpr_accuracy/EXE
    resolve = ('from ament_index_python.packages import get_package_prefix as p; '
               'import sys; print(p("cdpr_accuracy") + "/lib/cdpr_accuracy/" + sys.argv[1])')
    share = ('from ament_index_python.packages import get_package_share_directory as s; '
             'print(s("cdpr_accuracy"))')
    script = f"""
set -e
source "{install}/setup.bash"
resolve() {{ python3 -c '{resolve}' "$1"; }}
ros2_run() {{ exe=$(resolve "$1"); shift; "$exe" "$@"; }}
SHARE=$(python3 -c '{share}')
test -f "$SHARE/launch/cdpr_accuracy.launch.py" && test -f "$SHARE/rviz/cdpr_accuracy.rviz"
ros2_run cdpr-accuracy --version
ros2_run cdpr-accuracy analyze "$SHARE/config/merlet2019_planar.yaml" --no-certify > analyze.txt
grep -q '^robot merlet2019_planar' analyze.txt
# in the background, the executable itself (not a subshell running it) gets the signal
"$(resolve cdpr_accuracy_node)" --ros-args \
    --params-file "$SHARE/config/merlet2019_planar_node.yaml" -p certify:=false > node.log 2>&1 &
pid=$!
for i in $(seq 600); do grep -q 'ready: compiled kernels' node.log && break; sleep 0.1; done
kill -TERM $pid    # (a background job of a script ignores SIGINT)
wait $pid
echo "node exit $?"
cat node.log
"""
    bin_dir = os.path.dirname(sys.executable)
    env['PATH'] = bin_dir + os.pathsep + env['PATH']          # python3: the venv's
    run = subprocess.run(['bash', '-c', script], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.startswith('cdpr-accuracy 0.'), run.stdout
    assert 'node exit 0' in run.stdout and 'started (scenario_file:' in run.stdout, run.stdout
    assert str(install) in run.stdout, run.stdout     # the overlay's scenario, not the tree's
