# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The twin's nodes started from a Python script, without launch.

::

    from shaker_twin.startup import Twin

    with Twin(namespace='/line2', parameters={'crank_driver': {'frequency_hz': 8.0}}) as twin:
        twin.wait_connected()
        twin.run(5.0)
        twin.set_parameters('crank_driver', {'frequency_hz': 10.0})
        with twin.record('line2_bag'):
            twin.run(5.0)
        print(twin.levels())

Everything is checked before anything starts (unknown nodes and parameters, values out of
range, a namespace that is no valid ROS name, the parameters file): a :class:`StartupError`
names what is wrong. Each node runs in its own process (``single_process=True``: in threads of
this one); a node that dies is reported through ``on_exit(name, how)`` where given, else as a
:class:`ChildExited` from the next call. Leaving the ``with`` block -- normally, by an exception,
by Ctrl-C or SIGTERM -- stops every node and recorder; nothing is left running.
"""

import os
from pathlib import Path
import shutil
import signal
import tempfile
import threading
import time
from typing import Any, Callable, Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.validate_namespace import validate_namespace
import yaml

from shaker_twin import topics
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.monitoring.limits import LEVEL_NAMES
from shaker_twin.model.schema import ParameterSpec
from shaker_twin.nodes.composed import node_class
from shaker_twin.nodes.foxglove_server import NAME as FOXGLOVE, port_problem
from shaker_twin.nodes.messages import level_number
from shaker_twin.nodes.qos import STATUS, users_profiles_file
from shaker_twin.parameters.files import check_parameters_file, default_params_file
from shaker_twin.parameters.registry import did_you_mean, NODE_PARAMETERS, ROS_PARAMETERS
from shaker_twin.process import (RECORD_ENDS_PREFIX, RECORD_PROBLEM_PREFIXES, RECORD_READY_LINE,
                                 UserError)
from shaker_twin.startup.processes import (ALL_NODES, Child, CRANK_SOURCES, CrankRelease,
                                           FastDdsProfiles, NODES,
                                           NodeThread, Respawner, stop_children,
                                           stop_in_order, write_hold_file)


#: Where the Foxglove server listens unless told otherwise: this machine only.
FOXGLOVE_HOST = next(spec.default for spec in NODE_PARAMETERS[FOXGLOVE] if spec.name == 'host')


class StartupError(UserError):
    """What a startup script asked for cannot be started; the message names it."""


class ChildExited(RuntimeError):
    """A node or recorder process ended while the twin ran; ``output``: its last lines."""

    def __init__(self, name: str, how: str, output: Sequence[str] = ()):
        super().__init__(f'{name} {how}' + (': ' + ' | '.join(output) if output else ''))
        self.name, self.how, self.output = name, how, list(output)


def _check_namespace(namespace: str) -> str:
    namespace = '/' + namespace.strip('/') if namespace.strip('/') else '/'
    try:
        validate_namespace(namespace)
    except Exception as error:  # noqa: B902 - rclpy's InvalidNamespaceException
        raise StartupError(f'namespace {namespace!r} is not a valid ROS name: '
                           f'{" ".join(str(error).split())}') from None
    return namespace


def _spec(node: str, name: str) -> ParameterSpec | None:
    """Return the node's parameter ``name`` (None: one of rclpy's own); refuse an unknown one."""
    specs = {spec.name: spec for spec in NODE_PARAMETERS[node]}
    if name not in specs and name not in ROS_PARAMETERS:
        raise StartupError(f'{node} has no parameter {name!r}' + did_you_mean(name, specs))
    return specs.get(name)


def _number(text: str) -> Any:
    """Return a status value as a float where it is one, else the text (None where empty)."""
    if not text:
        return None
    try:
        return float(text)
    except ValueError:
        return text


def _check_parameters(node: str, values: Mapping[str, Any]) -> None:
    for name, value in values.items():
        spec = _spec(node, name)
        problem = spec.check(value) if spec is not None else None
        if problem:
            raise StartupError(f'{node}: {problem}')


class IncompleteRecording(RuntimeError):
    """A recorder's bag lacks messages; ``problems``: its lines saying what, per topic."""

    def __init__(self, folder: str, problems: Sequence[str]):
        super().__init__(f'{folder}: the bag is incomplete: ' + '; '.join(problems))
        self.problems = list(problems)


