# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The watch that wakes an executor's waits when the wall clock is set back (no ROS graph)."""

import gc
import threading
import time

from shaker_twin.nodes.clock import ClockStepWatch, STEP_BACK_NS


class _Timer:
    def __init__(self, canceled=False):
        self.canceled, self.resets = canceled, 0

    def is_canceled(self):
        return self.canceled

    def reset(self):
        self.resets += 1


class _Node:
    def __init__(self):
        self.timers = [_Timer(), _Timer(canceled=True)]


class _Executor:
    """What the watch uses of an executor: wake() and its nodes."""

    def __init__(self):
        self.nodes = [_Node()]
        self.woken = threading.Event()
        self.wakes = 0

    def wake(self):
        self.wakes += 1
        self.woken.set()

    def get_nodes(self):
        return self.nodes


class _WallClock:
    """The steady clock, moved by hand by ``offset_ns``."""

    def __init__(self):
        self.offset_ns = 0

    def __call__(self):
        return time.monotonic_ns() + self.offset_ns


def _watch(executor, wall):
    return ClockStepWatch(executor, wall_ns=wall, period_s=0.005)


def test_a_step_back_wakes_the_executor_and_resets_its_timers_once():
    executor, wall = _Executor(), _WallClock()
    watch = _watch(executor, wall)
    try:
        time.sleep(0.05)
        assert executor.wakes == 0                         # a clock running on: nothing
        wall.offset_ns -= 5_000_000_000                    # set back 5 s
        assert executor.woken.wait(2.0)
        time.sleep(0.05)
        assert (executor.wakes, watch.steps) == (1, 1)     # once per step
        running, cancelled = executor.nodes[0].timers
        assert running.resets == 1 and cancelled.resets == 0   # a cancelled timer stays so
    finally:
        watch.stop()


def test_a_step_forward_or_a_small_slew_wakes_nothing():
    executor, wall = _Executor(), _WallClock()
    watch = _watch(executor, wall)
    try:
        wall.offset_ns += 5_000_000_000                    # set forward: waits end early
        time.sleep(0.05)
        wall.offset_ns -= STEP_BACK_NS // 2                # an NTP slew, not a step
        time.sleep(0.05)
        assert executor.wakes == 0 and watch.steps == 0
    finally:
        watch.stop()


def test_the_watch_ends_with_its_executor():
    executor = _Executor()
    watch = _watch(executor, _WallClock())
    del executor
    gc.collect()
    watch._thread.join(timeout=2.0)
    assert not watch._thread.is_alive()


class _HeldUp:
    """Clocks in step, but one look held up 50 ms between its wall and second steady reading.

    As a thread that loses the GIL to a long callback there: the wall clock then seems 50 ms
    behind the steady one, which it is not.
    """

    def __init__(self):
        self.readings, self.late_ns = 0, 0

    def steady(self):
        self.readings += 1
        if self.readings == 8:            # the second reading of the fourth look comes late
            self.late_ns = 50_000_000
        return time.monotonic_ns() + self.late_ns

    def wall(self):
        return time.monotonic_ns() + self.late_ns + 10**15


def test_a_look_held_up_between_its_readings_is_no_step():
    executor, clocks = _Executor(), _HeldUp()
    watch = ClockStepWatch(executor, wall_ns=clocks.wall, steady_ns=clocks.steady,
                           period_s=0.005)
    try:
        time.sleep(0.1)
        assert clocks.readings > 8 and executor.wakes == 0 and watch.steps == 0
    finally:
        watch.stop()
