# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The contract's check of a bag the package writes: every message decodes both ways."""

from pathlib import Path

from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader

from shaker_twin.bags.writer import TYPESTORE
from shaker_twin.nodes.messages import message_class


def assert_every_message_decodes(bag: Path) -> dict[str, int]:
    """Decode every message of ``bag`` with rosbags (strict) and with rclpy; count per topic.

    rclpy needs the type installed: without a ROS install tf2_msgs is not (the wheels lack
    it), so ``/tf_static`` is decoded strictly by rosbags only; on a ROS install, both ways.
    """
    counts: dict[str, int] = {}
    with AnyReader([Path(bag)]) as reader:
        for connection, _, data in reader.messages():
            TYPESTORE.deserialize_cdr(data, connection.msgtype)
            try:
                kind = message_class(connection.msgtype)
            except LookupError:
                assert connection.msgtype == 'tf2_msgs/msg/TFMessage', connection.msgtype
            else:
                deserialize_message(bytes(data), kind)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    return counts
