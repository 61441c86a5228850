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


#: A stamp older than its stream's newest by more than this is time that went back (a looping
#: replay, a restarted clock), not reordering [ns].
STAMP_JUMP_NS = 1_000_000_000


#: Outputs out of order or passed over that a segment keeps before it forgets the ones older
#: than every crank stamp still to judge.
UNORDERED_LIMIT = 1000


class _Segment:
    """One stretch of unbroken time of the crank and one output topic (between jumps back)."""

    def __init__(self) -> None:
        self.missing = 0
        self.at_ends = 0
        #: the first crank stamps of the segment, which may only start the twin's speed fit
        self.fit_start: set[int] = set()
        self.cranks: deque[int] = deque()
        #: the output stamps still to match, as they came (in order, as one publisher sends):
        #: a deque, not a set, because a set that has as many stamps leave as enter grows its
        #: table by itself now and then, and never shrinks it (the recorder's eleven sets
        #: doubled at once, 5.5 MiB for good, minutes into an hour: RELIABILITY.md, after run 23)
        self.outputs: deque[int] = deque()
        #: outputs that came out of order, and those a crank stamp passed over (a crank sample
        #: lost, or one still to come out of order): few, and pruned
        self.unordered: set[int] = set()
        #: the span of the output's stamps in this segment
        self.span_first: int | None = None
        self.span_last: int | None = None
        #: each stream's first and newest stamp in this segment (None: not entered yet)
        self.first: dict[str, int | None] = {'crank': None, 'output': None}
        self.newest: dict[str, int | None] = {'crank': None, 'output': None}

    def takes(self, stream: str, stamp: int) -> bool:
        """Tell whether ``stamp`` continues this segment's time for ``stream``."""
        newest = self.newest[stream]
        return newest is not None and stamp >= newest - STAMP_JUMP_NS

    def spanned(self, stream: str) -> bool:
        """Tell whether ``stream`` has run in this segment for longer than a jump."""
        first, newest = self.first[stream], self.newest[stream]
        return first is not None and newest is not None and newest - first > STAMP_JUMP_NS

    def near(self, stream: str, stamp: int) -> bool:
        """Tell whether ``stamp`` lies within a jump of this segment's newest for ``stream``."""
        newest = self.newest[stream]
        return newest is not None and abs(stamp - newest) <= STAMP_JUMP_NS

    def nearer(self, stream: str, stamp: int, other: '_Segment') -> bool:
        """Tell whether ``stamp`` is nearer this segment's newest than ``other``'s."""
        mine, theirs = self.newest[stream], other.newest[stream]
        return mine is not None and (theirs is None or abs(stamp - mine) <= abs(stamp - theirs))

    def add_crank(self, stamp: int, horizon_ns: int, fit_samples: int) -> None:
        if len(self.fit_start) < fit_samples:
            self.fit_start.add(stamp)
        self.cranks.append(stamp)
        cutoff = stamp - horizon_ns
        while self.cranks and self.cranks[0] < cutoff:
            self.judge(self.cranks.popleft(), final=False)

    def add_output(self, stamp: int) -> None:
        if self.outputs and stamp <= self.outputs[-1]:
            self.unordered.add(stamp)
        else:
            self.outputs.append(stamp)
        if self.span_first is None or stamp < self.span_first:
            self.span_first = stamp
        if self.span_last is None or stamp > self.span_last:
            self.span_last = stamp

    def _take_output(self, stamp: int) -> bool:
        """Take the output of ``stamp`` if it came; return whether it did."""
        outputs, unordered = self.outputs, self.unordered
        while outputs and outputs[0] < stamp:
            unordered.add(outputs.popleft())
        if outputs and outputs[0] == stamp:
            outputs.popleft()
            return True
        if stamp in unordered:
            unordered.discard(stamp)
            return True
        return False

    def judge(self, stamp: int, final: bool) -> None:
        if self._take_output(stamp):
            pass
        elif stamp in self.fit_start and (self.span_first is None or stamp < self.span_first):
            pass        # no output by design: the twin's speed fit starts with it
        elif self.span_first is None or self.span_last is None or stamp < self.span_first or (
                final and stamp > self.span_last):
            self.at_ends += 1
        else:
            self.missing += 1
        # outputs older than every crank stamp still to judge can never match: forget them
        if len(self.unordered) > UNORDERED_LIMIT:
            oldest = self.cranks[0] if self.cranks else stamp
            self.unordered = {s for s in self.unordered if s >= oldest}

    def finish(self) -> None:
        while self.cranks:
            self.judge(self.cranks.popleft(), final=True)


