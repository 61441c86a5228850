# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The layers import downwards only: cli, startup, nodes, bags, parameters, process, model."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'shaker_twin'
#: From the bottom up; a module may import its own layer and the ones below it.
LAYERS = ('model', 'process', 'parameters', 'bags', 'nodes', 'startup', 'cli')
#: Modules of a layer by another name: the topic names sit beside the process pieces.
ALIASES = {'topics': 'process'}


def _layer(module: str) -> int | None:
    parts = module.split('.')
    if parts[0] != 'shaker_twin' or len(parts) < 2:
        return None
    layer = ALIASES.get(parts[1], parts[1])
    return LAYERS.index(layer) if layer in LAYERS else None


def _modules():
    for path in sorted(PACKAGE.rglob('*.py')):
        relative = path.relative_to(PACKAGE.parent).with_suffix('')
        name = '.'.join(relative.parts).removesuffix('.__init__')
        if _layer(name) is not None:
            yield name, path


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)


@pytest.mark.parametrize('module, path', list(_modules()), ids=lambda value: str(value))
def test_a_module_imports_only_its_own_layer_and_the_ones_below(module, path):
    own = _layer(module)
    upward = [name for name in _imports(path) if (_layer(name) or 0) > own]
    assert not upward, f'{module} ({LAYERS[own]}) imports upwards: {upward}'


def test_the_model_imports_nothing_of_ros_bags_or_files():
    for module, path in _modules():
        if _layer(module) == 0:
            imported = {name.split('.')[0] for name in _imports(path)}
            assert not imported & {'rclpy', 'rosbags', 'yaml', 'mcap'}, module
