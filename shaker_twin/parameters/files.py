# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Reading ``ros__parameters`` YAML files, as ``--params-file`` does, without rclpy.

The model, ``figures`` and the offline tools need the same parameters the nodes get; this reads
them from the same files, with the same rules: the ``/**`` section applies to every node, a
node's own section overrides it, and nested keys flatten to dotted names (``geometry.l_oa``).
"""

import difflib
import math
import os
from pathlib import Path
import sys
from typing import Any

import yaml

from shaker_twin.parameters.registry import ALL_PARAMETERS, NODE_PARAMETERS, ROS_PARAMETERS
from shaker_twin.process import UserError

PACKAGE = 'shaker_twin'
DEFAULT_PARAMS_FILE_NAME = 'shaker_twin.yaml'


class ParamsFileError(UserError):
    """A parameters file that cannot be used; the message names the file and the key."""


def default_params_file() -> Path:
    """Return the installed ``config/shaker_twin.yaml`` (ament share, venv share, or source)."""
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(PACKAGE)) / 'config')
    except Exception:  # noqa: B902 - not in an ament index (plain pip install or source tree)
        pass
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE / 'config')
    candidates.append(Path(__file__).resolve().parents[2] / 'config')   # the source tree
    for folder in candidates:
        path = folder / DEFAULT_PARAMS_FILE_NAME
        if path.is_file():
            return path
    raise ParamsFileError(f'{DEFAULT_PARAMS_FILE_NAME} not found; looked in '
                          + ', '.join(str(c) for c in candidates))


def _flatten(prefix: str, tree: dict, path: Path, out: dict[str, Any]) -> None:
    for key, value in tree.items():
        if not isinstance(key, str):
            raise ParamsFileError(f'{path}: parameter name {key!r} is not a string')
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            _flatten(f'{name}.', value, path, out)
        else:
            if value is None:
                raise ParamsFileError(f'{path}: {name} has no value')
            if isinstance(value, float) and math.isnan(value):
                raise ParamsFileError(f'{path}: {name}: value {value!r} is not a number')
            out[name] = value


def load_parameters(path: str | os.PathLike, node: str = '') -> dict[str, Any]:
    """Return the flat parameters that ``node`` would get from the file at ``path``.

    ``node`` is the node's name (``kinematics``); empty: only the ``/**`` section. Raises
    :class:`ParamsFileError` for a missing file, bad YAML, or a malformed section.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as error:
        raise ParamsFileError(f'{path}: cannot read parameters file: {error.strerror}') from None
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        where = getattr(error, 'problem_mark', None)
        line = f' at line {where.line + 1}' if where else ''
        raise ParamsFileError(f'{path}: not valid YAML{line}') from None
    if document is None:
        return {}
    if not isinstance(document, dict):
        raise ParamsFileError(f'{path}: expected a mapping of node names to ros__parameters')
    parameters: dict[str, Any] = {}
    sections = ['/**'] + ([node, f'/{node}', f'/**/{node}'] if node else [])
    for section in sections:
        if section not in document:
            continue
        body = document[section]
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ParamsFileError(f'{path}: section {section!r} has no ros__parameters')
        if not isinstance(body['ros__parameters'], dict):
            raise ParamsFileError(f'{path}: {section}.ros__parameters is not a mapping')
        _flatten('', body['ros__parameters'], path, parameters)
    return parameters


def _namespaces() -> set[str]:
    return {name.split('.', 1)[0] for name in ALL_PARAMETERS if '.' in name}


def check_parameters_file(path: str | os.PathLike, node: str) -> dict[str, Any]:
    """Return what :func:`load_parameters` does, after checking every key ``node`` gets.

    Refused, with :class:`ParamsFileError` naming the file, the key and why: a value of the
    wrong type or out of its range (the parameter's schema), and an unknown key -- one in
    shaker_twin's namespaces (``geometry.``, ``trays.``, ``limits.``, ...) that no part of
    shaker_twin reads, or one in the node's own section that the node does not take -- with the
    nearest known name as a suggestion. Other keys of the ``/**`` section are left alone (other
    nodes may take them).
    """
    parameters = load_parameters(path, node)
    own = set(parameters) - set(load_parameters(path, ''))
    node_names = {spec.name for spec in NODE_PARAMETERS.get(node, ())}
    namespaces = _namespaces()
    for key, value in parameters.items():
        spec = ALL_PARAMETERS.get(key)
        if spec is None:
            ours = key.split('.', 1)[0] in namespaces
            foreign = key in ROS_PARAMETERS or key.startswith('qos_overrides.')
            if ours or (key in own and not foreign and node in NODE_PARAMETERS):
                known = sorted(node_names if key in own and node_names else ALL_PARAMETERS)
                close = difflib.get_close_matches(key, known, n=1)
                raise ParamsFileError(f'{path}: unknown parameter {key}' + (
                    f'; did you mean {close[0]}?' if close else ''))
            continue
        problem = spec.check(value)
        if problem:
            raise ParamsFileError(f'{path}: {problem}')
    return parameters
