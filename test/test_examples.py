# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The startup API: its examples run, and bad requests are refused before anything starts."""

from pathlib import Path
import socket
import subprocess
import sys

import pytest

from shaker_twin.parameters.files import ParamsFileError
from shaker_twin.process import RECORD_PROBLEM_PREFIXES
from shaker_twin.startup import ChildExited, IncompleteRecording, Recording, StartupError, Twin
from shaker_twin.startup.processes import Child, FastDdsProfiles

EXAMPLES = Path(__file__).resolve().parents[1] / 'examples'


def _run(script: str, *arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(EXAMPLES / script), *arguments],
                          capture_output=True, text=True, timeout=180)


@pytest.mark.ros_graph
def test_the_run_up_sweep_example_records_a_bag_that_validates(tmp_path):
    result = _run('run_up_sweep.py', str(tmp_path / 'sweep'), '--from', '4', '--to', '10',
                  '--seconds', '3')
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'levels at the end of the sweep:' in result.stdout
    assert 'validate: PASS' in result.stdout
    assert (tmp_path / 'sweep' / 'metadata.yaml').exists()


@pytest.mark.ros_graph
def test_the_two_conveyors_example_runs_two_namespaced_twins():
    result = _run('two_conveyors.py', '--seconds', '3')
    assert result.returncode == 0, result.stdout + result.stderr
    assert '/line1: crank set to 10 Hz; levels' in result.stdout
    assert '/line2: crank set to 4 Hz; levels' in result.stdout
    assert "'upper tray'" in result.stdout


@pytest.mark.ros_graph
def test_the_replayed_rig_example_follows_the_rig_and_fails_its_upper_tray():
    result = _run('replayed_rig.py', '--seconds', '4')
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'levels of the twin following the rig:' in result.stdout
    assert 'upper        FAIL' in result.stdout


@pytest.mark.parametrize('arguments, says', [
    ({'nodes': ('kinematics', 'rigg')}, "unknown node 'rigg'"),
    ({'parameters': {'crank_driver': {'frequency_hz': 80.0}}}, 'frequency_hz = 80 is above'),
    ({'parameters': {'crank_driver': {'frequncy_hz': 8.0}}}, 'did you mean frequency_hz'),
    ({'parameters': {'monitor': {'marker_rate_hz': 8.0}}}, 'monitor has no parameter'),
    ({'nodes': ('kinematics',), 'parameters': {'monitor': {}}}, 'which is not started'),
    ({'nodes': ('kinematics', 'monitor'), 'hold_crank': True},
     'hold_crank holds the crank driver or the simulated rig, and neither is started'),
    ({'namespace': '/line 2'}, "namespace '/line 2' is not a valid ROS name"),
    ({'namespace': '/2line'}, 'is not a valid ROS name'),
])
def test_bad_requests_are_refused_before_anything_starts(arguments, says):
    with pytest.raises(StartupError, match=says):
        Twin(**arguments)


def test_a_foxglove_port_in_use_or_a_host_without_a_port_is_refused_before_anything_starts():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(StartupError, match=f'cannot listen on 127.0.0.1 port {port}: '
                           'Address already in use'):
            Twin(foxglove=port)
    with pytest.raises(StartupError, match='foxglove_host .* needs foxglove=PORT'):
        Twin(foxglove_host='0.0.0.0')
    with pytest.raises(StartupError, match='port = 70000 is above'):
        Twin(foxglove=70000)


def test_a_bad_parameters_file_is_refused_before_anything_starts(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('kinematics:\n  ros__parameters:\n    marker_rate_hz: 5000.0\n')
    with pytest.raises(ParamsFileError, match='marker_rate_hz'):
        Twin(params_file=path)


@pytest.mark.ros_graph
def test_a_node_that_dies_is_reported_and_nothing_is_left_running():
    with pytest.raises(ChildExited) as caught:
        with Twin(nodes=('crank_driver', 'kinematics')) as twin:
            twin.wait_connected()
            kinematics = twin._children['kinematics'].process
            kinematics.kill()
            twin.run(5.0)
    assert caught.value.name == 'kinematics' and 'SIGKILL' in caught.value.how
    assert all(child.process.poll() is not None for child in twin._children.values())
    seen = []
    with Twin(nodes=('crank_driver',), on_exit=lambda name, how: seen.append(name)) as twin:
        twin.run(0.5)
        twin._children['crank_driver'].process.kill()
        twin.run(1.0)
    assert seen == ['crank_driver']


@pytest.mark.ros_graph
def test_in_one_process_the_nodes_answer_parameters_and_levels():
    with Twin(single_process=True, parameters={'crank_driver': {'ramp_time_s': 0.5}}) as twin:
        twin.wait_connected()
        twin.set_parameters('crank_driver', {'frequency_hz': 7.0})
        assert twin.get_parameter('crank_driver', 'frequency_hz') == 7.0
        with pytest.raises(StartupError, match='refused'):
            twin.set_parameters('kinematics', {'geometry.l_oa': 0.1})
        with pytest.raises(StartupError, match="no parameter 'frequncy_hz'; did you mean"):
            twin.get_parameter('crank_driver', 'frequncy_hz')
        with pytest.raises(StartupError, match="'rig' is not one of the started nodes"):
            twin.set_parameters('rig', {'x': 1})
        twin.run(1.0)
        assert set(twin.levels()) >= {'lower tray', 'intermediate tray', 'upper tray'}


@pytest.mark.ros_graph
def test_a_recorder_that_cannot_start_says_why(tmp_path):
    (tmp_path / 'taken').mkdir()
    with Twin(nodes=('crank_driver',)) as twin:
        with pytest.raises(ChildExited) as caught:
            twin.record(tmp_path / 'taken')
    assert 'exists already' in str(caught.value), caught.value


def test_a_recording_that_lost_messages_is_said_loudly(tmp_path, monkeypatch):
    # a stand-in recorder that reports a loss, as record does, and exits 1
    (tmp_path / 'lossy_record.py').write_text(
        "print('record: lost: /trays/upper/accel: 3 of 1000 messages', flush=True)\n"
        'raise SystemExit(1)\n')
    monkeypatch.setenv('PYTHONPATH', str(tmp_path))
    child = Child('record', [], lambda line: None, FastDdsProfiles(False),
                  module='lossy_record', problem_prefixes=RECORD_PROBLEM_PREFIXES)
    with pytest.raises(IncompleteRecording, match='the bag is incomplete: record: lost: '
                       '/trays/upper/accel: 3 of 1000') as caught:
        with Recording(child, 'bag'):
            child.process.wait(timeout=30)
    assert caught.value.problems == ['record: lost: /trays/upper/accel: 3 of 1000 messages']


def test_a_recording_cut_while_the_crank_runs_is_not_called_a_loss(tmp_path, monkeypatch):
    ends = 'record: unmatched at the ends: /trays/upper/accel: no message for 90 crank samples'
    (tmp_path / 'cut_record.py').write_text(f'print({ends!r}, flush=True)\nraise SystemExit(1)\n')
    monkeypatch.setenv('PYTHONPATH', str(tmp_path))
    child = Child('record', [], lambda line: None, FastDdsProfiles(False),
                  module='cut_record', problem_prefixes=RECORD_PROBLEM_PREFIXES)
    with Recording(child, 'bag') as recording:
        child.process.wait(timeout=30)
    assert recording.ends == [ends] and recording.problems == []
