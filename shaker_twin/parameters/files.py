# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Reading ``ros__parameters`` YAML files, as ``--params-file`` does, without rclpy.

The model, ``figures`` and the offline tools need the same parameters the nodes get; this reads
them from the same files, with the same rules: the ``/**`` section applies to every node, a
node's own section overrides it, and nested keys flatten to dotted names (``geometry.l_oa``).
"""

import math
import os
from pathlib import Path
import re
import sys
from typing import Any, Sequence

import yaml

from shaker_twin.parameters.registry import (ALL_PARAMETERS, did_you_mean, NODE_PARAMETERS,
                                             RENAMED_PARAMETERS, ROS_PARAMETERS)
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


#: The YAML tag that makes a scalar a string whatever it reads as (``!!str 5``).
_STRING_TAG = 'tag:yaml.org,2002:str'
_TRUE = {'Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'}
_FALSE = {'N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'}
_YAML_SPECIAL_FLOATS = {f'{sign}.{word}': float(f'{sign or "+"}{word.lower()}')
                        for sign in ('', '+', '-') for word in ('inf', 'Inf', 'INF')}
_YAML_SPECIAL_FLOATS.update({f'.{word}': math.nan for word in ('nan', 'NaN', 'NAN')})
# C's strtoll with base 0 and strtod, as rcl calls them: leading white space, then the whole
# rest of the text (C locale; a trailing space or an underscore makes the scalar a string)
_SPACE = '[ \t\n\v\f\r]*'
_C_INTEGER = re.compile(f'{_SPACE}[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_C_DECIMAL = re.compile(f'{_SPACE}[+-]?([0-9]+\\.?[0-9]*|\\.[0-9]+)([eE][+-]?[0-9]+)?')
_C_HEX_FLOAT = re.compile(f'{_SPACE}[+-]?0[xX]([0-9a-fA-F]+\\.?[0-9a-fA-F]*|\\.[0-9a-fA-F]+)'
                          '([pP][+-]?[0-9]+)?')
_C_WORD_FLOAT = re.compile(f'{_SPACE}[+-]?(inf|infinity|nan(\\([0-9A-Za-z_]*\\))?)',
                           re.IGNORECASE)
_INT64 = (-2 ** 63, 2 ** 63 - 1)
_SMALLEST_NORMAL = 2.2250738585072014e-308
#: The value slots of rcl's variant, in the order rclpy reads them (the first one set wins).
_SLOTS = ('bool', 'integer', 'double', 'string', 'bool_array', 'integer_array', 'double_array',
          'string_array')
_NAME_TOKEN = re.compile('[A-Za-z_][A-Za-z0-9_]*')


def _c_double(text: str) -> float | None:
    """Return strtod's value of the whole text, or None (not a number, or out of range)."""
    if _C_HEX_FLOAT.fullmatch(text):
        value = float.fromhex(text.strip(' \t\n\v\f\r'))
    elif _C_DECIMAL.fullmatch(text) or _C_WORD_FLOAT.fullmatch(text):
        word = text.strip(' \t\n\v\f\r').lower().lstrip('+-')
        if word.startswith('nan'):
            value = math.nan
        else:
            value = float(text.strip(' \t\n\v\f\r').split('(')[0])
    else:
        return None
    words = text.lower()
    # strtod sets ERANGE where the value overflows or underflows: rcl then reads a string
    if math.isinf(value) and 'inf' not in words:
        return None
    if (value == 0.0 and re.search('[1-9]', words.split('e')[0].split('p')[0].replace(
            '0x', ''))) or 0.0 < abs(value) < _SMALLEST_NORMAL:
        return None
    return value


def scalar_value(text: str, style: str | None, tag: str | None) -> tuple[str, Any]:
    """Return (rcl's type, value) of a YAML scalar, as rcl_yaml_param_parser's get_value.

    ``!!str`` and quoted scalars are strings; otherwise, in this order, rcl's eleven spellings
    of true and of false, a C integer (``0x1F``, ``010`` octal), a C double (``2e-1``, ``.5``,
    ``inf``, YAML's ``.inf`` and ``.nan``), and else a string (``1_000``, ``null``, ``~``).
    """
    if tag == _STRING_TAG:
        return 'string', text
    if style in ("'", '"'):
        return 'string', text
    if text in _TRUE:
        return 'bool', True
    if text in _FALSE:
        return 'bool', False
    if _C_INTEGER.fullmatch(text):
        body = text.strip(' \t\n\v\f\r')
        sign = -1 if body.startswith('-') else 1
        digits = body.lstrip('+-')
        integer = sign * (int(digits, 16) if digits[:2] in ('0x', '0X') else
                          int(digits, 8) if len(digits) > 1 and digits[0] == '0' else
                          int(digits))
        if _INT64[0] <= integer <= _INT64[1]:
            return 'integer', integer
    if text in _YAML_SPECIAL_FLOATS:
        return 'double', _YAML_SPECIAL_FLOATS[text]
    double = _c_double(text)
    if double is not None:
        return 'double', double
    return 'string', text


def _valid_section_name(name: str) -> str | None:
    """Return why rcl refuses a node section's name (``_validate_name``), or None."""
    if name in ('/**', '/*'):
        return None
    namespace, _, node = name.rpartition('/')
    if node not in ('*', '**') and not _NAME_TOKEN.fullmatch(node):
        return f'{node!r} is not a valid node name'
    if namespace or name.startswith('/'):
        tokens = namespace.lstrip('/').split('/') if namespace.lstrip('/') else []
        if '//' in name:
            return f'{name!r} contains a repeated forward slash'
        for token in tokens:
            if token not in ('*', '**') and not _NAME_TOKEN.fullmatch(token):
                return f'{token!r} is not a valid namespace token'
    return None


def section_applies(section: str, node_fqn: str) -> bool:
    """Return whether a section named ``section`` applies to the node ``node_fqn``.

    As rclpy matches them: a leading ``/`` added, then ``/*`` a single name and ``/**`` any
    number of them (``/**``, ``kinematics``, ``/line2/kinematics``, ``/**/kinematics``,
    ``/line2/*``).
    """
    name = section if section.startswith('/') else f'/{section}'
    pattern = name.replace('/*', r'(/\w+)')
    return re.fullmatch(pattern, node_fqn, re.ASCII) is not None


class _ParseState:
    """Where rcl's parser is in a file: node names, parameter namespaces, key or value."""

    def __init__(self) -> None:
        self.node_ns: list[str] = []
        self.parameter_ns: list[str] = []
        self.in_params = False
        self.section: list[list] | None = None
        #: the parameter entry the last key named: [name, {slot: value}]
        self.entry: list | None = None
        self.parameter = ''
        self.depth = 0
        self.is_key = True
        self.new_map = False
        #: the parameter whose mapping has had no key yet
        self.empty_mapping: str | None = None
        self.sequence: list | None = None
        self.sequence_kind: str | None = None
        #: for each open collection, whether it is a flow one ([...], {...})
        self.flow: list[bool] = []


def _entry(section: list[list], name: str) -> list:
    """Return the section's first parameter entry named ``name``, added if there is none."""
    for entry in section:
        if entry[0] == name:
            return entry
    section.append([name, {}])
    return section[-1]


class _Sections:
    """The node sections of one or more files, as rcl gathers them: by name, in first order."""

    def __init__(self) -> None:
        #: section name -> its parameter entries, in order: [name, {slot: value}]. A name can
        #: have several entries (rcl makes a new one for each nested key), the last one wins.
        self.sections: dict[str, list[list]] = {}

    def read(self, path: Path, text: str) -> None:
        """Add a file's sections, following rcl_yaml_param_parser's event rules (parse.c)."""
        loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
        state = _ParseState()
        try:
            for event in yaml.parse(text, Loader=loader):
                self._event(state, event, path)
        except yaml.YAMLError as error:
            where = getattr(error, 'problem_mark', None)
            line = f' at line {where.line + 1}' if where else ''
            raise ParamsFileError(f'{path}: not valid YAML{line}') from None

    def _event(self, state: '_ParseState', event: Any, path: Path) -> None:
        line = event.start_mark.line + 1
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            state.flow.append(bool(event.flow_style))
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            state.flow.pop()
        if isinstance(event, yaml.ScalarEvent):
            if any(state.flow) and event.style in ('', None) and (
                    ':' in event.value or '?' in event.value):
                # the libyaml in rcl's wheels (libyaml-0.so.2.0.5, older than PyYAML's) refuses
                # ':' and '?' in a plain scalar inside [...] or {...}
                raise ParamsFileError(f'{path}: not valid YAML at line {line} for rcl: quote '
                                      f'{event.value!r} (a plain ":" or "?" inside [...] or '
                                      '{...})')
            if state.is_key:
                self._key(state, event.value, path, line)
                state.is_key = False
            else:
                self._value(state, event, path, line)
        elif isinstance(event, yaml.SequenceStartEvent):
            if state.is_key or not state.in_params:
                raise ParamsFileError(f'{path}: a list used as a key or outside '
                                      f'ros__parameters at line {line}')
            if state.sequence is not None:
                raise ParamsFileError(f'{path}: {state.parameter}: a list inside a list at '
                                      f'line {line}')
            state.sequence = []
            state.sequence_kind = None
        elif isinstance(event, yaml.SequenceEndEvent):
            if not state.sequence:
                raise ParamsFileError(f'{path}: {state.parameter}: an empty list at line '
                                      f'{line}; rcl leaves such a parameter unset')
            state.sequence, state.is_key = None, True
        elif isinstance(event, yaml.MappingStartEvent):
            if state.sequence is not None or (state.is_key and state.depth > 0):
                raise ParamsFileError(f'{path}: a mapping inside a list or used as a key at '
                                      f'line {line}')
            state.depth += 1
            # a mapping under a parameter key makes that key a namespace (a: {b: 1} is a.b),
            # except the ros__parameters mapping itself
            state.new_map = not (state.in_params
                                 and state.depth - (len(state.node_ns) + 1) == 2)
            if state.in_params and state.new_map:
                state.empty_mapping = state.parameter
            state.is_key = True
        elif isinstance(event, yaml.MappingEndEvent):
            if state.in_params:
                if state.empty_mapping is not None:
                    raise ParamsFileError(f'{path}: {state.empty_mapping} is an empty mapping '
                                          f'at line {line}; rcl leaves it unset')
                if state.parameter_ns:
                    state.parameter_ns.pop()
                else:
                    state.in_params, state.section = False, None
            elif state.depth == len(state.node_ns) + 1 and state.node_ns:
                state.node_ns.pop()
            state.depth -= 1
        elif isinstance(event, yaml.AliasEvent):
            raise ParamsFileError(f'{path}: a YAML alias at line {line}; rcl does not read them')

    def _key(self, state: '_ParseState', key: str, path: Path, line: int) -> None:
        if not key:
            raise ParamsFileError(f'{path}: a key with no name at line {line}')
        if not state.in_params:
            # node names (and namespaces) until ros__parameters: ns: {node: {...}} is ns/node
            if not key.startswith('ros__parameters'):
                state.node_ns.append(key)
                return
            if not state.node_ns:
                raise ParamsFileError(f'{path}: no node name before ros__parameters at line '
                                      f'{line}')
            name = '/'.join(state.node_ns)
            problem = _valid_section_name(name)
            if problem:
                raise ParamsFileError(f'{path}: section {name!r} at line {line}: {problem}')
            state.section = self.sections.setdefault(name, [])
            state.node_ns.pop()
            state.in_params = True
            return
        assert state.section is not None
        if state.new_map:
            state.parameter_ns.append(state.parameter)
            state.new_map = False
        state.empty_mapping = None
        # as rcl's find_parameter: the first entry of that name, else a new one; a nested key
        # renames the entry of its namespace, so that each nested key makes an entry of its own
        if state.parameter_ns:
            state.entry = _entry(state.section, state.parameter_ns[-1])
            state.entry[0] = f'{state.parameter_ns[-1]}.{key}'
        else:
            state.entry = _entry(state.section, key)
        state.parameter = state.entry[0]

    def _value(self, state: '_ParseState', event: Any, path: Path, line: int) -> None:
        if not state.in_params or state.section is None or not state.parameter:
            raise ParamsFileError(f'{path}: a value before ros__parameters at line {line}')
        if event.style not in ("'", '"') and not event.value:
            raise ParamsFileError(f'{path}: {state.parameter} has no value at line {line}')
        kind, value = scalar_value(event.value, event.style, event.tag)
        assert state.entry is not None
        slots = state.entry[1]
        if state.sequence is None:
            slots[kind] = value
            state.is_key = True
            return
        if state.sequence_kind is None:
            state.sequence_kind = kind
            slots[f'{kind}_array'] = state.sequence   # a new list replaces an older one
        elif state.sequence_kind != kind:
            raise ParamsFileError(f'{path}: {state.parameter}: a list of mixed types '
                                  f'({state.sequence_kind} and {kind}) at line {line}')
        state.sequence.append(value)

    def for_node(self, node_fqn: str | None) -> dict[str, Any]:
        """Return the parameters of the sections that apply (None: ``/**`` only), merged."""
        parameters: dict[str, Any] = {}
        for name, section in self.sections.items():
            if (name == '/**') if node_fqn is None else section_applies(name, node_fqn):
                for key, slots in section:
                    parameters[key] = next(slots[slot] for slot in _SLOTS if slot in slots)
        return parameters


def node_fqn(node: str) -> str:
    """Return a node's fully qualified name: ``kinematics`` is ``/kinematics``."""
    return node if node.startswith('/') else f'/{node}'


def _read_sections(path: str | os.PathLike | Sequence[str | os.PathLike]) -> _Sections:
    """Return the sections of the file(s) at ``path``, read as rcl reads them, in order."""
    paths = [path] if isinstance(path, (str, os.PathLike)) else list(path)
    sections = _Sections()
    for one in paths:
        one = Path(one)
        try:
            text = one.read_text(encoding='utf-8')
        except OSError as error:
            raise ParamsFileError(f'{one}: cannot read parameters file: {error.strerror}') \
                from None
        except UnicodeDecodeError:
            raise ParamsFileError(f'{one}: not a text file (UTF-8)') from None
        sections.read(one, text)
    return sections


def load_parameters(path: str | os.PathLike | Sequence[str | os.PathLike],
                    node: str = '') -> dict[str, Any]:
    """Return the flat parameters that ``node`` would get from the file(s) at ``path``.

    Read as rcl reads ``--params-file`` (:func:`scalar_value` for the types, sections matched
    as rclpy matches them: :func:`section_applies`; several files merge as rcl merges them).
    ``node`` is the node's name (``kinematics``, that is ``/kinematics``) or its fully
    qualified name (``/line2/kinematics``); empty: only the ``/**`` section. Raises
    :class:`ParamsFileError` for a missing file, YAML rcl refuses, an empty list or mapping
    (which rcl leaves unset), a list of mixed types, or a malformed section.
    """
    return _read_sections(path).for_node(node_fqn(node) if node else None)


def _namespaces() -> set[str]:
    return {name.split('.', 1)[0] for name in ALL_PARAMETERS if '.' in name}


def _refuse_sections_without_parameters(path: Path) -> None:
    """Refuse a top-level section with no ros__parameters beneath it (a misspelt key, say).

    rcl reads such a file and gives the section's keys to no node, silently; the check says so.
    """
    try:
        document = yaml.safe_load(path.read_text(encoding='utf-8'))
    except yaml.YAMLError:
        return   # load_parameters has refused what rcl cannot read; this is what it can
    if not isinstance(document, dict):
        return

    def has_parameters(tree: Any) -> bool:
        return isinstance(tree, dict) and any(
            str(key).startswith('ros__parameters') or has_parameters(value)
            for key, value in tree.items())

    for name, body in document.items():
        if not has_parameters(body):
            raise ParamsFileError(f'{path}: section {name!r} has no ros__parameters (rcl gives '
                                  'its keys to no node)')


def check_parameters_file(path: str | os.PathLike, node: str,
                          fqn: str | None = None) -> dict[str, Any]:
    """Return what :func:`load_parameters` does, after checking every key ``node`` gets.

    ``node`` names the node's schema (``kinematics``); ``fqn`` is the node's fully qualified
    name the file's sections are matched against (default ``/<node>``; ``/line2/kinematics``
    for a node started in namespace ``/line2``).

    Refused, with :class:`ParamsFileError` naming the file, the key and why: a value of the
    wrong type or out of its range (the parameter's schema), and an unknown key -- one in
    shaker_twin's namespaces (``geometry.``, ``trays.``, ``limits.``, ...) that no part of
    shaker_twin reads, or one in the node's own section that the node does not take -- with the
    nearest known name as a suggestion. Other keys of the ``/**`` section are left alone (other
    nodes may take them).
    """
    # read once: the node's parameters, and those of /** alone (the ones of other nodes too)
    sections = _read_sections(path)
    parameters = sections.for_node(fqn or (node_fqn(node) if node else None))
    _refuse_sections_without_parameters(Path(path))
    own = set(parameters) - set(sections.for_node(None))
    node_names = {spec.name for spec in NODE_PARAMETERS.get(node, ())}
    namespaces = _namespaces()
    for key, value in parameters.items():
        spec = ALL_PARAMETERS.get(key)
        if key in RENAMED_PARAMETERS:
            raise ParamsFileError(f'{path}: {key} is now called {RENAMED_PARAMETERS[key]} '
                                  '(shaker_twin 0.7.0): rename it')
        if spec is None:
            ours = key.split('.', 1)[0] in namespaces
            foreign = key in ROS_PARAMETERS or key.startswith('qos_overrides.')
            if ours or (key in own and not foreign and node in NODE_PARAMETERS):
                known = sorted(node_names if key in own and node_names else ALL_PARAMETERS)
                raise ParamsFileError(f'{path}: unknown parameter {key}'
                                      + did_you_mean(key, known))
            continue
        if isinstance(value, float) and math.isnan(value):
            raise ParamsFileError(f'{path}: {key}: value {value!r} is not a number')
        problem = spec.check(value)
        if problem:
            raise ParamsFileError(f'{path}: {problem}')
    return parameters
