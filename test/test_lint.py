# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The ament linters' rules, run as tests as in a package made by `ros2 pkg create`.

flake8 takes its configuration (ament_flake8's: 99 columns, google import order, single quotes)
from setup.cfg. pep257 follows ament_pep257, stricter on the package itself: every public name
there has a docstring.
"""

from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ['shaker_twin', 'test', 'benchmarks', 'examples', 'setup.py']
# ament_pep257's default ignore list; the package only gets D107 (documented on the class).
AMENT_PEP257_IGNORE = 'D100,D101,D102,D103,D104,D105,D106,D107,D203,D212,D404'
PACKAGE_PEP257_IGNORE = 'D107,D203,D212,D404'


def _run(*command):
    return subprocess.run([sys.executable, '-m', *command], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.linter
def test_flake8():
    result = _run('flake8', *[s for s in SOURCES if (ROOT / s).exists()])
    assert result.returncode == 0, 'flake8 found:\n' + result.stdout + result.stderr


@pytest.mark.linter
@pytest.mark.parametrize('folder, ignore', [('shaker_twin', PACKAGE_PEP257_IGNORE),
                                            ('test', AMENT_PEP257_IGNORE),
                                            ('benchmarks', AMENT_PEP257_IGNORE)])
def test_pep257(folder, ignore):
    if not (ROOT / folder).exists():
        pytest.skip(f'no {folder}/ yet')
    result = _run('pydocstyle', '--convention=pep257', f'--add-ignore={ignore}', folder)
    assert result.returncode == 0, 'pydocstyle found:\n' + result.stdout + result.stderr


@pytest.mark.linter
def test_types():
    # mypy reads its settings from setup.cfg; the package is typed (py.typed)
    result = _run('mypy', '--config-file', str(ROOT / 'setup.cfg'))
    assert result.returncode == 0, 'mypy found:\n' + result.stdout + result.stderr


@pytest.mark.linter
def test_copyright():
    missing = [str(path.relative_to(ROOT)) for folder in SOURCES
               for path in ((ROOT / folder).rglob('*.py') if (ROOT / folder).is_dir()
                            else [ROOT / folder])
               if path.exists() and 'Copyright' not in path.read_text(encoding='utf-8')[:200]]
    assert not missing, 'no copyright header in: ' + ', '.join(missing)