class StampMatcher:
    """The crank samples one output topic of the twin has no message for, matched by stamp.

    Each crank sample gives every output topic a message with its stamp (the contract), so a
    crank stamp without one is a lost output. The two streams reach a recorder on different
    readers, in no fixed order between them; a crank stamp is judged once it is ``horizon``
    older than the newest crank stamp (or at :meth:`finish`), so memory stays bounded by the
    horizon. Crank samples before the topic's first message or after its last are counted
    apart, as ``at_ends``: there the recorder started or stopped, which is no loss by itself.
    With ``fit_samples`` (a position-only encoder: ``crank_stream.FIT_START_SAMPLES``) the
    first crank samples of each segment before the topic's first message are not counted at
    all: they only start the kinematics' speed fit, and have no output by design.

    Time that goes back (a looping replay plays the same stamps again) starts a new segment.
    Each stream enters it at its own jump, since they reach the recorder in no fixed order,
    and a message that continues the previous segment's time (one that came late, across the
    seam) still goes there. At most two segments are kept: the previous one is judged whole
    once both streams have run a jump's length (1 s) into the new one, or when one jumps
    again, its ends counted as ``at_ends`` (a loop's seam). Loops shorter than about 2 s
    cannot be told from late messages.
    """

    def __init__(self, horizon_ns: int = 10_000_000_000, fit_samples: int = 0):
        self.horizon_ns = horizon_ns
        #: may be set until the first crank sample (the recorder learns it from that sample)
        self.fit_samples = fit_samples
        #: the previous segment (if any) and the current one
        self._segments: deque[_Segment] = deque([_Segment()])
        self._judged_missing = self._judged_at_ends = 0
        #: how many times time went back
        self.jumps = 0

    @property
    def missing(self) -> int:
        """Crank samples inside the topic's span without a message of their stamp."""
        return self._judged_missing + sum(segment.missing for segment in self._segments)

    @property
    def at_ends(self) -> int:
        """Crank samples before its first message or after its last (in each segment)."""
        return self._judged_at_ends + sum(segment.at_ends for segment in self._segments)

    def _segment_for(self, stream: str, stamp: int) -> _Segment:
        current = self._segments[-1]
        newest = current.newest[stream]
        if len(self._segments) == 1 and newest is not None and stamp >= newest - STAMP_JUMP_NS:
            # time running on, no seam near: every message but a few at each jump
            if stamp > newest:
                current.newest[stream] = stamp
            return current
        if len(self._segments) == 2 and all(current.spanned(name) for name in current.newest):
            self._judge_whole(self._segments.popleft())   # too long ago for late ones
        previous = self._segments[0] if len(self._segments) == 2 else None
        if previous is not None and previous.near(stream, stamp) and not (
                current.takes(stream, stamp) and current.nearer(stream, stamp, previous)):
            previous.newest[stream] = max(previous.newest[stream] or stamp, stamp)
            return previous                           # late, from before the seam
        if current.newest[stream] is None and previous is None:
            pass                                      # the first message of the stream
        elif current.takes(stream, stamp):
            pass
        elif current.newest[stream] is None:
            pass                                      # the other stream's jump: joined
        else:
            # time went back for this stream: a new segment; the one before is complete
            if len(self._segments) == 2:
                self._judge_whole(self._segments.popleft())
            self._segments.append(_Segment())
            self.jumps += 1
            current = self._segments[-1]
        newest = current.newest[stream]
        current.newest[stream] = stamp if newest is None else max(newest, stamp)
        if current.first[stream] is None:
            current.first[stream] = stamp
        return current

    def _judge_whole(self, segment: _Segment) -> None:
        segment.finish()
        self._judged_missing += segment.missing
        self._judged_at_ends += segment.at_ends

    def crank(self, stamp: int) -> None:
        """Note a crank sample's stamp [ns]; judge those older than the horizon."""
        self._segment_for('crank', stamp).add_crank(stamp, self.horizon_ns, self.fit_samples)

    def output(self, stamp: int) -> None:
        """Note a message of the output topic with ``stamp`` [ns]."""
        self._segment_for('output', stamp).add_output(stamp)

    def finish(self) -> None:
        """Judge every crank stamp still pending (the recording ended)."""
        for segment in self._segments:
            segment.finish()
