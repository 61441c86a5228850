# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What a recorder lost, told by the publishers' sequence numbers (no rclpy).

Every DDS writer numbers what it sends 1, 2, 3, ...; the middleware gives the number with each
message taken (``publication_sequence_number``). A recorder that fell behind a publisher's
history, or a best-effort link that dropped a sample, leaves a gap in those numbers, so the
gaps count exactly what never reached the bag. A topic with several publishers interleaves
several numberings that cannot be told apart here (rclpy does not give the writer's id), so
only a topic with one publisher is counted; a number lower than the last starts a new writer
(a node respawned), whose first number is its start. Messages taken without a number (the one
an executor hands to a callback) are counted as filling the gap they stand in.
"""

from collections import deque
from dataclasses import dataclass


@dataclass
class SequenceGaps:
    """The sequence numbers of one topic's publisher, as the recorder took its messages."""

    #: Messages the numbers say were sent but never taken.
    lost: int = 0
    #: The last number seen, or None before the first.
    last: int | None = None
    #: Messages taken without a number since the last numbered one.
    unnumbered: int = 0
    #: Whether the count is meaningful (False once several publishers were seen at once).
    countable: bool = True

    def take(self, number: int | None) -> None:
        """Count one message taken, with its publication sequence number (None if unknown)."""
        if number is None or number <= 0:
            self.unnumbered += 1
            return
        if self.last is not None and number > self.last:
            self.lost += max(0, number - self.last - 1 - self.unnumbered)
        self.last = number
        self.unnumbered = 0

    def publishers_seen(self, count: int) -> None:
        """Note how many publishers the topic has now; more than one stops the count."""
        if count > 1:
            self.countable = False


class StampMatcher:
    """The crank samples one output topic of the twin has no message for, matched by stamp.

    Each crank sample gives every output topic a message with its stamp (the contract), so a
    crank stamp without one is a lost output. The two streams reach a recorder on different
    readers, in no fixed order between them; a crank stamp is judged once it is ``horizon``
    older than the newest crank stamp (or at :meth:`finish`), so memory stays bounded by the
    horizon. Crank samples before the topic's first message or after its last are counted
    apart, as ``at_ends``: there the recorder started or stopped, which is no loss by itself.
    """

    def __init__(self, horizon_ns: int = 10_000_000_000):
        self.horizon_ns = horizon_ns
        #: Crank samples inside the topic's span without a message of their stamp.
        self.missing = 0
        #: Crank samples before its first message or after its last.
        self.at_ends = 0
        self._cranks: deque[int] = deque()
        self._outputs: set[int] = set()
        self._first: int | None = None
        self._last: int | None = None

    def crank(self, stamp: int) -> None:
        """Note a crank sample's stamp [ns]; judge those older than the horizon."""
        self._cranks.append(stamp)
        cutoff = stamp - self.horizon_ns
        while self._cranks and self._cranks[0] < cutoff:
            self._judge(self._cranks.popleft(), final=False)

    def output(self, stamp: int) -> None:
        """Note a message of the output topic with ``stamp`` [ns]."""
        self._outputs.add(stamp)
        if self._first is None or stamp < self._first:
            self._first = stamp
        if self._last is None or stamp > self._last:
            self._last = stamp

    def _judge(self, stamp: int, final: bool) -> None:
        if stamp in self._outputs:
            self._outputs.discard(stamp)
        elif self._first is None or self._last is None or stamp < self._first or (
                final and stamp > self._last):
            self.at_ends += 1
        else:
            self.missing += 1
        # outputs older than every crank stamp still to judge can never match: forget them
        if len(self._outputs) > 4 * len(self._cranks) + 1000:
            oldest = self._cranks[0] if self._cranks else stamp
            self._outputs = {s for s in self._outputs if s >= oldest}

    def finish(self) -> None:
        """Judge every crank stamp still pending (the recording ended)."""
        while self._cranks:
            self._judge(self._cranks.popleft(), final=True)
