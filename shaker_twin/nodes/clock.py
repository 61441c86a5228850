# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""How the nodes keep time when the wall clock is stepped: timers on the steady clock.

rcl's timers run on the node clock; on the system clock one set back by 5 s (by hand, by an
NTP step) waits 5 s for its next call, so a monitor stops checking and a crank driver stops
publishing for as long (seen with libfaketime: RELIABILITY.md, "Time that jumps"). Off
``use_sim_time`` the nodes' timers therefore tick on the steady clock; stamps stay the node
clock's. On ``use_sim_time`` they keep ``/clock``'s pace (a paused replay: no ticks), and
:func:`steady_now_ns` is None there: a pause of ``/clock`` is no step.
"""

import time
from typing import Callable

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
