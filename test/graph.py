# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Helpers of the ROS-graph tests: processes that are always cleaned up, and a probe node.

Every wait is bounded; :class:`Processes` kills whatever it started (children of children
included) when the test ends, however it ends.
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import psutil
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from shaker_twin.nodes.queued import take_queued

#: The recorder's status line ("record: BAG   3.0 s  36012 messages on 14 topics ..."), printed
#: once a second where its output is not a terminal.
RECORDED = re.compile(r' (\d+) messages on \d+ topics')
#: Reliable and deep: the probe must not lose what it is asked to count.
PROBE_QOS = QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE)


#: Popen's arguments for a child in a process group of its own (``process_group`` is 3.11's).
OWN_PROCESS_GROUP = {'process_group': 0} if sys.version_info >= (3, 11) else {
    'preexec_fn': os.setpgrp}


class Processes:
    """Starts commands with their output in files; stops and kills them all at the end."""

    def __init__(self, folder: Path, alone: bool = False):
        self.folder = folder
        #: the test is marked ``alone`` (conftest): only such a test may make the machine busy
        self.alone = alone
        self.started: dict[str, subprocess.Popen] = {}

    def node(self, module: str, *ros_args: str, name: str | None = None,
             environment: dict[str, str] | None = None) -> subprocess.Popen:
        """Start ``python -m shaker_twin.nodes.<module> --ros-args ...``.

        No params file: the nodes' defaults are the shipped YAML's (test_params_file), and rcl
        lets a params file win over a later ``-p``, which would hide the override under test.
        """
        return self.command(name or module, sys.executable, '-m', f'shaker_twin.nodes.{module}',
                            '--ros-args', *ros_args, environment=environment)

    def command(self, name: str, *argv: str,
                environment: dict[str, str] | None = None) -> subprocess.Popen:
        """Start ``argv`` with stdout and stderr into ``<folder>/<name>.log``.

        ``environment``: variables for this process only, beside the test's.

        A process group of its own, so a Ctrl-C at the terminal reaches pytest alone (which
        stops them all), in pytest's session: with the kernel's autogroups the scheduler weighs
        a session's processes together, and a session of their own each would outweigh a test
        run from a shell that has lowered its own (``/proc/self/autogroup``), starving the
        test's probes and readers beside them.
        """
        log = open(self.folder / f'{name}.log', 'w')
        process = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, **OWN_PROCESS_GROUP,
                                   env=dict(os.environ, PYTHONUNBUFFERED='1',
                                            **(environment or {})))
        log.close()
        self.started[name] = process
        return process

    def busy_cores(self, count: int = 2) -> None:
        """Keep ``count`` cores busy with plain spinning processes, stopped (by pid) at the end."""
        # beside another worker's tests the load would be more than the test names
        assert self.alone, 'a test that makes the machine busy is marked alone (conftest)'
        for index in range(count):
            self.command(f'busy{index}', sys.executable, '-c', 'while True: pass')

    def output(self, name: str) -> str:
        """Return what ``name`` has printed so far."""
        return (self.folder / f'{name}.log').read_text(errors='replace')

    def wait_for_output(self, name: str, text: str, timeout: float) -> bool:
        """Wait until ``name`` has printed ``text``; False after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output(name):
                return True
            if self.started[name].poll() is not None:
                return text in self.output(name)
            time.sleep(0.05)
        return False

    def recorded(self, name: str) -> int:
        """Return how many messages the recorder ``name`` says it has written so far."""
        counts = RECORDED.findall(self.output(name))
        return int(counts[-1]) if counts else 0

    def wait_for_recorded(self, name: str, messages: int, timeout: float) -> bool:
        """Wait until the recorder ``name`` has written ``messages``; False after ``timeout``.

        A condition, not a fixed time: a slow host records as much, later.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.recorded(name) >= messages:
                return True
            if self.started[name].poll() is not None:
                break
            time.sleep(0.1)
        return self.recorded(name) >= messages

    def stop(self, name: str, number: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal ``name`` and wait for it; kill it if it does not end in time."""
        process = self.started[name]
        if process.poll() is None:
            process.send_signal(number)
        try:
            return process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            return process.wait(timeout=5.0)

    def close(self) -> None:
        """Stop everything started, and anything those started: all at once, bounded.

        Every process is asked (SIGINT) together, so the waits overlap: a node that waits for a
        killed subscriber's acknowledgements costs the test its bound once, not once per node.
        """
        family = []
        for process in self.started.values():
            try:
                family += [psutil.Process(process.pid),
                           *psutil.Process(process.pid).children(recursive=True)]
            except psutil.NoSuchProcess:
                pass
        for member in family:
            try:
                member.send_signal(signal.SIGINT)
            except psutil.NoSuchProcess:
                pass
        _, alive = psutil.wait_procs(family, timeout=5.0)
        for member in alive:
            try:
                member.kill()
            except psutil.NoSuchProcess:
                pass
        psutil.wait_procs(alive, timeout=5.0)
        for process in self.started.values():
            if process.poll() is None:
                process.wait(timeout=5.0)


class Recording:
    """The serialized messages of one topic, taken raw (cheap) and decoded on demand."""

    def __init__(self, node: Node, topic: str, message_type):
        self.message_type = message_type
        self.raw: list[bytes] = []
        #: when each message was taken, on the system clock [ns] (a batch: one time)
        self.arrivals: list[int] = []
        self.subscription = node.create_subscription(message_type, topic, self._on_message,
                                                     PROBE_QOS, raw=True)

    def _on_message(self, data: bytes) -> None:
        self.raw.append(data)
        self.raw.extend(take_queued(self.subscription, 1000))
        self.arrivals.extend([time.time_ns()] * (len(self.raw) - len(self.arrivals)))

    def messages(self) -> list:
        """Return the messages received so far, decoded."""
        return [deserialize_message(data, self.message_type) for data in self.raw]

    def last(self):
        """Return the newest message, decoded (None before the first)."""
        return deserialize_message(self.raw[-1], self.message_type) if self.raw else None


class Probe:
    """A node in the test process that records topics and waits for conditions, bounded."""

    def __init__(self, name: str = 'probe'):
        self.node = Node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def record(self, topic: str, message_type) -> Recording:
        """Start recording ``topic``."""
        return Recording(self.node, topic, message_type)

    def spin_until(self, condition, timeout: float) -> bool:
        """Spin until ``condition()`` holds; False after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds``."""
        self.spin_until(lambda: False, seconds)

    def call(self, client, request, timeout: float = 10.0):
        """Call a service and return its response (None on time-out)."""
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        future = client.call_async(request)
        self.spin_until(future.done, timeout)
        return future.result() if future.done() else None

    def close(self) -> None:
        """Destroy the node."""
        self.executor.remove_node(self.node)
        self.node.destroy_node()


def stamp_ns(message) -> int:
    """Return a message's header stamp in integer nanoseconds."""
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def init_rclpy():
    """Initialise rclpy for a test module (its own context each time)."""
    rclpy.init()


def shutdown_rclpy():
    """Shut rclpy down after a test module."""
    rclpy.try_shutdown()
