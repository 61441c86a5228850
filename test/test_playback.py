# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""replay's clock (shaker_twin.bags.playback) on a clock the test moves: pause, steps, seek."""

import threading

import pytest

from shaker_twin.bags.playback import PLAY, Playback, PlaybackError, SEEK, STOP


class Steady:
    """A steady clock that moves only when told."""

    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _never() -> bool:
    return False


def test_messages_are_due_at_their_bag_time_over_the_rate():
    clock = Steady()
    playback = Playback(0, 10_000_000_000, rate=2.0, clock=clock)
    playback.begin(0)
    clock.now += 0.5                       # 1 s of bag time at twice the speed
    assert playback.wait_until_due(1_000_000_000, _never) == PLAY
    # the rate changed half-way: what was played stays, the rest goes at the new rate
    playback.played(1_000_000_000)
    playback.set_rate(1.0)
    clock.now += 1.0
    assert playback.wait_until_due(2_000_000_000, _never) == PLAY


def test_paused_it_waits_and_a_step_plays_one_message_at_once():
    clock = Steady()
    playback = Playback(0, 10_000_000_000, paused=True, clock=clock)
    playback.begin(0)
    stepped = []
    worker = threading.Thread(target=lambda: stepped.append(
        playback.wait_until_due(5_000_000_000, _never)))
    worker.start()
    worker.join(timeout=0.3)
    assert worker.is_alive()                           # paused: it waits, however long
    assert playback.play_next()
    worker.join(timeout=2.0)
    assert stepped == [PLAY]
    playback.played(5_000_000_000)
    # resuming goes on from the stepped message, not from where the clock has got to
    clock.now += 60.0
    playback.resume()
    assert not playback.play_next()                    # not paused: no step
    clock.now += 0.999
    done = []
    late = threading.Thread(target=lambda: done.append(
        playback.wait_until_due(6_000_000_000, _never)))
    late.start()
    late.join(timeout=0.3)
    assert late.is_alive()                             # 1 ms of bag time still to go
    clock.now += 0.002
    late.join(timeout=2.0)
    assert done == [PLAY]


def test_pause_holds_the_bag_time_reached():
    clock = Steady()
    playback = Playback(0, 10_000_000_000, clock=clock)
    playback.begin(0)
    clock.now += 2.0
    playback.pause()
    assert playback.paused and playback.position_ns == 2_000_000_000
    clock.now += 30.0
    playback.resume()
    clock.now += 1.0
    assert playback.wait_until_due(3_000_000_000, _never) == PLAY
    assert playback.toggle_paused() is True and playback.toggle_paused() is False


def test_a_seek_wakes_the_wait_and_is_taken_once():
    playback = Playback(0, 10_000_000_000, paused=True)
    playback.begin(0)
    answers = []
    worker = threading.Thread(target=lambda: answers.append(
        playback.wait_until_due(9_000_000_000, _never)))
    worker.start()
    playback.seek(4_000_000_000)
    worker.join(timeout=2.0)
    assert answers == [SEEK]
    assert playback.take_seek() == 4_000_000_000 and playback.take_seek() is None
    assert playback.paused                              # a seek keeps a pause


def test_a_stop_ends_any_wait():
    playback = Playback(0, 10_000_000_000, paused=True)
    stop = threading.Event()
    answers = []
    worker = threading.Thread(target=lambda: answers.append(
        playback.wait_until_due(1, stop.is_set)))
    worker.start()
    stop.set()
    worker.join(timeout=2.0)
    assert answers == [STOP]


@pytest.mark.parametrize('control, value, words', [
    ('seek', -1, 'outside the bag'), ('seek', 10_000_000_001, 'outside the bag'),
    ('set_rate', 0.0, 'above 0'), ('set_rate', 2000.0, 'at most 1000')])
def test_what_the_bag_cannot_do_is_refused_in_words(control, value, words):
    playback = Playback(0, 10_000_000_000)
    with pytest.raises(PlaybackError, match=words):
        getattr(playback, control)(value)
    assert playback.rate == 1.0 and playback.take_seek() is None
