# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The one ``main`` every node shares: start-up errors, and a stop without races.

rclpy's own SIGINT handler shuts the context down from another thread, while the executor may
be building a wait set or taking a message; both then raise (ros2/ros2cli#854 is one such
report, and the test suite met two). The nodes therefore take Ctrl-C and SIGTERM themselves
(:class:`~shaker_twin.process.StopRequest`), spin until asked to stop, and shut down between
callbacks.

They spin on rclpy's EventsExecutor (:func:`new_executor`): its wait and dispatch are C++, where
the SingleThreadedExecutor rebuilds a Python wait set for every callback (measured in
BENCHMARKS.md, "kinematics-node"). Its ``spin()`` busy-loops in the rclpy 7.1 wheels, so every
loop here calls ``spin_once`` with a timeout, which waits properly. Before a node goes, it
finishes what it was given (:func:`finish_node`): what is still queued on its inputs is
processed, and its reliable publishers wait, bounded, until their subscribers (a recorder) have
acknowledged everything, so a clean stop loses nothing in flight.
"""

import os
import sys
import time
from typing import Callable, Mapping, Sequence

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from shaker_twin.model.errors import GeometryError
from shaker_twin.nodes.clock import ClockStepWatch
from shaker_twin.nodes.declare import ParameterError
from shaker_twin.nodes.qos import STREAM_ENDPOINTS, use_twin_discovery
from shaker_twin.parameters.files import check_parameters_file, load_parameters, ParamsFileError
from shaker_twin.process import EXIT_USAGE, StopRequest, user_error_line, USER_ERRORS

#: What a node refuses at start-up with a one-line message and exit code 2.
STARTUP_ERRORS = (*USER_ERRORS, ParameterError)
#: Longest a stop waits for the executor to come back from waiting [s].
STOP_LATENCY_S = 0.1
#: Longest a stopping node spends on processing what is queued and on waiting for its
#: subscribers to acknowledge what it published [s] (bringup waits STOP_GRACE_S for it).
FLUSH_TIMEOUT_S = 8.0
#: ``SHAKER_TWIN_EXECUTOR=single`` picks rclpy's SingleThreadedExecutor instead of the
#: EventsExecutor (to compare them, or where the EventsExecutor misbehaves).
EXECUTOR_VARIABLE = 'SHAKER_TWIN_EXECUTOR'


def new_executor(context: Context | None = None) -> Executor:
    """Return the executor the package spins its nodes on: rclpy's EventsExecutor if it has one.

    ``SHAKER_TWIN_EXECUTOR=single`` asks for the SingleThreadedExecutor. Spin it with
    ``spin_once(timeout_sec=...)`` only (see the module's docstring). ``context``: the nodes'
    (default: rclpy's global one). A :class:`~shaker_twin.nodes.clock.ClockStepWatch` wakes it
    when the wall clock is set back, for as long as it exists.
    """
    kind: Callable[..., Executor] = SingleThreadedExecutor
    if os.environ.get(EXECUTOR_VARIABLE, 'events') != 'single':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:   # an rclpy without it (before Jazzy's 7.1)
            pass
        else:
            kind = EventsExecutor
    executor = kind(context=context)
    # its waits, woken when the wall clock is set back (they would last the step longer)
    ClockStepWatch(executor)
    return executor


def finish_node(node: Node, timeout: float = FLUSH_TIMEOUT_S) -> None:
    """Let ``node`` process what is queued on its inputs, then flush its reliable outputs.

    A node with a ``drain()`` method (returning how many inputs it took) processes its queued
    inputs there, again and again until none is left: a node far behind its input has
    thousands queued. Each publisher then waits until every reliable subscriber has
    acknowledged what it sent, all within ``timeout`` seconds (best-effort subscribers are not
    waited for; a subscriber that has gone is not).
    """
    deadline = time.monotonic() + timeout
    drain = getattr(node, 'drain', None)
    while drain is not None and time.monotonic() < deadline:
        try:
            if not drain():
                break
        except Exception as error:  # noqa: B902 - a failing drain must not block the stop
            node.get_logger().warning(f'could not process the queued inputs: {error}')
            break
    for publisher in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0.0:
            break
        try:
            publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:  # noqa: B902 - destroyed or shut down meanwhile: nothing to wait for
            pass


def ros_args(args: Sequence[str]) -> list[str]:
    """Return the items inside ``--ros-args ... [--]`` of ``args``, in order."""
    inside, items = False, []
    for item in args:
        if item == '--ros-args':
            inside = True
        elif item == '--':
            inside = False
        elif inside:
            items.append(item)
    return items


def node_fqn(args: Sequence[str], name: str) -> str:
    """Return the fully qualified name the node ``name`` gets from the remaps in ``args``.

    ``-r __ns:=/line2`` and ``-r __node:=other`` (or ``__name``), also in the node-specific
    form ``-r kinematics:__ns:=/line2``, as rcl applies them; the parameters file's sections
    are matched against this name.
    """
    namespace, node = '', name
    items = ros_args(args)
    for flag, rule in zip(items, items[1:]):
        if flag not in ('-r', '--remap') or ':=' not in rule:
            continue
        target, _, value = rule.partition(':=')
        owner, _, key = target.rpartition(':')
        if owner and owner != name:
            continue
        if key == '__ns':
            namespace = value.rstrip('/') if value != '/' else ''
        elif key in ('__node', '__name'):
            node = value
    return f'{namespace}/{node}'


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
    parameter = getattr(error, 'parameter', None)
    if parameter:
        names.add(parameter)
    return [path for path in files if names & set(load_parameters(path, node))]


def spin_node(prog: str, factory: Callable[[], Node], args: Sequence[str] | None) -> int:
    """Create the node with ``factory`` and spin it until Ctrl-C, SIGTERM or shutdown.

    A parameters file, parameter or geometry the node cannot use ends it at start-up with
    ``prog: error: ...`` (naming the file where one is at fault) on stderr and exit code 2.
    Each ``--params-file`` is checked first against the node's schema
    (``parameters.files.check_parameters_file``): unreadable, malformed, a value of
    the wrong type or range, an unknown key.
    """
    return spin_nodes({prog: factory}, args)


def spin_nodes(factories: Mapping[str, Callable[[], Node]], args: Sequence[str] | None) -> int:
    """Create a node with each of ``factories`` (its name: its factory) and spin them together.

    One process, one executor, the same ROS arguments for all (each node takes its own sections
    of the parameters files): what :func:`spin_node` does for one node. A node that cannot start
    ends the process at start-up with ``name: error: ...`` (its own name) and exit code 2; the
    nodes made before it are destroyed. At the stop each finishes what it was given, in order.
    """
    stop = StopRequest()
    arguments = sys.argv if args is None else args
    files = params_files(arguments)
    progs = list(factories)
    prog = progs[0]
    try:
        for prog in progs:
            for path in files:
                check_parameters_file(path, prog, node_fqn(arguments, prog))
        prog = '+'.join(progs)
        # before the participant starts: it reads the profiles then
        own_profiles = use_twin_discovery([name for name in progs if name in STREAM_ENDPOINTS])
        rclpy.init(args=None if args is None else list(args),
                   signal_handler_options=SignalHandlerOptions.NO)
    except ParamsFileError as error:
        print(user_error_line(prog, error), file=sys.stderr)
        return EXIT_USAGE
    except RCLError as error:
        # what rcl refuses that the check above let through: its own words, on one line
        print(f'{prog}: error: could not start: {" ".join(str(error).split())}',
              file=sys.stderr)
        return EXIT_USAGE
    nodes: list[Node] = []
    try:
        for prog, factory in factories.items():
            nodes.append(factory())
    except STARTUP_ERRORS as error:
        where = _named_in(files, node_fqn(arguments, prog), error) if isinstance(
            error, (ParameterError, GeometryError)) else []
        print(user_error_line(prog, f'{", ".join(where) + ": " if where else ""}{error}'),
              file=sys.stderr)
        _destroy(nodes)
        rclpy.try_shutdown()
        return EXIT_USAGE
    except KeyboardInterrupt:
        _destroy(nodes)
        rclpy.try_shutdown()
        return 0
    if own_profiles:
        nodes[0].get_logger().info(own_profiles)
    executor = new_executor()
    for node in nodes:
        executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=STOP_LATENCY_S)
        if rclpy.ok():
            for node in nodes:
                finish_node(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            executor.remove_node(node)
        _destroy(nodes)
        rclpy.try_shutdown()
    return 0


def _destroy(nodes: list[Node]) -> None:
    for node in nodes:
        node.destroy_node()