class Recording:
    """A recorder started by :meth:`Twin.record`; a context manager that stops it.

    Leaving the ``with`` block raises :class:`IncompleteRecording` when the bag lacks messages
    (unless the block is left by an exception already). A recording started and stopped while
    the crank runs is cut mid-stream: crank samples at its ends whose outputs fell outside it
    are that cut, not a loss; they are in :attr:`ends` and raise nothing.
    """

    def __init__(self, child: Child, folder: str):
        self.child, self.folder = child, folder

    def stop(self) -> int:
        """Stop the recorder (it closes the bag); return its exit code.

        0: the bag lacks nothing; 1: see :attr:`problems` (lost messages) and :attr:`ends`.
        """
        stop_children([self.child])
        return self.child.process.returncode

    @property
    def problems(self) -> list[str]:
        """Return the recorder's lines on messages the bag lacks (empty: none lost)."""
        return [line for line in self.child.problems if not line.startswith(RECORD_ENDS_PREFIX)]

    @property
    def ends(self) -> list[str]:
        """Return the recorder's lines on crank samples at the bag's ends without outputs."""
        return [line for line in self.child.problems if line.startswith(RECORD_ENDS_PREFIX)]

    def __enter__(self) -> 'Recording':
        """Use as a context manager."""
        return self

    def __exit__(self, kind, *exc) -> None:
        """Stop on leaving the context; an incomplete bag is said loudly."""
        code = self.stop()
        # record exits 1 for what it lacks, the ends included; anything else is a failure
        if kind is None and (self.problems or code not in (0, 1) or (code and not self.ends)):
            raise IncompleteRecording(self.folder, self.problems or [
                f'the recorder {self.child.describe_exit()}'])


