# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The QoS of every topic, in one place (documented in docs/nodes.md's topic table).

Publishers are RELIABLE, so reliable and best-effort (sensor-data) subscribers both connect.
Subscribers of streams are BEST_EFFORT, so they connect to reliable and best-effort publishers
alike (a real encoder driver is often best-effort); their deep queues ride out a busy moment.
"""

import copy
import hashlib
import os
from pathlib import Path
import tempfile
from xml.sax.saxutils import quoteattr

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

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
    'material': ([], [topics.CRANK, *(topics.rig_imu(tray) for tray in TRAYS)],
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
#: How often a running participant announces itself after that [s]; Fast DDS's default is every
#: 3 s. A process started later with Fast DDS's defaults (a user's script, a plotter) finds a
#: process of the twin only at the twin's next announcement: a plain subscriber started beside
#: a running crank_driver was measured to get its first sample after 0.75-0.95 s in most tries
#: with the default, and after 0.04-0.17 s with announcements every 0.1 s. Each is one datagram
#: of about 0.5 KiB to each peer; BENCHMARKS.md, "discovery", has the cost.
LEASE_ANNOUNCEMENT_PERIOD_S = 0.2
#: How long a shared-memory port's reader may sleep before Fast DDS declares the port broken
#: [ms]. Its default is 1000: a process of the twin held up for more than a second (SIGSTOP, a
#: machine too busy for it) got its ports declared broken, and every writer sending to it then
#: rebuilt the port on each message, in semaphore and file calls, far slower than the stream:
#: the simulated rig, feeding a stopped kinematics, published its accelerometers late and the
#: monitor saw the rig go STALE and the twin "keeping up" with a crank that no longer came
#: (RELIABILITY.md, "Load and soak"). Five seconds outlasts the 0.5-3 s stops a busy machine gives;
#: while the port is full, what is sent to it is dropped at no cost (a reliable reader gets it
#: again from the writer's history, a best-effort one counts it lost). A reader dead for good
#: is still found, that much later.
SHARED_MEMORY_HEALTH_TIMEOUT_MS = 5000
#: Set by the user (or a test) to choose Fast DDS's transports; the twin's then leaves them be.
#: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` does too (rmw_fastrtps sets the transports).
BUILTIN_TRANSPORTS_VARIABLE = 'FASTDDS_BUILTIN_TRANSPORTS'
DISCOVERY_RANGE_VARIABLE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
#: The roles whose stream readers take a payload for each sample and free it when it is taken
#: (Fast DDS's DYNAMIC history memory), instead of rmw_fastrtps's pool of payloads that each
#: grow to the largest sample they ever held and are kept: the recorder's 14 readers of 10 s
#: each kept every payload a stall had once reached, and its resident memory stepped up 8 MiB
#: after one slow spell of the host in an hour, and never came down (RELIABILITY.md, "Load
#: and soak"). A malloc and a free per sample are well under a microsecond each.
FREED_PAYLOAD_ROLES = frozenset({'record'})
#: rmw_fastrtps takes the history memory policy (and leaves data sharing as given) from the
#: profiles file only where this is ``1``; it then takes them for every endpoint, so the
#: profiles name rmw's own choices for the others (PREALLOCATED_WITH_REALLOC, no data sharing).
QOS_FROM_XML_VARIABLE = 'RMW_FASTRTPS_USE_QOS_FROM_XML'
#: The environment variable Fast DDS 2 (Jazzy's) reads its XML profiles file from.
PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
#: What the folders of the twin's own profiles files are called (so a process started by
#: bringup, which was given one, is not told that the user set a profiles file).
PROFILES_FOLDER_PREFIX = 'shaker_twin-fastdds-'


def fast_dds_profiles(roles: list[str], preallocate: bool = True,
                      shared_memory: bool | None = None) -> str:
    """Return a Fast DDS profiles file (XML) for a process of the twin that has ``roles``.

    It always holds the default participant profile, with more initial announcements
    (:data:`INITIAL_ANNOUNCEMENTS`), so that processes started together discover each other at
    once. With ``shared_memory`` the participant's shared-memory transport is the twin's own,
    whose ports outlast a stopped reader (:data:`SHARED_MEMORY_HEALTH_TIMEOUT_MS`), beside
    UDPv4 as Fast DDS's defaults have them. By default it is, unless the transports are chosen
    elsewhere: by the user (``FASTDDS_BUILTIN_TRANSPORTS``), or by rmw_fastrtps, which for
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` adds a shared-memory and a UDPv4 transport of
    its own after the profile's (two shared-memory transports on one participant were seen to
    lose a replay's first messages to a subscriber already running). With ``preallocate`` it
    also allocates the stream histories of ``roles``: Fast DDS grows each history on demand,
    up to its depth, and never gives the memory back, so every time a reader falls further
    behind than ever before (a busy moment), resident memory steps up. Allocating every
    history at its depth when the endpoint is created makes memory flat from the start, at a
    cost known up front (about 0.45 KiB a sample written and 0.55 KiB a sample read,
    measured), and takes allocation out of the 1 kHz path; the recorder's readers, whose
    payloads are freed once taken (:data:`FREED_PAYLOAD_ROLES`), allocate per sample instead.
    rmw_fastrtps applies a
    ``<data_writer>`` or ``<data_reader>`` profile named after the fully qualified topic; the
    ROS QoS (depth, reliability, durability) still comes from the code. Topics are taken in
    the root namespace, as ``bringup`` runs them.
    """
    endpoints = []
    for role in roles if preallocate else []:
        if role not in STREAM_ENDPOINTS:
            continue               # a viewer (foxglove_server) reads what it keeps on demand
        written, read, read_depth = STREAM_ENDPOINTS[role]
        endpoints += [('data_writer', topic, STREAM_DEPTH) for topic in written]
        endpoints += [('data_reader', topic, read_depth) for topic in read]
    if shared_memory is None:
        shared_memory = BUILTIN_TRANSPORTS_VARIABLE not in os.environ and os.environ.get(
            DISCOVERY_RANGE_VARIABLE, '').upper() != 'LOCALHOST'
    transports, descriptors = '', ''
    if shared_memory:
        descriptors = (
            '    <transport_descriptors>\n'
            '      <transport_descriptor><transport_id>shaker_twin_shm</transport_id><type>SHM'
            '</type><healthy_check_timeout_ms>'
            f'{SHARED_MEMORY_HEALTH_TIMEOUT_MS}</healthy_check_timeout_ms>'
            '</transport_descriptor>\n'
            '      <transport_descriptor><transport_id>shaker_twin_udp</transport_id><type>UDPv4'
            '</type></transport_descriptor>\n'
            '    </transport_descriptors>\n')
        transports = ('<userTransports><transport_id>shaker_twin_shm</transport_id>'
                      '<transport_id>shaker_twin_udp</transport_id></userTransports>'
                      '<useBuiltinTransports>false</useBuiltinTransports>')
    period_ns = round(ANNOUNCEMENT_PERIOD_S * 1e9)
    lease_seconds, lease_ns = divmod(round(LEASE_ANNOUNCEMENT_PERIOD_S * 1e9), 1_000_000_000)
    participant = (
        f'{descriptors}'
        '    <participant profile_name="shaker_twin_participant" is_default_profile="true">\n'
        f'      <rtps>{transports}<builtin><discovery_config><initialAnnouncements>'
        f'<count>{INITIAL_ANNOUNCEMENTS}</count><period><nanosec>{period_ns}</nanosec>'
        '</period></initialAnnouncements><leaseAnnouncement>'
        f'<sec>{lease_seconds}</sec><nanosec>{lease_ns}</nanosec></leaseAnnouncement>'
        '</discovery_config></builtin></rtps>\n'
        '    </participant>')
    memory = frees_payloads(roles, preallocate)
    # with the memory policy taken from the file, every endpoint needs rmw's own choices named
    defaults = [
        f'    <{kind} profile_name="shaker_twin_{kind}" is_default_profile="true">\n'
        f'      {_memory_policy(kind, False)}\n'
        f'    </{kind}>' for kind in ('data_writer', 'data_reader')] if memory else []
    profiles = '\n'.join([participant, *defaults] + [
        f'    <{kind} profile_name={quoteattr("/" + topic)}>\n'
        f'      <topic><resourceLimitsQos><allocated_samples>{depth}</allocated_samples>'
        f'</resourceLimitsQos></topic>\n'
        + (f'      {_memory_policy(kind, kind == "data_reader")}\n' if memory else '') +
        f'    </{kind}>' for kind, topic, depth in dict.fromkeys(endpoints)])
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
            f'  <profiles>\n{profiles}\n  </profiles>\n</dds>\n')


def frees_payloads(roles: list[str], preallocate: bool = True) -> bool:
    """Tell whether the profiles of ``roles`` set their own history memory policy.

    Where they do, the process must run with ``RMW_FASTRTPS_USE_QOS_FROM_XML=1``
    (:func:`profiles_environment`), or rmw_fastrtps overrides the policy.
    """
    return preallocate and any(role in FREED_PAYLOAD_ROLES for role in roles)


def _memory_policy(kind: str, freed: bool) -> str:
    """Return an endpoint profile's history memory policy and data sharing, as XML."""
    policy = 'DYNAMIC' if freed else 'PREALLOCATED_WITH_REALLOC'
    return (f'<historyMemoryPolicy>{policy}</historyMemoryPolicy>'
            '<qos><data_sharing><kind>OFF</kind></data_sharing></qos>')


def profiles_environment(roles: list[str], path: str, preallocate: bool = True) -> dict[str, str]:
    """Return the environment that gives a process of ``roles`` the profiles file ``path``.

    ``RMW_FASTRTPS_USE_QOS_FROM_XML`` is always set, ``1`` or ``0``: a recorder's ``1`` left in
    the environment of a script that goes on to start nodes would make theirs take Fast DDS's
    own default memory policy from files that name none.
    """
    return {PROFILES_VARIABLE: path,
            QOS_FROM_XML_VARIABLE: '1' if frees_payloads(roles, preallocate) else '0'}


def users_profiles_file() -> str | None:
    """Return the Fast DDS profiles file the user set, or None (unset, or one of the twin's).

    One of the twin's own (bringup's, or one :func:`use_twin_discovery` wrote, which stays in
    the environment of the process that called it: a script that ran ``record`` and then starts
    a ``Twin``) is not the user's choice, and does not stop the twin from giving its own.
    """
    given = os.environ.get(PROFILES_VARIABLE)
    if not given or Path(given).parent.name.startswith(PROFILES_FOLDER_PREFIX):
        return None
    return given


def use_twin_discovery(roles: list[str]) -> str:
    """Give this process the twin's Fast DDS profiles, unless it has a profiles file already.

    Called before the process's first participant starts (``rclpy.init``): every process of
    the package discovers, and is discovered, as bringup's do (:func:`fast_dds_profiles` for
    ``roles``, the stream histories allocated up front). The file is written once per user and
    content, in a folder of the temporary directory, and kept (a few KiB; a process killed
    leaves nothing half-done). Returns what to say once: a line when
    ``FASTRTPS_DEFAULT_PROFILES_FILE`` names a file of the user's own, which is left to rule;
    '' otherwise (bringup's children are given the twin's and say nothing).
    """
    given = users_profiles_file()
    if given:
        return (f'{PROFILES_VARIABLE} is set ({given}): its discovery settings and histories '
                "rule, not the twin's")
    folder = Path(tempfile.gettempdir()) / f'{PROFILES_FOLDER_PREFIX}{os.getuid()}'
    if os.environ.get(PROFILES_VARIABLE) and Path(os.environ[PROFILES_VARIABLE]).parent != folder:
        return ''                   # bringup's, written for this process's role
    # none, or one this function wrote for another role (an earlier call in this process, or
    # in the process that started this one): this process's own
    text = fast_dds_profiles(roles)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = folder / f'{"+".join(roles) or "participant"}-{digest}.xml'
    if not path.is_file():
        folder.mkdir(mode=0o700, exist_ok=True)
        partial = path.with_suffix(f'.{os.getpid()}.partial')
        partial.write_text(text, encoding='utf-8')
        partial.replace(path)       # whole or not at all, whoever else writes it meanwhile
    os.environ.update(profiles_environment(roles, str(path)))
    return ''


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


def adapted_qos(offers: list[QoSProfile], depth: int) -> QoSProfile:
    """Return the QoS to subscribe with to publishers offering ``offers``, as rosbag2 adapts.

    Reliable when every publisher is, else best effort (which takes both); transient local
    when every publisher is, so a latched message (``/tf_static``'s) published before the
    subscription is taken too.
    """
    reliable = bool(offers) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offers)
    latched = bool(offers) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                   for p in offers)
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def with_overrides(profile: QoSProfile, override: dict) -> QoSProfile:
    """Return ``profile`` with the policies of one topic's QoS override applied.

    ``override`` is one entry of :func:`shaker_twin.bags.qos_overrides.load_qos_overrides`:
    short policy names, durations in nanoseconds.
    """
    policies = {'history': HistoryPolicy, 'reliability': ReliabilityPolicy,
                'durability': DurabilityPolicy, 'liveliness': LivelinessPolicy}
    changed = copy.copy(profile)        # every policy, whatever rclpy adds; then the file's
    for key, value in override.items():
        if key in policies:
            value = policies[key][value.upper()]
        elif key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            value = Duration(nanoseconds=value)
        setattr(changed, key, value)
    return changed
