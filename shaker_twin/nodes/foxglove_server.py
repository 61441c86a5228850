# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``foxglove_server``: the live twin in the Foxglove app, with no ROS on the viewer's machine.

Serves the topics of the graph over the Foxglove WebSocket protocol with the vendor's SDK
(``foxglove-sdk``): each topic whose type rosbags' Jazzy store describes, and which is
installed here, is advertised as a channel with its ``ros2msg`` schema, and its messages go out
as the CDR bytes they travelled in, so the app decodes them itself: plots of the trays' poses,
velocities and accelerations, the 3D panel with ``linkage/markers`` and ``/tf_static``,
``/diagnostics``, the material's figures. The layout
``share/shaker_twin/config/shaker_twin.foxglove.json`` arranges them.

Nothing is taken from a topic until a viewer subscribes to its channel. Then the twin's
high-rate streams (the crank, the tray outputs, the drive wrenches, the rig's accelerometers:
1 kHz) are thinned for the viewer to ``max_rate_hz``: a best-effort reader that keeps only the
newest message, not spun by the executor (what it does not keep never reaches Python), is read
at that rate; every other topic is forwarded whole. The streams are known by their names
relative to the twin's namespace, whatever it is. Each message is logged with its reception time.

``bringup --foxglove`` and the startup API run it in the kinematics process
(:mod:`shaker_twin.nodes.composed`), where the tray streams reach its readers with no transport;
run on its own, every 1 kHz sample of a watched stream is still delivered to this process.

