# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""How the nodes keep time when the wall clock is stepped: steady timers, woken waits.

rcl's timers run on the node clock; on the system clock one set back by 5 s (by hand, by an
NTP step) waits 5 s for its next call, so a monitor stops checking and a crank driver stops
publishing for as long (seen with libfaketime: RELIABILITY.md, "Time that jumps"). Off
``use_sim_time`` the nodes' timers therefore tick on the steady clock; stamps stay the node
clock's. On ``use_sim_time`` they keep ``/clock``'s pace (a paused replay: no ticks), and
:func:`steady_now_ns` is None there: a pause of ``/clock`` is no step.

That is not all a real step does. The rclpy and Fast DDS wheels wait with deadlines on the
wall clock (``pthread_cond_timedwait`` on CLOCK_REALTIME, seen in gdb in rmw_wait's Fast DDS
WaitSet and in the EventsExecutor's threads), so a wait under way when the clock is set back
lasts the step longer, timers on the steady clock or not: the monitor's checks came 5 s late
after a 5 s step. :class:`ClockStepWatch`, which :func:`~shaker_twin.nodes.spin.new_executor`
gives every executor, wakes such waits.
"""

import threading
import time
from typing import Any, Callable
import weakref

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.timer import Timer


def _on_sim_time(node: Node) -> bool:
    return bool(node.get_parameter('use_sim_time').value)


def tick_timer(node: Node, period_s: float, callback: Callable[[], None]) -> Timer:
    """Return a timer of ``node`` every ``period_s``: steady clock, or ``/clock`` on sim time."""
    clock = None if _on_sim_time(node) else Clock(clock_type=ClockType.STEADY_TIME)
    return node.create_timer(period_s, callback, clock=clock)


def steady_now_ns(node: Node) -> int | None:
    """Return the steady clock [ns] beside the node clock, or None on sim time."""
    return None if _on_sim_time(node) else time.monotonic_ns()


#: How often the wall clock is compared with the steady clock [s].
STEP_WATCH_PERIOD_S = 0.1
#: A wall clock that loses this much against the steady clock between two looks was set
#: back [ns] (the two drift apart by microseconds a second).
STEP_BACK_NS = 20_000_000
#: Longest the three readings of one look may take for it to count [ns].
CLEAN_READ_NS = 1_000_000


class ClockStepWatch:
    """Wakes an executor's waits, and its timers, when the wall clock is set back.

    A thread of its own compares the wall clock with the steady clock every
    :data:`STEP_WATCH_PERIOD_S`. On a step back it wakes the executor (whose wait then starts
    again, its deadline taken after the step) and resets each timer of its nodes (the
    EventsExecutor waits for its timers in a thread that only a timer's change wakes): a timer
    is then called one period after the step, not the step later. A step forward needs
    nothing: waits end early, and are waited again. The thread holds the executor weakly and
    ends with it, or with :meth:`stop`. ``wall_ns`` and ``steady_ns`` are the clocks (tests
    give their own).
    """

    def __init__(self, executor: Any, wall_ns: Callable[[], int] = time.time_ns,
                 steady_ns: Callable[[], int] = time.monotonic_ns,
                 period_s: float = STEP_WATCH_PERIOD_S):
        self._executor = weakref.ref(executor)
        self._wall_ns, self._steady_ns = wall_ns, steady_ns
        self._period_s = period_s
        self._stopped = threading.Event()
        #: how many steps back were seen (and woken)
        self.steps = 0
        self._thread = threading.Thread(target=self._run, name='clock_step_watch', daemon=True)
        self._thread.start()

    def _offset(self) -> int | None:
        """Return the wall clock minus the steady clock [ns], or None if not read cleanly.

        The wall clock is read between two readings of the steady clock: a thread held up
        between the readings (the GIL taken by a long callback, a busy machine) would
        otherwise see the wall clock fall behind by the hold-up, a step back that never was.
        """
        before = self._steady_ns()
        wall = self._wall_ns()
        after = self._steady_ns()
        if after - before > CLEAN_READ_NS:
            return None
        return wall - (before + after) // 2

    def _run(self) -> None:
        offset = None
        while not self._stopped.wait(self._period_s):
            now_offset = self._offset()
            if now_offset is None:
                continue                # held up while reading: look again next time
            stepped_back = offset is not None and now_offset < offset - STEP_BACK_NS
            offset = now_offset
            executor = self._executor()
            if executor is None:
                return                  # the executor is gone: so is the need
            if stepped_back:
                self.steps += 1
                wake_executor(executor)
            del executor                # not kept alive by this thread between looks

    def stop(self) -> None:
        """End the thread, and wait for it."""
        self._stopped.set()
        if self._thread is not threading.current_thread():
            self._thread.join()


def wake_executor(executor: Any) -> None:
    """Wake ``executor`` from its wait, and make each timer of its nodes due a period on."""
    try:
        executor.wake()
        for node in executor.get_nodes():
            for timer in list(node.timers):
                if not timer.is_canceled():   # a cancelled timer stays so
                    timer.reset()
    except Exception:  # noqa: B902 - a node or executor going away meanwhile: nothing to wake
        pass
