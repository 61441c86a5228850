# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Every numeric option of every command, tried with the values users get wrong.

For each command's parser (walked, not listed by hand) and each numeric option: 0, a negative,
NaN, +inf, -inf and a huge value. Each ends in exit code 0 (or validate's 1: a check failed),
or in exit code 2 with one line naming the option, never a traceback, within a bounded time.
A value the parser takes is run for real: offline commands in this process, the ones that
start ROS nodes in a process of their own, bounded.
"""

import importlib
import subprocess
import sys

import pytest

BAD_VALUES = ('0', '-1', 'nan', 'inf', '-inf', '1e300')
COMMANDS = ('bringup', 'record', 'replay', 'repair', 'validate', 'rig_sim', 'figures', 'sweep')
#: Commands that start ROS nodes: a value they take is run in a process of its own.
ON_THE_GRAPH = ('bringup', 'record', 'replay')


@pytest.fixture(scope='module')
def twin_bag(tmp_path_factory):
    from shaker_twin.cli.rig_sim import main as rig_sim
    path = tmp_path_factory.mktemp('options') / 'twin'
    assert rig_sim(['-o', str(path), '--duration', '0.5', '--twin-only']) == 0
    return path


def _numeric_options(command):
    parser = importlib.import_module(f'shaker_twin.cli.{command}')._parser()
    options = []
    for action in parser._actions:
        # every number goes through a checked type: no bare float or int is left
        assert action.type not in (float, int), (command, action.option_strings)
        if getattr(action.type, 'checked_number', False):
            options.append((action.option_strings[-1], action.metavar or ''))
    return options


def _base(command, tmp_path, twin_bag):
    return {'bringup': [], 'record': ['-o', str(tmp_path / 'new_bag'), '--duration', '1'],
            'replay': [str(twin_bag), '--delay', '0'],
            'repair': [str(twin_bag), '-o', str(tmp_path / 'repaired')],
            'validate': [str(twin_bag)],
            'rig_sim': ['-o', str(tmp_path / 'rig'), '--duration', '0.2'],
            'figures': [], 'sweep': ['--from', '10', '--to', '10.5']}[command]


def _value(metavar, value):
    # TRAY=X or TRAY=R,P,Y options take a tray and one or three numbers
    if metavar.startswith('TRAY='):
        return 'upper=' + ','.join([value] + ['0'] * metavar.count(','))
    return value


CASES = [(command, option, metavar, value) for command in COMMANDS
         for option, metavar in _numeric_options(command) for value in BAD_VALUES]


def test_every_command_has_its_numbers_checked():
    assert {command for command, *_ in CASES} == set(COMMANDS) - {'repair'}
    assert len(CASES) > 100


@pytest.mark.parametrize('command, option, metavar, value', CASES,
                         ids=[f'{c}{o}={v}' for c, o, _, v in CASES])
def test_a_bad_number_is_one_line_and_exit_2_or_a_clean_run(command, option, metavar, value,
                                                            tmp_path, twin_bag, capsys):
    module = importlib.import_module(f'shaker_twin.cli.{command}')
    argv = [*_base(command, tmp_path, twin_bag), option, _value(metavar, value)]
    try:
        module._parser().parse_args(argv)
    except SystemExit as refused:
        err = capsys.readouterr().err
        assert refused.code == 2, err
        assert err.count('\n') == 1 and err.startswith(f'{command}: error: argument {option}'), err
        return
    if command in ON_THE_GRAPH:
        done = subprocess.run([sys.executable, '-m', f'shaker_twin.cli.{command}', *argv],
                              capture_output=True, text=True, timeout=120)
        code, err = done.returncode, done.stderr
    else:
        code = module.main(argv)
        err = capsys.readouterr().err
    allowed = (0, 1, 2) if command == 'validate' else (0, 2)
    assert code in allowed and 'Traceback' not in err, (code, err)
    if code == 2:
        assert err.count('\n') == 1, err


def test_a_legal_but_odd_jitter_is_said(tmp_path, capsys):
    from shaker_twin.cli.rig_sim import main as rig_sim
    assert rig_sim(['-o', str(tmp_path / 'jittery'), '--duration', '0.2', '--rate', '1000',
                    '--jitter-us', '2000']) == 0
    err = capsys.readouterr().err
    assert 'rig_sim: warning: --jitter-us 2000 is larger than the sample period' in err


@pytest.mark.parametrize('command, argv, says', [
    ('validate', ['missing_bag', '--params-file', 'no_such.yaml'], 'argument --params-file'),
    ('record', ['-o', '/no/such/folder/bag'], 'argument -o/--output'),
    ('rig_sim', ['-o', '.'], 'exists already'),
    ('record', ['-o', 'x', '--msg-dir', '/no/such'], 'argument --msg-dir'),
])
def test_unusable_files_and_folders_are_refused_before_any_work(command, argv, says, capsys):
    module = importlib.import_module(f'shaker_twin.cli.{command}')
    with pytest.raises(SystemExit) as refused:
        module._parser().parse_args(argv)
    err = capsys.readouterr().err
    assert refused.value.code == 2 and err.count('\n') == 1 and says in err, err


@pytest.mark.parametrize('command, argv', [
    ('record', ['-o', 'never_made', '--ros-args', '-r', '__ns:=bad name']),
    ('replay', ['BAG', '--ros-args', '--no-such-ros-flag']),
    ('bringup', ['--duration', '1', '--ros-args', '--no-such-ros-flag']),
])
def test_ros_arguments_rcl_refuses_are_one_line_and_exit_2(command, argv, tmp_path,
                                                           twin_bag):
    argv = [str(twin_bag) if item == 'BAG' else item for item in argv]
    done = subprocess.run([sys.executable, '-m', f'shaker_twin.cli.{command}', *argv],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    # one line of ours (rcl may log its own first)
    assert done.returncode == 2 and 'Traceback' not in done.stderr, done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith(f'{command}: error: --ros-args: ')
    assert not (tmp_path / 'never_made').exists()
