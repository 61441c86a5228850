# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The QoS of every topic, in one place (documented in docs/nodes.md's topic table).

Publishers are RELIABLE, so reliable and best-effort (sensor-data) subscribers both connect.
Subscribers of streams are BEST_EFFORT, so they connect to reliable and best-effort publishers
alike (a real encoder driver is often best-effort); their deep queues ride out a busy moment.
"""

from xml.sax.saxutils import quoteattr

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from shaker_twin import topics
from shaker_twin.model.mechanism.geometry import TRAYS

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
#: The material node's: the crank's latest few samples (its speed), and a short contiguous
#: stretch of each rig tray's accelerations (their amplitude): all it needs of 1 kHz streams,
#: so the rest never reaches Python.
MATERIAL_CRANK = QoSProfile(depth=20, reliability=ReliabilityPolicy.BEST_EFFORT,
                            history=HistoryPolicy.KEEP_LAST)
MATERIAL_RIG = QoSProfile(depth=400, reliability=ReliabilityPolicy.BEST_EFFORT,
                          history=HistoryPolicy.KEEP_LAST)

#: The recorder's subscriptions: ten seconds of a 1 kHz topic, so that a recorder held up by a
#: busy machine catches up instead of losing what the publishers' histories no longer hold.
RECORDER_DEPTH = 10000

#: The high-rate endpoints of each process of the twin: (topics written, topics read, depth
#: of what it reads). The monitor reads no pose or twist; the recorder reads everything.
STREAM_ENDPOINTS = {
    'crank_driver': ([topics.CRANK], [], STREAM_DEPTH),
    'kinematics': (list(topics.OUTPUTS), [topics.CRANK], STREAM_DEPTH),
    'monitor': ([*(topics.rig_accel(tray) for tray in TRAYS)],
                [topics.CRANK, topics.CRANK_WRENCH, *topics.TRAY_ACCELERATIONS.values(),
                 *(topics.rig_imu(tray) for tray in TRAYS)], STREAM_DEPTH),
    'rig': ([topics.CRANK, *(topics.rig_imu(tray) for tray in TRAYS)], [], STREAM_DEPTH),
    'material': ([], [topics.CRANK, *(topics.rig_accel(tray) for tray in TRAYS)],
                 STREAM_DEPTH),
    'record': ([], [topics.CRANK, *topics.OUTPUTS, *(topics.rig_imu(tray) for tray in TRAYS)],
               RECORDER_DEPTH),
}


#: How many times, and how often [s], a starting participant announces itself. Fast DDS's
#: default is 5 times in 0.5 s; processes started together (bringup's) were measured to miss
#: one another's then, about one start in two, and to find each other only at the next periodic
#: announcement, 3 to 4 s later (bringup's table waited that long). Twenty in 2 s cover a busy
#: start; each is one small datagram.
INITIAL_ANNOUNCEMENTS, ANNOUNCEMENT_PERIOD_S = 20, 0.1


def fast_dds_profiles(roles: list[str], preallocate: bool = True) -> str:
    """Return a Fast DDS profiles file (XML) for a process of the twin that has ``roles``.

    It always holds the default participant profile, with more initial announcements
    (:data:`INITIAL_ANNOUNCEMENTS`), so that processes started together discover each other at
    once. With ``preallocate`` it also allocates the stream histories of ``roles``: Fast DDS
    grows each history on demand, up to its depth, and never gives the memory back, so every
    time a reader falls further behind than ever before (a busy moment), resident memory steps
    up. Allocating every history at its depth when the endpoint is created makes memory flat
    from the start, at a cost known up front (about 0.45 KiB a sample written and 0.55 KiB a
    sample read, measured), and takes allocation out of the 1 kHz path. rmw_fastrtps applies a
    ``<data_writer>`` or ``<data_reader>`` profile named after the fully qualified topic; the
    ROS QoS (depth, reliability, durability) still comes from the code. Topics are taken in
    the root namespace, as ``bringup`` runs them.
    """
    endpoints = []
    for role in roles if preallocate else []:
        written, read, read_depth = STREAM_ENDPOINTS[role]
        endpoints += [('data_writer', topic, STREAM_DEPTH) for topic in written]
        endpoints += [('data_reader', topic, read_depth) for topic in read]
    period_ns = round(ANNOUNCEMENT_PERIOD_S * 1e9)
    participant = (
        '    <participant profile_name="shaker_twin_participant" is_default_profile="true">\n'
        '      <rtps><builtin><discovery_config><initialAnnouncements>'
        f'<count>{INITIAL_ANNOUNCEMENTS}</count><period><nanosec>{period_ns}</nanosec>'
        '</period></initialAnnouncements></discovery_config></builtin></rtps>\n'
        '    </participant>')
    profiles = '\n'.join([participant] + [
        f'    <{kind} profile_name={quoteattr("/" + topic)}>\n'
        f'      <topic><resourceLimitsQos><allocated_samples>{depth}</allocated_samples>'
        f'</resourceLimitsQos></topic>\n'
        f'    </{kind}>' for kind, topic, depth in dict.fromkeys(endpoints)])
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
            f'  <profiles>\n{profiles}\n  </profiles>\n</dds>\n')


#: linkage/markers and /diagnostics (low rate; a late subscriber gets the next one). Deep
#: enough for 3 s of markers at 30 Hz: with two twins recording on two cores, a recorder fell
#: more than the 10 of the old depth behind and lost markers.
STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    history=HistoryPolicy.KEEP_LAST)

#: The latest value only, kept for late subscribers: /tf_static, as tf2_ros's
#: StaticTransformBroadcaster offers it, and the drive's commanded speed.
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF_STATIC = LATCHED
