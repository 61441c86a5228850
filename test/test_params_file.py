# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Parameters files: the shipped YAML equals the schema; bad files are named with the key."""

import math
from pathlib import Path

import pytest

from shaker_twin.model.drive.loads import DYNAMICS_PARAMETERS
from shaker_twin.model.errors import GeometryError
from shaker_twin.model.mechanism.geometry import Geometry, GEOMETRY_PARAMETERS, TRAY_PARAMETERS
from shaker_twin.nodes.spin import node_fqn
from shaker_twin.parameters.files import (check_parameters_file, default_params_file,
                                          load_parameters, ParamsFileError)
from shaker_twin.parameters.machine import linkage_from_params_file
from shaker_twin.parameters.registry import NODE_PARAMETERS, SHARED_PARAMETERS

SHIPPED = Path(__file__).resolve().parent.parent / 'config' / 'shaker_twin.yaml'


NODE_SCHEMAS = NODE_PARAMETERS


def _unlimited(spec):
    return spec.name.startswith('limits.') and spec.default in (0.0, math.inf) and \
        spec.name.rsplit('.', 1)[1] in ('warn_min', 'error_min', 'warn_max', 'error_max')


@pytest.mark.parametrize('node', NODE_SCHEMAS)
def test_shipped_yaml_holds_exactly_the_schema_defaults(node):
    parameters = load_parameters(SHIPPED, node)
    schema = {spec.name: spec for spec in NODE_SCHEMAS[node]}
    shared = {s.name for s in (*GEOMETRY_PARAMETERS, *TRAY_PARAMETERS, *DYNAMICS_PARAMETERS,
                               *SHARED_PARAMETERS)}
    for name, value in parameters.items():
        if name in shared and name not in schema:
            continue  # /** gives every node the machine; this one does not use all of it
        assert name in schema, f'{node}: {name} in the YAML is no parameter of the node'
        default = schema[name].default
        value = tuple(value) if isinstance(value, list) else value   # a double array
        assert value == default and type(value) is type(default), name
    missing = [n for n, s in schema.items() if n not in parameters and not _unlimited(s)]
    assert not missing, f'{node}: not in the YAML: {missing}'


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
    ('/**:\n  ros__parameters:\n    a: [1, 2\n', 'not valid YAML at line'),
    ('- 1\n- 2\n', 'a list used as a key or outside ros__parameters at line 1'),
    ('/**:\n  ros__parameters:\n    a: [1, 2.5]\n', r'a: a list of mixed types \(integer and '
     r'double\) at line 3'),
    ('/**:\n  ros__parameters:\n    a: []\n', 'a: an empty list at line 3'),
    ('/**:\n  ros__parameters:\n    a: {}\n', 'a is an empty mapping at line 3'),
    ('kinematics: 5\n', 'a value before ros__parameters at line 1'),
    ('/**:\n  ros__parameters:\n    a: &x 1\n    b: *x\n', 'a YAML alias at line 4'),
    ('/line2//kinematics:\n  ros__parameters:\n    a: 1\n', 'repeated forward slash'),
    ('/line 2/kinematics:\n  ros__parameters:\n    a: 1\n', 'not a valid namespace token'),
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


@pytest.mark.parametrize('node, body, says', [
    ('kinematics', '/**:\n  ros__parameters:\n    geometry:\n      l_oa:\n',
     'geometry.l_oa has no value at line 4'),
    ('kinematics', '/**:\n  ros__parameters:\n    geometry:\n      l_oa: abc\n',
     "geometry.l_oa must be a number in m, got 'abc'"),
    ('kinematics', 'kinematics:\n  ros__parameters:\n    marker_rate_hz: 5000.0\n',
     'marker_rate_hz = 5000 is above the maximum of 1000 Hz'),
    ('kinematics', '/**:\n  ros__parameters:\n    geometry:\n      l_0a: 0.003\n',
     'unknown parameter geometry.l_0a; did you mean geometry.l_oa?'),
    ('kinematics', 'kinematics:\n  ros__parameters:\n    marker_rate: 5.0\n',
     'unknown parameter marker_rate; did you mean marker_rate_hz?'),
    ('monitor', 'monitor:\n  ros__parameters:\n    limits:\n      upper:\n        horizontal_g:'
     '\n          warn_maximum: 3.0\n', 'unknown parameter limits.upper.horizontal_g.warn_maximum;'
     ' did you mean limits.upper.horizontal_g.warn_max?'),
    ('crank_driver', 'crank_driver:\n  ros__parameters:\n    frequency_hz: 80.0\n',
     'frequency_hz = 80 is above the maximum of 50 Hz'),
    ('monitor', '/**:\n  ros__parameters:\n    trays:\n      upper: {mass: true}\n',
     'trays.upper.mass must be a number in kg, got True'),
    ('kinematics', '/**:\n  ros__parameters:\n    geometry:\n      l_oa: .nan\n',
     'geometry.l_oa: value nan is not a number'),
    ('kinematics', 'kinematics:\n  ros_parameters: {}\n',
     "section 'kinematics' has no ros__parameters (rcl gives its keys to no node)"),
])
def test_checked_files_name_the_file_the_key_and_why(tmp_path, node, body, says):
    path = tmp_path / 'rig.yaml'
    path.write_text(body)
    with pytest.raises(ParamsFileError) as caught:
        check_parameters_file(path, node)
    assert str(caught.value) == f'{path}: {says}'


def test_checks_leave_other_nodes_and_ros_keys_alone(tmp_path):
    path = tmp_path / 'rig.yaml'
    path.write_text('/**:\n  ros__parameters:\n    use_sim_time: true\n    robot_name: x\n'
                    'kinematics:\n  ros__parameters:\n    use_sim_time: true\n'
                    '    qos_overrides:\n      /clock: {depth: 1}\n'
                    'my_other_node:\n  ros__parameters:\n    anything: 1\n')
    assert check_parameters_file(path, 'kinematics')['use_sim_time'] is True
    # and the shipped file passes for every node
    for node in NODE_SCHEMAS:
        check_parameters_file(SHIPPED, node)


@pytest.mark.parametrize('arguments, fqn', [
    ([], '/kinematics'),
    (['--ros-args', '-r', '__ns:=/line2'], '/line2/kinematics'),
    (['--ros-args', '--remap', 'kinematics:__ns:=/line2/a'], '/line2/a/kinematics'),
    (['--ros-args', '-r', 'monitor:__ns:=/line2'], '/kinematics'),
    (['--ros-args', '-r', '__node:=kin2', '-r', '__ns:=/'], '/kin2'),
    (['-r', '__ns:=/outside'], '/kinematics'),
])
def test_a_node_is_named_as_its_remaps_name_it(arguments, fqn):
    assert node_fqn(arguments, 'kinematics') == fqn


def test_a_namespaced_node_is_checked_against_its_own_sections(tmp_path):
    path = tmp_path / 'lines.yaml'
    path.write_text('kinematics:\n  ros__parameters:\n    marker_rate_hz: 5000.0\n'
                    '/line2/kinematics:\n  ros__parameters:\n    marker_rate_hz: 20.0\n')
    assert check_parameters_file(path, 'kinematics', '/line2/kinematics')['marker_rate_hz'] == 20.0
    with pytest.raises(ParamsFileError, match='marker_rate_hz = 5000'):
        check_parameters_file(path, 'kinematics')
