# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Parameters files read as rcl reads them: generated files, loaded by us and by a real rclpy node.

Each generated file is given to ``load_parameters`` and, with ``--params-file``, to rclpy (a
node that declares what the file gives it, whose values are read back); both must give the same
values of the same types, or both refuse the file. The scalars are the spellings where YAML's
rules and rcl's differ (``2e-1``, ``08``, ``0x1F``, ``1_000``, ``yes``, ``~``, ``.nan``), the
sections every form rclpy matches (``/**``, ``node``, ``/ns/node``, ``ns: {node: ...}``,
``/**/node``, ``/ns/*``), several files merged.
"""

import math
import os

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import pytest
import rclpy
from rclpy.node import Node

from shaker_twin.parameters.files import load_parameters, ParamsFileError

pytestmark = pytest.mark.ros_graph

#: what rclpy declares on every node by itself
ROS_OWN = {'use_sim_time', 'start_type_description_service'}
NODES = ['/kinematics', '/line2/kinematics', '/line2/deep/kinematics', '/monitor']
SECTIONS = ['/**', 'kinematics', '/kinematics', 'line2/kinematics', '/line2/kinematics',
            '/**/kinematics', '/line2/*', '/*', '*', '**', '/line2/**', '/monitor', 'monitor',
            '/**/deep/*', 'line2 nested', 'line 2/kinematics']
TRICKY = ['5', '-3', '+7', '0', '010', '08', '0x1F', '0X1f', '0x', '9223372036854775807',
          '9223372036854775808', '-9223372036854775809', '2e-1', '2E+3', '.5', '5.', '-.5e-2',
          '1e999', '1e-400', 'inf', '-inf', 'infinity', 'nan', '.inf', '-.Inf', '.nan', '.NaN',
          '0x1p3', '1_000', 'yes', 'No', 'TRUE', 'on', 'OFF', 'y', 'n', 'true', 'False', 'null',
          '~', 'abc', 'a b', '"5"', "'true'", '!!str 7', '!!str yes', '"2e-1"', '1.5.2', '3e',
          '--5', '0b101', '0o17', '12:30', '2026-12-15', 'a?b', '?x', 'http://x']


def _number_text(value) -> str:
    return repr(value) if not isinstance(value, float) else f'{value:.6g}'


SCALARS = st.one_of(st.sampled_from(TRICKY),
                    st.integers(-10 ** 6, 10 ** 6).map(str),
                    st.floats(-1e6, 1e6, allow_nan=False).map(_number_text),
                    st.floats(1e-12, 1e12).map(lambda v: f'{v:e}'))
VALUES = st.one_of(SCALARS, st.lists(SCALARS, min_size=1, max_size=3).map(
    lambda items: '[' + ', '.join(items) + ']'))
NAMES = st.sampled_from(['a', 'b', 'geometry.l_oa', 'geometry.l_ab', 'limits.upper.warn'])
PARAMETERS = st.dictionaries(NAMES, VALUES, min_size=1, max_size=4)
FILE = st.lists(st.tuples(st.sampled_from(SECTIONS), PARAMETERS), min_size=1, max_size=4)


def _render(sections) -> str:
    lines = []
    for section, parameters in sections:
        if section == 'line2 nested':
            lines += ['line2:', '  kinematics:', '    ros__parameters:']
            indent = '      '
        else:
            lines += [f'{section}:', '  ros__parameters:']
            indent = '    '
        tree: dict = {}
        for name, value in parameters.items():
            *path, leaf = name.split('.')
            branch = tree
            for part in path:
                branch = branch.setdefault(part, {})
            branch[leaf] = value
        lines += _render_tree(tree, indent)
    return '\n'.join(lines) + '\n'


def _render_tree(tree: dict, indent: str) -> list[str]:
    lines = []
    for key, value in tree.items():
        if isinstance(value, dict):
            lines.append(f'{indent}{key}:')
            lines += _render_tree(value, indent + '  ')
        else:
            lines.append(f'{indent}{key}: {value}')
    return lines


def _rcl_values(paths, fqn: str):
    """Return what a real rclpy node named ``fqn`` gets from the files, or 'refused'."""
    namespace, _, name = fqn.rpartition('/')
    context = rclpy.Context()
    arguments = ['--ros-args']
    for path in paths:
        arguments += ['--params-file', str(path)]
    try:
        rclpy.init(args=arguments, context=context)
    except Exception:  # noqa: B902 - rcl's refusal of the file: RCLError
        return 'refused'
    try:
        node = Node(name, namespace=namespace or '/', context=context,
                    automatically_declare_parameters_from_overrides=True,
                    start_parameter_services=False, enable_rosout=False)
    except Exception:  # noqa: B902 - rclpy refusing what rcl left unset
        context.try_shutdown()
        return 'refused'
    try:
        return {key: parameter.value for key, parameter in
                node.get_parameters_by_prefix('').items() if key not in ROS_OWN}
    finally:
        node.destroy_node()
        context.try_shutdown()


def _ours(paths, fqn: str):
    try:
        return {key: value for key, value in load_parameters(paths, fqn).items()
                if key not in ROS_OWN}
    except ParamsFileError:
        return 'refused'


def _same(ours, theirs) -> bool:
    if isinstance(ours, str) or isinstance(theirs, str):
        return ours == theirs
    if ours.keys() != theirs.keys():
        return False
    return all(_same_value(ours[key], theirs[key]) for key in ours)


def _same_value(ours, theirs) -> bool:
    if isinstance(ours, list) and isinstance(theirs, list):
        return len(ours) == len(theirs) and all(map(_same_value, ours, theirs))
    if type(ours) is not type(theirs):
        return False
    if isinstance(ours, float) and math.isnan(ours):
        return math.isnan(theirs)
    return ours == theirs


@settings(max_examples=int(os.environ.get('SHAKER_TWIN_RCL_EXAMPLES', '120')), deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(files=st.lists(FILE, min_size=1, max_size=2), fqn=st.sampled_from(NODES))
def test_files_read_as_rcl_reads_them(tmp_path_factory, files, fqn):
    folder = tmp_path_factory.mktemp('params')
    paths = []
    for index, sections in enumerate(files):
        path = folder / f'{index}.yaml'
        path.write_text(_render(sections))
        paths.append(path)
    ours, theirs = _ours(paths, fqn), _rcl_values(paths, fqn)
    assert _same(ours, theirs), (fqn, [p.read_text() for p in paths], ours, theirs)