Loopback only (``host`` 127.0.0.1) unless ``host`` says otherwise; then anyone who reaches that
address can watch, and the node says so. A port in use or an address that cannot be bound ends
it at start-up with one line (exit code 2).
"""

import socket
import sys
import threading
from typing import Any

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from shaker_twin import topics
from shaker_twin.bags.writer import TYPESTORE
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.nodes.clock import tick_timer
from shaker_twin.nodes.declare import checker, declare
from shaker_twin.nodes.messages import message_class
from shaker_twin.nodes.qos import adapted_qos
from shaker_twin.nodes.queued import polled_node, polled_subscription, take_queued_with_info
from shaker_twin.nodes.spin import spin_node
from shaker_twin.parameters.registry import NODE_PARAMETERS
from shaker_twin.process import UserError

NAME = 'foxglove_server'
#: The twin's high-rate streams (relative names), thinned for the viewer.
FAST_TOPICS = (topics.CRANK, *topics.OUTPUTS, *(topics.rig_imu(tray) for tray in TRAYS),
               *(topics.rig_accel(tray) for tray in TRAYS))
#: Topics every node has, of no use to a viewer of the twin.
LEFT_OUT = ('/rosout', '/parameter_events')
#: How often the graph is looked at for topics to advertise [s].
DISCOVERY_PERIOD_S = 1.0
#: Most messages of a topic forwarded whole at one tick (a deeper queue keeps the newest).
WHOLE_DEPTH = 100
LOOPBACK = ('127.0.0.1', 'localhost', '::1')
#: How a thinned stream is read: its newest sample only, best effort (which a reliable
#: publisher serves too, without waiting for this reader's acknowledgements).
THINNED = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                     history=HistoryPolicy.KEEP_LAST)


def port_problem(host: str, port: int) -> str | None:
    """Return why a Foxglove server could not listen on ``host`` ``port`` (None: it can).

    For a supervisor to refuse at once, before any process starts, what the node would end
    with; the socket is bound as the SDK binds its own (address reuse on), and let go.
    """
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except OSError as error:
        return f'the Foxglove server cannot listen on {host}: {error.strerror or error}'
    family, kind, protocol, _, address = infos[0]
    with socket.socket(family, kind, protocol) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
            probe.listen()
        except OSError as error:
            return (f'the Foxglove server cannot listen on {host} port {port}: '
                    f'{error.strerror or error}')
    return None


class FoxgloveServer(Node):
    """Advertises the graph's topics to Foxglove viewers and forwards what they subscribe to."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        try:
            import foxglove
        except ImportError:
            raise UserError('the Foxglove server needs the foxglove-sdk package: '
                            'pip install foxglove-sdk') from None
        self._foxglove = foxglove
        specs = NODE_PARAMETERS[NAME]
        self._values = declare(self, specs)
        self.add_on_set_parameters_callback(checker(specs))
        host, port = self._values['host'], self._values['port']
        self._viewer_context = foxglove.Context()
        self._lock = threading.Lock()
        #: How many viewers subscribe to each topic (the SDK's threads count, the timer reads).
        self._viewers: dict[str, int] = {}
        try:
            self._server = foxglove.start_server(name='shaker_twin', host=host, port=port,
                                                 server_listener=self,
                                                 context=self._viewer_context)
        except RuntimeError as error:
            raise UserError(f'the Foxglove server cannot listen on {host} port {port}: '
                            f'{str(error).removeprefix("FoxgloveError: ")}') from None
        self.port = self._server.port
        self._reader = polled_node(self, f'{NAME}_reader')
        self._channels: dict[str, Any] = {}
        #: The message class of each channel's topic.
        self._kinds: dict[str, type] = {}
        #: Topics that cannot be served (no definition, not installed): not looked at again.
        self._unservable: set[str] = set()
        #: The reader's subscription of each topic a viewer watches (not rclpy's own
        #: ``_subscriptions``, which the node keeps of its own), and how many of its messages
        #: one tick forwards at most: one of a thinned stream (a 1 kHz stream refills while a
        #: slow tick takes, so "until none is left" forwarded two or three at a tick: 57 a
        #: second at 50, seen in CI), else WHOLE_DEPTH.
        self._forwarded: dict[str, tuple[Subscription, int]] = {}
        tick_timer(self, DISCOVERY_PERIOD_S, self._advertise)
        tick_timer(self, 1.0 / self._values['max_rate_hz'], self._forward)
        self._advertise()
        where = f'ws://{host}:{self.port}'
        if host in LOOPBACK:
            self.get_logger().info(f'Foxglove: open {where} in the Foxglove app (this machine '
                                   'only)')
        else:
            self.get_logger().warning(f'Foxglove: serving the twin on {where}: anyone who '
                                      'reaches that address can watch it')

    # the SDK calls these from its own threads
    def on_subscribe(self, client, channel) -> None:
        """Count a viewer of ``channel``; the next tick subscribes to its topic."""
        with self._lock:
            self._viewers[channel.topic] = self._viewers.get(channel.topic, 0) + 1

    def on_unsubscribe(self, client, channel) -> None:
        """Count a viewer less; the next tick lets the topic go when none is left."""
        with self._lock:
            self._viewers[channel.topic] = max(0, self._viewers.get(channel.topic, 0) - 1)

    def _advertise(self) -> None:
        """Give each new topic of the graph a channel, where its type is installed here."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._channels or topic in self._unservable or topic in LEFT_OUT \
                    or len(types) != 1:
                continue
            msgtype = types[0]
            kind = None
            if msgtype in TYPESTORE.types:     # else no definition to give as its schema
                try:
                    kind = message_class(msgtype)
                except LookupError:
                    pass                       # not installed here: nothing to subscribe with
            if kind is None:
                self._unservable.add(topic)    # not imported and refused again every second
                continue
            self._kinds[topic] = kind
            definition, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
            schema = self._foxglove.Schema(name=msgtype, encoding='ros2msg',
                                           data=definition.encode())
            self._channels[topic] = self._foxglove.Channel(
                topic, schema=schema, message_encoding='cdr', context=self._viewer_context)

    def _subscribe(self, topic: str) -> None:
        # the twin's streams by their names relative to its namespace, whatever that is
        if any(topic.endswith('/' + fast) for fast in FAST_TOPICS):
            # the newest sample is all the viewer gets: no acknowledgements, no resending
            qos, per_tick = THINNED, 1
        else:
            offers = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            qos, per_tick = adapted_qos(offers, WHOLE_DEPTH), WHOLE_DEPTH
        self._forwarded[topic] = (polled_subscription(self._reader, self._kinds[topic], topic,
                                                      qos), per_tick)

    def _forward(self) -> None:
        """Follow the viewers' subscriptions, then send what has come since the last tick."""
        with self._lock:
            watched = {topic for topic, count in self._viewers.items() if count}
        for topic in list(self._forwarded):
            if topic not in watched:
                self._reader.destroy_subscription(self._forwarded.pop(topic)[0])
        for topic in watched - set(self._forwarded):
            if topic in self._channels:
                self._subscribe(topic)
        for topic, (subscription, per_tick) in self._forwarded.items():
            channel = self._channels[topic]
            for payload, info in take_queued_with_info(subscription, per_tick):
                channel.log(payload, log_time=info['received_timestamp'])

    def destroy_node(self) -> None:
        """Stop serving, then go."""
        self._server.stop()
        self._reader.destroy_node()
        super().destroy_node()


def main(args=None) -> int:
    """Run the node until Ctrl-C or SIGTERM."""
    return spin_node(NAME, FoxgloveServer, args)


if __name__ == '__main__':
    sys.exit(main())
