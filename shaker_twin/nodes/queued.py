# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Taking the messages already queued on a subscription, inside its callback.

rclpy's executors rebuild their wait set for every message they deliver, about 200 us of
Python on the development machine: at a 1 kHz crank stream that is most of a node's CPU. A
callback that also takes what is already waiting pays that once per burst instead of once per
message, so a node that falls behind catches up instead of dropping. It uses the subscription
handle's ``take_message``, which is what the executors themselves call; where it is missing,
nothing is drained and every message still arrives through the executor.
"""

from typing import Any, Iterator

from rclpy.subscription import Subscription


def take_queued(subscription: Subscription, limit: int) -> Iterator[Any]:
    """Yield up to ``limit`` messages already waiting on ``subscription``, oldest first.

    Serialized bytes from a raw subscription, else message instances.
    """
    for message, _info in take_queued_with_info(subscription, limit):
        yield message


def take_queued_with_info(subscription: Subscription,
                          limit: int) -> Iterator[tuple[Any, dict]]:
    """Yield up to ``limit`` (message, message info) already waiting, oldest first.

    The info is rmw's: ``received_timestamp`` and ``source_timestamp`` [ns, system time],
    ``publication_sequence_number`` (what the recorder counts losses by).
    """
    handle = subscription.handle
    take = getattr(handle, 'take_message', None)
    if take is None:
        return
    for _ in range(limit):
        try:
            with handle:
                taken = take(subscription.msg_type, subscription.raw)
        except Exception:  # noqa: B902 - destroyed while shutting down: nothing more to take
            return
        if taken is None:
            return
        yield taken
