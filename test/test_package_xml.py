# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""package.xml names only rosdep keys that exist, and declares what the tests use."""

from pathlib import Path
import xml.etree.ElementTree as ElementTree

import yaml

ROOT = Path(__file__).resolve().parent.parent
KEYS = yaml.safe_load((Path(__file__).parent / 'rosdep_keys.yaml').read_text())


def _depends(kind: str) -> list[str]:
    root = ElementTree.parse(ROOT / 'package.xml').getroot()
    return [element.text for element in root if element.tag == kind]


def test_every_key_resolves_in_rosdeps_database_or_the_jazzy_distribution():
    known = set(KEYS['rosdep']) | set(KEYS['jazzy'])
    for kind in ('depend', 'exec_depend', 'test_depend', 'build_depend'):
        unknown = [key for key in _depends(kind) if key not in known]
        assert not unknown, f'{kind}: keys rosdep does not know: {unknown}'


def test_the_test_depends_are_what_the_tests_use():
    # the suite lints with flake8 (and its plugins) and pydocstyle, runs colcon, and uses
    # pytest, hypothesis and psutil: the ament_* linter packages are not what it runs
    tests = _depends('test_depend')
    assert not [key for key in tests if key.startswith('ament_')]
    for key in ('python3-pytest', 'python3-hypothesis', 'python3-psutil', 'python3-flake8',
                'python3-flake8-quotes', 'python3-flake8-import-order', 'pydocstyle',
                'python3-colcon-common-extensions'):
        assert key in tests, key
