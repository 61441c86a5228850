# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The one ``main`` every node shares (the demo_nodes_py pattern, plus start-up errors)."""

import sys
from typing import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from shaker_twin.cli.common import EXIT_USAGE, USER_ERRORS
from shaker_twin.nodes.params import ParameterError

#: What a node refuses at start-up with a one-line message and exit code 2.
STARTUP_ERRORS = (*USER_ERRORS, ParameterError)


def spin_node(prog: str, factory: Callable[[], Node], args: Sequence[str] | None) -> int:
    """Create the node with ``factory`` and spin it until Ctrl-C, SIGTERM or shutdown.

    A parameter or geometry the node cannot use ends it at start-up with
    ``prog: error: ...`` on stderr and exit code 2.
    """
    rclpy.init(args=args)
    try:
        node = factory()
    except STARTUP_ERRORS as error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        rclpy.try_shutdown()
        return EXIT_USAGE
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return 0
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # rclpy's deferred signal handler can shut the context down while the executor builds
        # its wait set (ros2/ros2cli#854); after Ctrl-C or SIGTERM that is a clean stop
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
