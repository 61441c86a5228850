# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The material node on a real graph: its statuses follow the crank speed and the feed."""

import subprocess
import sys
import time

import pytest

from shaker_twin.startup import Twin

TRAYS = ('lower', 'intermediate', 'upper')


def _wait(twin: Twin, condition, timeout: float, what: str) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        statuses = twin.material()
        if condition(statuses):
            return statuses
        twin.run(0.2)
    raise AssertionError(f'{what} within {timeout} s; the material said {twin.material()}')


def _levels(statuses) -> dict:
    return {tray: statuses.get(f'{tray} tray', {}).get('level') for tray in TRAYS}


@pytest.mark.ros_graph
def test_the_statuses_follow_a_crank_speed_change_and_the_feed():
    with Twin(('crank_driver', 'kinematics', 'material'),
              parameters={'crank_driver': {'ramp_time_s': 0.5},
                          'material': {'update_rate_hz': 5.0}}) as twin:
        twin.wait_connected()
        statuses = _wait(twin, lambda s: _levels(s) == dict.fromkeys(TRAYS, 'OK'), 90.0,
                         'every tray conveys and screens at 10 Hz')
        upper = statuses['upper tray']['values']
        assert upper['frequency_hz'] == pytest.approx(10.0, rel=0.01)
        assert upper['speed_m_s'] == pytest.approx(0.203, rel=0.02)
        assert upper['rate_in_kg_s'] == pytest.approx(0.02, rel=1e-3)
        twin.set_parameters('crank_driver', {'frequency_hz': 3.0})
        statuses = _wait(twin, lambda s: _levels(s) == dict.fromkeys(TRAYS, 'ERROR'), 20.0,
                         'no tray conveys at 3 Hz')
        assert 'not conveyed' in statuses['upper tray']['message']
        twin.set_parameters('crank_driver', {'frequency_hz': 10.0})
        _wait(twin, lambda s: _levels(s)['upper'] == 'OK', 20.0, 'the upper tray conveys again')
        twin.set_parameters('material', {'feed.rate': 0.04})
        _wait(twin, lambda s: abs(s['upper tray']['values']['rate_in_kg_s'] - 0.04) < 1e-6,
              10.0, 'the new feed reaches the upper tray')


@pytest.mark.ros_graph
def test_a_material_that_cannot_be_used_stops_the_node_with_its_parameter_named():
    result = subprocess.run(
        [sys.executable, '-m', 'shaker_twin.nodes.material', '--ros-args', '-p',
         'material.mass_fractions:=[0.5, 0.4]'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert 'material.mass_fractions has 2 values for 12 material.sizes' in result.stderr
    assert 'Traceback' not in result.stderr


@pytest.mark.ros_graph
def test_on_a_rig_it_reads_the_accelerometers_themselves():
    # no monitor: the material turns rig/<tray>/imu into machine_frame itself, with the same
    # mountings (here the upper sensor turned a quarter turn and its messages saying nothing
    # of their orientation), and the upper sensor reads 8 % high
    mounting = {'rig.upper.mounting.yaw': 1.5708}
    with Twin(('rig', 'material'),
              parameters={'rig': {'ramp_time_s': 0.5, 'unknown_orientation': True,
                                  'fault.upper.amplitude_error': 0.08, **mounting},
                          'material': {'motion_source': 'rig', 'update_rate_hz': 5.0,
                                       **mounting}}) as twin:
        twin.wait_connected()

        def scaled(statuses):
            scales = [statuses.get(f'{tray} tray', {}).get('values', {}).get('amplitude_scale')
                      for tray in TRAYS]
            return all(scale is not None for scale in scales)

        _wait(twin, scaled, 90.0, 'each tray scaled to its accelerometer')
        # each estimate is from 0.4 s of samples and moves by about 0.02: a few, averaged
        scales = {tray: [] for tray in TRAYS}
        for _ in range(8):
            twin.run(0.5)
            for tray in TRAYS:
                scales[tray].append(twin.material()[f'{tray} tray']['values']['amplitude_scale'])
        assert sum(scales['upper']) / 8 == pytest.approx(1.08, abs=0.015), scales
        assert sum(scales['lower']) / 8 == pytest.approx(1.0, abs=0.015), scales
        values = twin.material()['upper tray']['values']
        assert values['motion_source'] == 'rig' and values['dropped'] == 0