class Twin:
    """The twin's nodes (any of crank_driver, kinematics, monitor) started from a script.

    ``parameters`` maps a node to its parameter values (they win over ``params_file`` and the
    package's defaults); ``remaps`` maps topic names to others (``{'crank/joint_state':
    '/rig/encoder'}``); ``log`` receives the nodes' output lines (default: dropped).

    For supervisors such as ``bringup``: ``ros_args`` are more ROS arguments for every node and
    recorder (what follows a user's ``--ros-args``); ``respawn`` restarts a node process that
    dies (:class:`~shaker_twin.startup.processes.Respawner`; ``on_exit`` then hears only of one
    given up on); ``preallocate=False`` lets Fast DDS grow the stream histories on demand;
    ``hold_crank`` starts the crank's source (the crank driver, or the simulated rig) held
    until :meth:`release_crank`, so that a recording begins with the first crank sample;
    ``on_diagnostics`` receives every
    ``/diagnostics`` array (on the twin's spinning thread).

    ``foxglove=PORT`` also starts the ``foxglove_server`` node, so the Foxglove app shows the
    twin live (``ws://127.0.0.1:PORT``; 0: a free port, which its log line names). Where the
    kinematics node runs, the server runs in its process (``nodes.composed``): it reads the
    1 kHz tray streams there without a transport, for a fifth to three fifths of the CPU it
    takes as a process of its own (docs/nodes.md). It listens
    on loopback only unless ``foxglove_host`` names another address (then anyone who reaches
    it can watch, and the node warns). A port that cannot be listened on is a
    :class:`StartupError` before anything starts.
    """

    def __init__(self, nodes: Sequence[str] = NODES, *, namespace: str = '/',
                 params_file: str | os.PathLike | None = None,
                 parameters: Mapping[str, Mapping[str, Any]] | None = None,
                 remaps: Mapping[str, str] | None = None, single_process: bool = False,
                 on_exit: Callable[[str, str], None] | None = None,
                 log: Callable[[str], None] | None = None, ros_args: Sequence[str] = (),
                 respawn: bool = False, preallocate: bool = True, hold_crank: bool = False,
                 on_diagnostics: Callable[[DiagnosticArray], None] | None = None,
                 foxglove: int | None = None, foxglove_host: str = FOXGLOVE_HOST):
        parameters = dict(parameters or {})
        if foxglove is not None:
            nodes = (*[name for name in nodes if name != FOXGLOVE], FOXGLOVE)
            parameters[FOXGLOVE] = {**parameters.get(FOXGLOVE, {}), 'port': foxglove,
                                    'host': foxglove_host}
        elif foxglove_host != FOXGLOVE_HOST:
            raise StartupError('foxglove_host is where the Foxglove server listens: it needs '
                               'foxglove=PORT')
        unknown = [name for name in nodes if name not in ALL_NODES]
        if unknown:
            raise StartupError(f'unknown node {unknown[0]!r}; the package has '
                               + ', '.join(ALL_NODES))
        self.nodes = tuple(nodes)
        self.namespace = _check_namespace(namespace)
        self._prefix = '' if self.namespace == '/' else self.namespace
        for node, values in parameters.items():
            if node not in self.nodes:
                raise StartupError(f'parameters for {node!r}, which is not started '
                                   f'(nodes: {", ".join(self.nodes)})')
            _check_parameters(node, values)
        viewer = parameters.get(FOXGLOVE, {})
        if FOXGLOVE in self.nodes and viewer.get('port', 0):
            # the node would end with it at once; said here, before anything starts
            problem = port_problem(viewer.get('host', FOXGLOVE_HOST), viewer['port'])
            if problem:
                raise StartupError(problem)
        self.params_file = Path(params_file) if params_file else None
        if self.params_file is not None:
            for node in self.nodes:
                check_parameters_file(self.params_file, node, self.fqn(node))
        self.parameters = parameters
        self.remaps = dict(remaps or {})
        self.single_process = single_process
        #: The nodes that run in another node's process (that node: them). The viewers'
        #: server reads what kinematics publishes best in its process (nodes.composed).
        self._hosted: dict[str, tuple[str, ...]] = {}
        if not single_process and {'kinematics', FOXGLOVE} <= set(self.nodes):
            self._hosted['kinematics'] = (FOXGLOVE,)
        if respawn and single_process:
            raise StartupError('respawn restarts node processes: it does not go with '
                               'single_process')
        #: The node that drives the crank here, if any (the crank driver, or the simulated rig).
        self._crank_source = next((name for name in CRANK_SOURCES if name in self.nodes), None)
        if hold_crank and self._crank_source is None:
            raise StartupError('hold_crank holds the crank driver or the simulated rig, and '
                               'neither is started')
        self.ros_args = list(ros_args)
        self.hold_crank = hold_crank
        self._on_diagnostics_callback = on_diagnostics
        self._on_exit = on_exit
        self._log = log or (lambda line: None)
        self._children: dict[str, Child] = {}
        self._threads: list[NodeThread] = []
        self._folder: Path | None = None
        #: Whether the user's own Fast DDS profiles file rules (none of the package's is given)
        self.own_profiles = users_profiles_file() is not None
        self._profiles = FastDdsProfiles(not self.own_profiles, preallocate)
        self.respawner = Respawner(self._ros_args, self._log, self._profiles) if respawn \
            else None
        self._release: CrankRelease | None = None
        #: What did not stop cleanly, once :meth:`stop` has run (one line each).
        self.stop_problems: list[str] = []
        self._context: rclpy.Context | None = None
        self._helper: Node | None = None
        self._executor: SingleThreadedExecutor | None = None
        self._spinner: threading.Thread | None = None
        self._statuses: dict[str, Any] = {}
        self._material: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._reported: set[str] = set()
        self._previous_sigterm: Any = None
        self._own_environment: dict[str, str] = {}
        self._parameter_clients: dict[str, AsyncParameterClient] = {}
        self.started = False

    def fqn(self, node: str) -> str:
        """Return the fully qualified name of one of the twin's nodes."""
        return f'{self._prefix}/{node}'

    def _ros_args(self, node: str) -> list[str]:
        assert self._folder is not None
        arguments = ['--ros-args', '--params-file', str(default_params_file())]
        if self.params_file is not None:
            arguments += ['--params-file', str(self.params_file)]
        for name in (node, *self._hosted.get(node, ())):
            if self.parameters.get(name):
                # a section of the node's full name, last: it wins over the files' sections
                path = self._folder / f'{name}.yaml'
                path.write_text(yaml.safe_dump({self.fqn(name): {
                    'ros__parameters': dict(self.parameters[name])}}))
                arguments += ['--params-file', str(path)]
        if node == self._crank_source and self.hold_crank:
            # last of the files: holding wins over the user's
            arguments += ['--params-file', str(self._folder / 'hold.yaml')]
        if self.namespace != '/':
            arguments += ['-r', f'__ns:={self.namespace}']
        for source, target in self.remaps.items():
            arguments += ['-r', f'{source}:={target}']
        return arguments + self.ros_args

    def start(self) -> 'Twin':
        """Start the nodes (and the script's own helper node); return the twin."""
        if self.started:
            return self
        self.started = True
        self._folder = Path(tempfile.mkdtemp(prefix='shaker_twin-startup-'))
        try:
            # read when this process's first participant starts; taken back in stop(), so
            # that nothing after the twin reads a removed file
            self._own_environment = self._profiles.environment(
                list(self.nodes) if self.single_process else [])
            os.environ.update(self._own_environment)
            if self.hold_crank:
                write_hold_file(self._folder)
            self._context = rclpy.Context()
            # the script's helper takes the ROS arguments too: rcl refuses unusable ones here,
            # before any node starts
            rclpy.init(args=['startup', '--ros-args', *self.ros_args] if self.ros_args else [],
                       context=self._context)
            self._helper = Node('startup', namespace=self.namespace, context=self._context,
                                start_parameter_services=False)
            self._helper.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                             self._on_diagnostics, STATUS)
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self._helper)
            if self.hold_crank and self._crank_source is not None:
                self._release = CrankRelease(self._helper, self._log,
                                             self._folder / 'hold.yaml', self._crank_source)
            if self.single_process:
                self._start_threads()
            else:
                guests = {name for hosted in self._hosted.values() for name in hosted}
                for node in self.nodes:
                    if node in guests:
                        continue
                    self._children[node] = Child(node, self._ros_args(node), self._log,
                                                 self._profiles,
                                                 hosted=self._hosted.get(node, ()))
                    if self.respawner is not None:
                        self.respawner.started(self._children[node])
            self._spinner = threading.Thread(target=self._spin, daemon=True)
            self._spinner.start()
        except BaseException:
            self.stop()
            raise
        return self

    def _start_threads(self) -> None:
        for node in self.nodes:
            instance = node_class(node)(context=self._context, cli_args=self._ros_args(node))
            self._threads.append(NodeThread(instance))

    def _spin(self) -> None:
        while self._executor is not None and self._context is not None \
                and self._context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: B902 - shut down meanwhile
                return

    def _on_diagnostics(self, message: DiagnosticArray) -> None:
        if self._on_diagnostics_callback is not None:
            self._on_diagnostics_callback(message)
        prefix = topics.status_prefix(self.fqn('monitor'))
        material = topics.status_prefix(self.fqn('material'))
        with self._lock:
            for status in message.status:
                if status.name.startswith(prefix):
                    self._statuses[status.name] = status
                elif status.name.startswith(material):
                    self._material[status.name[len(material):].lstrip(': ')] = status

    def check(self) -> None:
        """Report a node or recorder that ended (``on_exit``, or :class:`ChildExited`)."""
        for name, child in list(self._children.items()):
            if child.process.poll() is None or child.stopping or name in self._reported:
                continue
            if self.respawner is not None:
                restarted = self.respawner.restart(child)
                if restarted is not None:
                    self._children[name] = restarted
                    continue
            self._reported.add(name)
            child.finish()   # its last lines, read to the end
            if self._on_exit is not None:
                self._on_exit(name, child.describe_exit())
            else:
                raise ChildExited(name, child.describe_exit(), child.last_lines)

    def run(self, seconds: float) -> None:
        """Let the twin run for ``seconds``, reporting a node that dies meanwhile."""
        deadline = time.monotonic() + seconds
        while True:
            self.check()
            left = deadline - time.monotonic()
            if left <= 0:
                return
            time.sleep(min(0.05, left))

    def _wait(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            self.check()
            if time.monotonic() > deadline:
                raise TimeoutError(f'{what} within {timeout:g} s')
            time.sleep(0.05)

    def wait_connected(self, timeout: float = 20.0) -> None:
        """Wait until every started node's inputs and outputs are matched, and it answers.

        The kinematics node sees a crank publisher, the monitor tray accelerations, the script
        the monitor's diagnostics (where those nodes run); raises TimeoutError otherwise.
        """
        helper = self._require_helper()
        prefix = self._prefix

        def connected() -> bool:
            ready = True
            if 'kinematics' in self.nodes:
                ready &= helper.count_publishers(f'{prefix}/{topics.tray("upper", "accel")}') > 0
                ready &= helper.count_subscribers(f'{prefix}/{topics.CRANK}') > 0
            if 'crank_driver' in self.nodes:
                ready &= helper.count_publishers(f'{prefix}/{topics.CRANK}') > 0
            if 'monitor' in self.nodes:
                ready &= helper.count_subscribers(
                    f'{prefix}/{topics.tray("upper", "accel")}') > 0
                with self._lock:
                    ready &= any(name.endswith(f'{TRAYS[0]} tray') for name in self._statuses)
            return ready
        self._wait(connected, timeout, 'the twin was not connected')

    def node(self, name: str) -> Node:
        """Return the node ``name`` itself (``single_process`` only: the others are processes)."""
        self._started(name)
        for thread in self._threads:
            if thread.node.get_name() == name:
                return thread.node
        raise StartupError(f'{name} runs in a process of its own (single_process is off)')

    def release_crank(self, ready: bool = True, waited: float = 0.0) -> bool:
        """Release the held crank once ``ready`` (or after a long wait); return whether it runs.

        Call it again until it returns True: through the driver's parameter service the
        release takes a round trip (:class:`~shaker_twin.startup.processes.CrankRelease`).
        """
        if self._release is None:
            return True
        assert self._crank_source is not None   # hold_crank needs one
        driver = self.node(self._crank_source) if self.single_process else None
        return self._release.poll(ready, waited, driver)

    @property
    def crank_released_at(self) -> float | None:
        """Return when (time.monotonic) the held crank was released; None while held."""
        return self._release.released_at if self._release is not None else None

    def _require_helper(self) -> Node:
        if self._helper is None:
            raise RuntimeError('the twin is not started: use it as a context manager or call '
                               'start()')
        return self._helper

    def _started(self, node: str) -> None:
        if node not in self.nodes:
            raise StartupError(f'{node!r} is not one of the started nodes '
                               f'({", ".join(self.nodes)})')

    def _parameter_client(self, node: str, timeout: float) -> AsyncParameterClient:
        # one client per node, made on first use: each one holds six service clients
        client = self._parameter_clients.get(node)
        if client is None:
            client = AsyncParameterClient(self._require_helper(), self.fqn(node))
            self._parameter_clients[node] = client
        if not client.wait_for_services(timeout_sec=timeout):
            raise TimeoutError(f'{self.fqn(node)} offers no parameter services within '
                               f'{timeout:g} s')
        return client

    def _result(self, future, timeout: float, what: str):
        self._wait(future.done, timeout, what)
        return future.result()

    def get_parameter(self, node: str, name: str, timeout: float = 5.0) -> Any:
        """Return a parameter's value, asked of the running node through its services."""
        self._started(node)
        _spec(node, name)
        client = self._parameter_client(node, timeout)
        response = self._result(client.get_parameters([name]), timeout,
                                f'{node} did not answer for {name}')
        return parameter_value_to_python(response.values[0])

    def set_parameters(self, node: str, values: Mapping[str, Any],
                       timeout: float = 5.0) -> None:
        """Set parameters of a running node; raise StartupError with its reason if refused."""
        self._started(node)
        _check_parameters(node, values)
        client = self._parameter_client(node, timeout)
        response = self._result(
            client.set_parameters([Parameter(name, value=value) for name, value in
                                   values.items()]), timeout, f'{node} did not answer')
        for (name, _), result in zip(values.items(), response.results):
            if not result.successful:
                raise StartupError(f'{node} refused {name}: {result.reason}')

    def statuses(self) -> dict[str, Any]:
        """Return the newest DiagnosticStatus of each of this twin's monitor statuses."""
        with self._lock:
            return dict(self._statuses)

    def material(self) -> dict[str, dict]:
        """Return the material node's newest status per subject (``upper tray``).

        Each: ``level`` (``OK``...), ``message`` and ``values`` (the figures, floats where
        they are numbers: ``speed_m_s``, ``bed_depth_m``, ``rate_over_end_kg_s``, ...).
        """
        with self._lock:
            statuses = dict(self._material)
        return {subject: {'level': LEVEL_NAMES.get(level_number(status.level), '?'),
                          'message': status.message,
                          'values': {item.key: _number(item.value) for item in status.values}}
                for subject, status in statuses.items()}

    def levels(self) -> dict[str, str]:
        """Return each monitor status's newest level by subject (``upper tray``: ``OK``)."""
        prefix = topics.status_prefix(self.fqn('monitor'))
        return {name[len(prefix):].lstrip(': '): LEVEL_NAMES.get(level_number(status.level), '?')
                for name, status in self.statuses().items()}

    def record(self, folder: str | os.PathLike, topic_names: Sequence[str] = (),
               timeout: float = 20.0, wait: bool = True) -> Recording:
        """Start a recorder of the twin's topics (or ``topic_names``) into ``folder``.

        Returns once it hears every topic (``wait=False``: at once; its ``child.ready`` is
        set when it does); stop it (or leave its ``with`` block) to close the bag.
        """
        self._require_helper()
        arguments = ['-o', str(folder), *topic_names]
        ros_args = (['-r', f'__ns:={self.namespace}'] if self.namespace != '/' else []) + \
            self.ros_args
        if ros_args:
            arguments += ['--ros-args', *ros_args]
        child = Child('record', arguments, self._log, self._profiles,
                      module='shaker_twin.cli.record', ready_line=RECORD_READY_LINE,
                      problem_prefixes=RECORD_PROBLEM_PREFIXES)
        self._children[f'record {folder}'] = child
        if not wait:
            return Recording(child, str(folder))
        try:
            self._wait(child.ready.is_set, timeout, f'the recorder of {folder} heard not every '
                       'topic')
        except BaseException:
            stop_children([child])
            raise
        return Recording(child, str(folder))

    def stop(self) -> None:
        """Stop every recorder and node, then the script's helper node."""
        children = list(self._children.values())
        recording = [child for child in children if child.name == 'record'
                     and child.process.poll() is None]
        # with a recorder running, in the data's order (source first, recorder last), so that
        # the bag gets everything; else all at once
        stop_in_order(children, ALL_NODES if recording else ())
        for name, child in self._children.items():
            if name not in self._reported and not child.stopped_cleanly() and \
                    not (child.name == 'record' and child.problems):
                self.stop_problems.append(f'{child.name} {child.describe_exit()} while stopping')
        self._children = {}
        for thread in self._threads:
            thread.stop()
            thread.node.destroy_node()
        self._threads = []
        if self._context is not None:
            context, self._context = self._context, None
            self._parameter_clients = {}
            self._executor = None
            context.try_shutdown()
        if self._spinner is not None:
            self._spinner.join(timeout=2.0)
        for name in self._own_environment:
            os.environ.pop(name, None)
        self._own_environment = {}
        self._profiles.close()
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)
            self._folder = None

    def __enter__(self) -> 'Twin':
        """Start; SIGTERM stops the script as Ctrl-C does, through the ``with`` block's exit."""
        if threading.current_thread() is threading.main_thread():
            self._previous_sigterm = signal.signal(signal.SIGTERM, _interrupt)
        return self.start()

    def __exit__(self, *exc) -> None:
        """Stop everything, whatever ended the block."""
        try:
            self.stop()
        finally:
            if self._previous_sigterm is not None:
                signal.signal(signal.SIGTERM, self._previous_sigterm)


def _interrupt(number, frame) -> None:
    raise KeyboardInterrupt(f'signal {signal.Signals(number).name}')
