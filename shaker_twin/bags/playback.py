# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The replay's clock: where in the bag it is, how fast it goes, paused or not; no rclpy.

``replay``'s loop asks :meth:`Playback.wait_until_due` before each message; its controls (the
keyboard, the replay node's services and parameters) call :meth:`pause`, :meth:`resume`,
:meth:`toggle_paused`, :meth:`play_next`, :meth:`set_rate` and :meth:`seek` from other threads.
Bag time maps to the steady clock through an anchor (a bag time and the steady time it was
at), moved whenever the rate changes or playing resumes, so neither jumps.
"""

import threading
import time
from typing import Callable

#: What :meth:`Playback.wait_until_due` returns.
PLAY, SEEK, STOP = 'play', 'seek', 'stop'
#: Longest one wait lasts before the stop flag is looked at again [s].
WAKE_S = 0.1


class PlaybackError(ValueError):
    """A control asked for something the bag cannot do (a seek outside it, a rate of 0)."""


class Playback:
    """The mapping of bag time to the steady clock, with pause, steps, rate and seek.

    ``start_ns`` and ``end_ns`` bound the bag (the seek range); ``max_rate`` bounds the rate.
    ``clock`` is the steady clock [s] (a test gives its own).
    """

    def __init__(self, start_ns: int, end_ns: int, rate: float = 1.0, paused: bool = False,
                 max_rate: float = 1000.0, clock: Callable[[], float] = time.monotonic):
        self.start_ns, self.end_ns, self.max_rate = start_ns, end_ns, max_rate
        self._clock = clock
        self._condition = threading.Condition()
        self._check_rate(rate)
        self.rate = rate
        self.paused = paused
        #: the bag time of the last message played (or the start of the window)
        self.position_ns = start_ns
        self._anchor_bag, self._anchor_steady = start_ns, clock()
        self._steps = 0
        self._seek_to: int | None = None

    def clock(self) -> float:
        """Return the steady clock's time [s]."""
        return self._clock()

    def _check_rate(self, rate: float) -> None:
        if not 0.0 < rate <= self.max_rate:
            raise PlaybackError(f'a rate must be above 0 and at most {self.max_rate:g}, got '
                                f'{rate:g}')

    def _now_ns(self) -> int:
        """Return the bag time now (where a paused playback stands)."""
        if self.paused:
            return self.position_ns
        return self._anchor_bag + int((self._clock() - self._anchor_steady) * self.rate * 1e9)

    def _anchor(self, bag_ns: int) -> None:
        self._anchor_bag, self._anchor_steady = bag_ns, self._clock()

    def begin(self, bag_ns: int) -> None:
        """Start (or start again, after a seek or a loop) at bag time ``bag_ns``."""
        with self._condition:
            self.position_ns = bag_ns
            self._anchor(bag_ns)

    def wait_until_due(self, timestamp_ns: int, stopped: Callable[[], bool]) -> str:
        """Wait until the message of ``timestamp_ns`` is due; return PLAY, SEEK or STOP.

        Paused, it waits for :meth:`resume` or for a :meth:`play_next` step, which plays it at
        once. SEEK: a seek was asked for (read the target with :meth:`take_seek`).
        """
        with self._condition:
            while True:
                if stopped():
                    return STOP
                if self._seek_to is not None:
                    return SEEK
                if self.paused:
                    if self._steps:
                        self._steps -= 1
                        return PLAY
                    self._condition.wait(WAKE_S)
                    continue
                wait = (timestamp_ns - self._anchor_bag) / (self.rate * 1e9) - \
                    (self._clock() - self._anchor_steady)
                if wait <= 0.0:
                    return PLAY
                self._condition.wait(min(wait, WAKE_S))

    def played(self, timestamp_ns: int) -> None:
        """Note that the message of ``timestamp_ns`` went out."""
        with self._condition:
            self.position_ns = timestamp_ns
            if self.paused:
                # a step moves the anchor with it: resuming goes on from here
                self._anchor(timestamp_ns)

    def pause(self) -> None:
        """Pause where the playback is."""
        with self._condition:
            if not self.paused:
                self.position_ns = max(self.position_ns, min(self._now_ns(), self.end_ns))
                self.paused = True
            self._condition.notify_all()

    def resume(self) -> None:
        """Go on from where it was paused."""
        with self._condition:
            if self.paused:
                self.paused = False
                self._anchor(self.position_ns)
            self._condition.notify_all()

    def toggle_paused(self) -> bool:
        """Pause or resume; return whether it is paused now."""
        with self._condition:
            if self.paused:
                self.resume()
            else:
                self.pause()
            return self.paused

    def play_next(self) -> bool:
        """Paused: play the next message at once; return False when not paused."""
        with self._condition:
            if not self.paused:
                return False
            self._steps += 1
            self._condition.notify_all()
            return True

    def set_rate(self, rate: float) -> None:
        """Change the rate from now on (the bag time reached so far stays)."""
        self._check_rate(rate)
        with self._condition:
            if not self.paused:
                self._anchor(self._now_ns())
            self.rate = rate
            self._condition.notify_all()

    def seek(self, bag_ns: int) -> None:
        """Go to bag time ``bag_ns`` (within the bag), forward or back; paused stays paused."""
        if not self.start_ns <= bag_ns <= self.end_ns:
            raise PlaybackError(
                f'a seek to {(bag_ns - self.start_ns) * 1e-9:.9g} s is outside the bag, which '
                f'spans 0 to {(self.end_ns - self.start_ns) * 1e-9:.9g} s from its start')
        with self._condition:
            self._seek_to = bag_ns
            self._condition.notify_all()

    def take_seek(self) -> int | None:
        """Return the bag time a seek asked for (once), or None."""
        with self._condition:
            target, self._seek_to = self._seek_to, None
            return target
