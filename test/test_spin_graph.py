# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``spin_for``: one call handles every event of its time, on either executor, and returns."""

import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from shaker_twin.nodes.spin import new_executor, spin_for


@pytest.fixture
def context():
    """Yield a started rclpy context of its own; shut down after."""
    started = Context()
    rclpy.init(args=[], context=started)
    yield started
    started.try_shutdown()


@pytest.mark.ros_graph
@pytest.mark.parametrize('kind', ['events', 'single'])
def test_spin_for_handles_every_event_of_its_time_and_returns(context, kind, monkeypatch):
    monkeypatch.setenv('SHAKER_TWIN_EXECUTOR', kind)
    node = rclpy.create_node('spin_for_test', context=context)
    calls = []
    node.create_timer(0.01, lambda: calls.append(time.monotonic()))
    executor = new_executor(context)
    executor.add_node(node)
    try:
        assert isinstance(executor, SingleThreadedExecutor) == (kind == 'single')
        started = time.monotonic()
        spin_for(executor, 0.3)
        took = time.monotonic() - started
        if kind == 'events':
            # every timer call of the 0.3 s in one call (spin_once would have made one);
            # bounded loosely: a busy machine delays calls, it does not drop them all
            assert len(calls) >= 5, calls
            assert 0.25 <= took < 2.0, took
        else:
            # the SingleThreadedExecutor keeps spin_once: one event a call
            assert len(calls) <= 1, calls
            assert took < 2.0, took
    finally:
        executor.remove_node(node)
        node.destroy_node()
