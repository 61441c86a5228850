# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The subscriptions read by polling follow their owner's names: a remap for that node only
reaches them, and a node rename does not rename their hidden reader."""

import pytest
import rclpy
from rclpy.context import Context

from shaker_twin import topics


@pytest.fixture
def context_with():
    """Yield a starter of rclpy contexts with given arguments; each is shut down after."""
    started = []

    def start(*ros_args):
        context = Context()
        rclpy.init(args=['--ros-args', *ros_args], context=context)
        started.append(context)
        return context
    yield start
    for context in started:
        context.try_shutdown()


@pytest.mark.ros_graph
def test_a_remap_for_the_node_only_reaches_its_polled_accelerometers(context_with):
    from shaker_twin.nodes.monitor import MonitorNode
    context = context_with('-r', 'monitor:rig/upper/imu:=/sensors/upper',
                           '-r', 'other:rig/lower/imu:=/elsewhere')
    node = MonitorNode(context=context)
    try:
        assert node._reader.get_name() == '_monitor_reader'
        assert node._imu_subscriptions['upper'].topic_name == '/sensors/upper'
        # a remap for another node reaches none of them
        assert node._imu_subscriptions['lower'].topic_name == '/' + topics.rig_imu('lower')
    finally:
        node.destroy_node()


@pytest.mark.ros_graph
def test_a_renamed_node_keeps_its_reader_apart(context_with):
    from shaker_twin.nodes.monitor import MonitorNode
    context = context_with('-r', '__node:=line2_monitor', '-r', '__ns:=/line2')
    node = MonitorNode(context=context)
    try:
        assert node.get_fully_qualified_name() == '/line2/line2_monitor'
        # its reader is its own node, in its namespace, not a second line2_monitor
        assert node._reader.get_fully_qualified_name() == '/line2/_monitor_reader'
        assert node._imu_subscriptions['upper'].topic_name == '/line2/' + topics.rig_imu('upper')
    finally:
        node.destroy_node()
