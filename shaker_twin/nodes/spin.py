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
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from shaker_twin.cli.common import EXIT_USAGE, StopRequest, user_error_line, USER_ERRORS
from shaker_twin.model.errors import GeometryError
from shaker_twin.nodes.params import ParameterError
from shaker_twin.params_file import check_parameters_file, load_parameters, ParamsFileError

#: What a node refuses at start-up with a one-line message and exit code 2.
STARTUP_ERRORS = (*USER_ERRORS, ParameterError)
#: Longest a stop waits for the executor to come back from waiting [s].
STOP_LATENCY_S = 0.1


def params_files(args: Sequence[str]) -> list[str]:
    """Return the files given with ``--params-file`` in the ``--ros-args`` of ``args``."""
    files, inside = [], False
    for index, item in enumerate(args):
        if item == '--ros-args':
            inside = True
        elif item == '--':
            inside = False
        elif inside and item == '--params-file' and index + 1 < len(args):
            files.append(args[index + 1])
    return files


def _named_in(files: list[str], node: str, error: Exception) -> list[str]:
    # the files that set a parameter the error names: rcl does not say which file a value
    # came from, so the user is told where to look
    names = set(getattr(error, 'parameters', ()) or ())
    if getattr(error, 'parameter', None):
        names.add(error.parameter)
    return [path for path in files if names & set(load_parameters(path, node))]


def spin_node(prog: str, factory: Callable[[], Node], args: Sequence[str] | None) -> int:
    """Create the node with ``factory`` and spin it until Ctrl-C, SIGTERM or shutdown.

    A parameters file, parameter or geometry the node cannot use ends it at start-up with
    ``prog: error: ...`` (naming the file where one is at fault) on stderr and exit code 2.
    Each ``--params-file`` is checked first against the node's schema
    (:func:`~shaker_twin.params_file.check_parameters_file`): unreadable, malformed, a value of
    the wrong type or range, an unknown key.
    """
    stop = StopRequest()
    files = params_files(sys.argv if args is None else args)
    try:
        for path in files:
            check_parameters_file(path, prog)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except ParamsFileError as error:
        print(user_error_line(prog, error), file=sys.stderr)
        return EXIT_USAGE
    except RCLError as error:
        # what rcl refuses that the check above let through: its own words, on one line
        print(f'{prog}: error: could not start: {" ".join(str(error).split())}',
              file=sys.stderr)
        return EXIT_USAGE
    try:
        node = factory()
    except STARTUP_ERRORS as error:
        where = _named_in(files, prog, error) if isinstance(
            error, (ParameterError, GeometryError)) else []
        print(user_error_line(prog, f'{", ".join(where) + ": " if where else ""}{error}'),
              file=sys.stderr)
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
