# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What a recorder lost: sequence-number gaps and outputs matched to crank stamps (no graph)."""

import tracemalloc

from hypothesis import given, settings
from hypothesis import strategies as st

from shaker_twin.bags.sequence import SequenceGaps, StampMatcher
from shaker_twin.model.mechanism.crank_stream import FIT_START_SAMPLES


@given(st.integers(2, 300), st.sets(st.integers(1, 300)), st.sets(st.integers(1, 300)))
@settings(max_examples=200, deadline=None)
def test_gaps_count_exactly_the_numbers_never_taken(sent, dropped, unnumbered):
    # messages 1..sent, some dropped, some taken without their number (as an executor hands
    # one to the callback): between the first and last numbered ones every drop is counted
    gaps = SequenceGaps()
    taken = [n for n in range(1, sent + 1) if n not in dropped]
    for number in taken:
        gaps.take(None if number in unnumbered else number)
    numbered = [n for n in taken if n not in unnumbered]
    expected = len([n for n in dropped if numbered and numbered[0] < n < numbered[-1]])
    assert gaps.lost == expected


def test_a_respawned_publisher_starts_a_new_numbering():
    gaps = SequenceGaps()
    for number in (1, 2, 3, 5, 1, 2, 4):
        gaps.take(number)
    assert gaps.lost == 2        # 4 of the first writer, 3 of the second


def test_several_publishers_cannot_be_counted():
    gaps = SequenceGaps()
    gaps.publishers_seen(1)
    assert gaps.countable
    gaps.publishers_seen(2)
    assert not gaps.countable


@given(st.sets(st.integers(5, 95)),
       st.lists(st.integers(-3, 3), min_size=100, max_size=100))
@settings(max_examples=200, deadline=None)
def test_outputs_are_matched_to_crank_stamps_in_any_order_of_arrival(lost, shifts):
    # an output reaches the recorder up to three crank samples before or after its crank
    cranks = [10 * index for index in range(100)]
    events = [(index, 1, 'crank', stamp) for index, stamp in enumerate(cranks)]
    events += [(index + shift, 0, 'output', stamp) for index, (stamp, shift) in enumerate(
        zip(cranks, shifts)) if index not in lost]
    matcher = StampMatcher(horizon_ns=100)
    for _, _, kind, stamp in sorted(events):
        getattr(matcher, kind)(stamp)
    matcher.finish()
    assert matcher.missing == len(lost) and matcher.at_ends == 0


def test_crank_samples_outside_a_topics_span_are_counted_apart():
    matcher = StampMatcher(horizon_ns=1000)
    for stamp in range(0, 100, 10):
        matcher.crank(stamp)
        if 30 <= stamp <= 60 and stamp != 50:
            matcher.output(stamp)
    matcher.finish()
    assert matcher.missing == 1        # 50
    assert matcher.at_ends == 6        # 0, 10, 20 before; 70, 80, 90 after


def test_a_position_only_encoders_first_samples_are_no_loss_and_not_at_the_ends():
    # the kinematics' speed fit starts with them: the outputs begin at the third sample, in
    # each segment (a looping replay starts the fit again)
    matcher = StampMatcher(horizon_ns=1_000_000_000_000)
    matcher.fit_samples = FIT_START_SAMPLES
    for loop in range(2):
        for index in range(3000):       # 3 s loops: longer than a jump's two seconds
            stamp = 5_000_000_000 + index * 1_000_000
            matcher.crank(stamp)
            if index >= FIT_START_SAMPLES and index != 50:
                matcher.output(stamp)
    matcher.finish()
    assert matcher.jumps == 1
    assert matcher.missing == 2 and matcher.at_ends == 0    # only index 50, in each loop
    # a third sample without its output is before the span: at the ends, as before
    late = StampMatcher(horizon_ns=1000)
    late.fit_samples = FIT_START_SAMPLES
    for index in range(10):
        late.crank(index)
        if index > FIT_START_SAMPLES:
            late.output(index)
    late.finish()
    assert (late.missing, late.at_ends) == (0, 1)


@given(st.sets(st.tuples(st.integers(0, 2), st.integers(0, 399))),
       st.lists(st.integers(-3, 3), min_size=1200, max_size=1200))
@settings(max_examples=100, deadline=None)
def test_a_looping_replay_is_matched_loop_by_loop(lost, shifts):
    # three loops of a 4 s bag at 100 Hz: the same stamps each time, the outputs up to three
    # samples before or after their crank, across the seams too
    period = 10_000_000
    stamps = [period * index for index in range(400)]
    events, loop_of = [], []
    for loop in range(3):
        for index, stamp in enumerate(stamps):
            order = 400 * loop + index
            events.append((order, 1, 'crank', stamp))
            if (loop, index) not in lost:
                events.append((order + shifts[order], 0, 'output', stamp))
            loop_of.append(loop)
    matcher = StampMatcher(horizon_ns=1_000_000_000)
    for _, _, kind, stamp in sorted(events):
        getattr(matcher, kind)(stamp)
        assert len(matcher._segments) <= 2         # memory: a loop or two, never the run
    matcher.finish()
    assert matcher.jumps == 2
    # every lost output is counted, as missing or, at a loop's first or last samples, at an end
    assert matcher.missing + matcher.at_ends == len(lost)
    inside = {(loop, index) for loop, index in lost
              if any(i < index and (loop, i) not in lost for i in range(400))
              and any(i > index and (loop, i) not in lost for i in range(400))}
    assert matcher.missing == len(inside)


def test_a_long_straight_run_keeps_the_matchers_memory_flat():
    # the recorder's hour, in short: an hour of crank stamps and their outputs through one
    # matcher; at this start the set it once kept its outputs in doubled its table between
    # 400,000 and 500,000 samples (5.5 MiB for good across the recorder's eleven)
    matcher, start = StampMatcher(), 1_798_100_881_215_455_032
    tracemalloc.start()
    try:
        for index in range(600_000):
            stamp = start + index * 1_000_000
            matcher.crank(stamp)
            matcher.output(stamp)
            if index == 100_000:
                settled = tracemalloc.get_traced_memory()[0]
        grown = tracemalloc.get_traced_memory()[0] - settled
    finally:
        tracemalloc.stop()
    assert grown < 64 * 1024, grown
    matcher.finish()
    assert matcher.missing == 0 and matcher.at_ends == 0
