# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The one ``main`` every node shares: start-up errors, and a stop without races.

rclpy's own SIGINT handler shuts the context down from another thread, while the executor may
be building a wait set or taking a message; both then raise (ros2/ros2cli#854 is one such
report, and the test suite met two). The nodes therefore take Ctrl-C and SIGTERM themselves
(:class:`~shaker_twin.cli.common.StopRequest`), spin until asked to stop, and shut down between
callbacks.
"""

import sys
from typing import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from shaker_twin.cli.common import EXIT_USAGE, StopRequest, USER_ERRORS
from shaker_twin.nodes.params import ParameterError

#: What a node refuses at start-up with a one-line message and exit code 2.
STARTUP_ERRORS = (*USER_ERRORS, ParameterError)
#: Longest a stop waits for the executor to come back from waiting [s].
STOP_LATENCY_S = 0.1


def spin_node(prog: str, factory: Callable[[], Node], args: Sequence[str] | None) -> int:
    """Create the node with ``factory`` and spin it until Ctrl-C, SIGTERM or shutdown.

    A parameter or geometry the node cannot use ends it at start-up with
    ``prog: error: ...`` on stderr and exit code 2.
    """
    stop = StopRequest()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = factory()
    except STARTUP_ERRORS as error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        rclpy.try_shutdown()
        return EXIT_USAGE
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return 0
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=STOP_LATENCY_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
