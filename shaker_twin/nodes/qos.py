# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The QoS of every topic, in one place (documented in the README's topic table).

Publishers are RELIABLE, so reliable and best-effort (sensor-data) subscribers both connect.
Subscribers of streams are BEST_EFFORT, so they connect to reliable and best-effort publishers
alike (a real encoder driver is often best-effort); their deep queues ride out a busy moment.
"""

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

#: The streams' history: 5 s at 1 kHz. A reliable subscriber is only as safe as the
#: publisher's history: one that falls behind by more than ``depth`` samples loses the oldest.
#: At 100 a recorder held up for a tenth of a second on a busy machine was seen losing crank
#: samples; at 1000, a 10-minute soak of the whole twin with recording on two loaded cores
#: lost 151 of 6.6 million outputs (BENCHMARKS.md, "soak"). About 100 bytes a message.
STREAM_DEPTH = 5000
#: crank/joint_state, trays/*/{pose,twist,accel}, drive/* as published.
STREAM_PUBLISHER = QoSProfile(depth=STREAM_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                              history=HistoryPolicy.KEEP_LAST)
#: crank/joint_state, trays/*/accel and drive/crank_wrench as subscribed by the twin's nodes.
STREAM_SUBSCRIBER = QoSProfile(depth=STREAM_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                               history=HistoryPolicy.KEEP_LAST)
#: linkage/markers and /diagnostics (low rate; a late subscriber gets the next one).
STATUS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                    history=HistoryPolicy.KEEP_LAST)
