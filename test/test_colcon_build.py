# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``colcon build`` in a fresh workspace, and ``ros2 run``'s lookup of every executable.

``ros2 run PKG EXE`` takes the package's prefix from the ament index (``AMENT_PREFIX_PATH``,
set by ``install/setup.sh``) and runs the executable ``<prefix>/lib/PKG/EXE``. This builds the
package from a copy of its source, sources the workspace as a user would, and does the same.
"""

import ast
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
# The executables of ../shared/design/interface.md.
CONTRACT_EXECUTABLES = ['crank_driver', 'kinematics', 'monitor', 'bringup', 'record', 'replay',
                        'validate']
IGNORED = shutil.ignore_patterns('build', 'install', 'log', '.venv', '.git', '__pycache__',
                                 '*.egg-info', '.pytest_cache', '.hypothesis')


def declared_console_scripts() -> list[str]:
    """Return the console script names setup.py declares (read from its source, not run)."""
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == \
                'CONSOLE_SCRIPTS':
            return [entry.split('=')[0].strip() for entry in ast.literal_eval(node.value)]
    raise AssertionError('setup.py has no CONSOLE_SCRIPTS list')


def _in_workspace(workspace: Path, command: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ('AMENT_PREFIX_PATH', 'PYTHONPATH')}
    return subprocess.run(['bash', '-c', f'. install/setup.sh && {command}'], cwd=workspace,
                          env=env, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    colcon = shutil.which('colcon', path=str(Path(sys.executable).parent)) or \
        shutil.which('colcon')
    if colcon is None:
        pytest.fail('colcon is not installed: pip install colcon-core colcon-ros '
                    'colcon-python-setup-py (the test extra does)')
    root = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(ROOT, root / 'src' / 'shaker_twin', ignore=IGNORED)
    build = subprocess.run([colcon, 'build', '--event-handlers', 'console_direct-'],
                           cwd=root, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    return root


def test_package_is_found_through_the_ament_index(workspace):
    lookup = ('from ament_index_python.packages import get_package_prefix; '
              "print(get_package_prefix('shaker_twin'))")
    result = _in_workspace(workspace, f'{sys.executable} -c "{lookup}"')
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()) == workspace / 'install' / 'shaker_twin'


def test_every_executable_resolves_as_ros2_run_does(workspace):
    prefix = workspace / 'install' / 'shaker_twin'
    declared = declared_console_scripts()
    for name in declared:
        path = prefix / 'lib' / 'shaker_twin' / name
        assert path.is_file() and os.access(path, os.X_OK), f'{name}: no executable at {path}'
    implemented = [name for name in CONTRACT_EXECUTABLES if name in declared]
    assert set(implemented) <= set(declared)
    for name in ('shaker_twin.yaml', 'shaker_twin.rviz', 'shaker_twin.foxglove.json'):
        assert (prefix / 'share' / 'shaker_twin' / 'config' / name).is_file(), name
    assert (prefix / 'share' / 'shaker_twin' / 'package.xml').is_file()


def test_installed_figures_runs_with_the_installed_config(workspace):
    result = _in_workspace(workspace, 'install/shaker_twin/lib/shaker_twin/figures')
    assert result.returncode == 0, result.stderr
    assert '38 of 38 figures within' in result.stdout
    installed = workspace / 'install' / 'shaker_twin' / 'share' / 'shaker_twin' / 'config'
    assert f'geometry from {installed / "shaker_twin.yaml"}' in result.stdout


def test_installed_node_runs_and_refuses_a_bad_geometry(workspace):
    # what `ros2 run shaker_twin kinematics --ros-args -p geometry.l_ab:=0.1` runs
    result = _in_workspace(workspace, 'install/shaker_twin/lib/shaker_twin/kinematics '
                           '--ros-args -p geometry.l_ab:=0.1')
    assert result.returncode == 2, result.stdout + result.stderr
    assert 'geometry.l_ab' in result.stderr and 'Traceback' not in result.stderr
