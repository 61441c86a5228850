# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Parameters files: the shipped YAML equals the schema; bad files are named with the key."""

from pathlib import Path

import pytest

from shaker_twin.cli.common import linkage_from_params_file
from shaker_twin.model.errors import GeometryError
from shaker_twin.model.geometry import Geometry, GEOMETRY_PARAMETERS
from shaker_twin.params_file import default_params_file, load_parameters, ParamsFileError

SHIPPED = Path(__file__).resolve().parent.parent / 'config' / 'shaker_twin.yaml'


def test_shipped_yaml_holds_exactly_the_schema_defaults():
    parameters = load_parameters(SHIPPED, 'kinematics')
    geometry = {k: v for k, v in parameters.items() if k.startswith('geometry.')}
    assert geometry == {spec.name: spec.default for spec in GEOMETRY_PARAMETERS}


def test_default_params_file_is_found():
    assert default_params_file().read_text() == SHIPPED.read_text()


def test_node_section_overrides_wildcard(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    geometry:\n      l_oa: 0.003\n'
                    '      l_ab: 0.26\n'
                    'kinematics:\n  ros__parameters:\n    geometry:\n      l_oa: 0.004\n')
    assert load_parameters(path, 'kinematics') == {'geometry.l_oa': 0.004, 'geometry.l_ab': 0.26}
    assert load_parameters(path, 'monitor') == {'geometry.l_oa': 0.003, 'geometry.l_ab': 0.26}
    assert linkage_from_params_file(str(path)).geometry.l_oa == 0.004


@pytest.mark.parametrize('text, says', [
    ('a: [1, 2\n', 'not valid YAML at line'),
    ('- 1\n- 2\n', 'expected a mapping of node names'),
    ('/**:\n  parameters: {}\n', "section '/\\*\\*' has no ros__parameters"),
    ('/**:\n  ros__parameters:\n    geometry:\n      l_oa: .nan\n', 'geometry.l_oa: value nan'),
])
def test_malformed_files_name_the_file_and_what_is_wrong(tmp_path, text, says):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ParamsFileError, match=says) as caught:
        load_parameters(path, 'kinematics')
    assert str(path) in str(caught.value)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ParamsFileError, match='missing.yaml: cannot read parameters file'):
        load_parameters(tmp_path / 'missing.yaml')


def test_unassemblable_geometry_from_a_file_names_file_and_parameters(tmp_path):
    path = tmp_path / 'short_rod.yaml'
    path.write_text('/**:\n  ros__parameters:\n    geometry:\n      l_ab: 0.1\n')
    with pytest.raises(GeometryError) as caught:
        linkage_from_params_file(str(path))
    assert str(path) in str(caught.value)
    assert 'geometry.l_ab' in caught.value.parameters
    assert Geometry.paper().l_ab != 0.1
