# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Taking the messages already queued on a subscription: in its callback, or by polling.

rclpy's executors rebuild their wait set for every message they deliver, about 200 us of
Python on the development machine: at a 1 kHz crank stream that is most of a node's CPU. A
callback that also takes what is already waiting pays that once per burst instead of once per
message, so a node that falls behind catches up instead of dropping. It uses the subscription
handle's ``take_message``, which is what the executors themselves call; where it is missing,
nothing is drained and every message still arrives through the executor.

A reader that only needs what has arrived by its next look (a recorder, a viewer's bridge) does
better still on a node no executor spins (:func:`polled_node`): the EventsExecutor queues one
event for every message a subscription of its nodes receives, and handles each, even where the
callback already took the message, so a process that falls behind for minutes grows that
queue without bound; a node it does not spin gets no events, and its messages wait in their
histories until taken.
"""

from typing import Any, Iterator

from rclpy.node import Node
from rclpy.subscription import Subscription


class PolledNode(Node):
    """A hidden node beside ``owner`` for subscriptions read by polling (:func:`polled_node`)."""

    def __init__(self, owner: Node, name: str):
        # no global arguments: the owner resolves every topic name, its node-specific remaps
        # included, and a ``__node:=`` rename meant for the owner does not rename this one
        super().__init__(name, context=owner.context, namespace=owner.get_namespace(),
                         start_parameter_services=False, enable_rosout=False,
                         use_global_arguments=False)
        #: The node whose names (namespace, remaps) the subscriptions follow.
        self.owner = owner


def polled_node(owner: Node, name: str) -> PolledNode:
    """Return a hidden node ``_<name>`` beside ``owner`` for subscriptions read by polling.

    Same context and namespace; no parameter services, no rosout. Never add it to an executor:
    its subscriptions' callbacks are never called, and :func:`take_queued_with_info` reads them.
    Destroy it with its owner.
    """
    return PolledNode(owner, f'_{name}')


def polled_subscription(reader: PolledNode, msg_type: type, topic: str, qos) -> Subscription:
    """Subscribe ``reader`` (a :func:`polled_node`) to ``topic``, raw, for polling.

    ``topic`` is resolved as its owner would resolve it, with the owner's remaps (global and
    node-specific alike).
    """
    return reader.create_subscription(msg_type, reader.owner.resolve_topic_name(topic),
                                      _never_called, qos, raw=True)


def _never_called(message) -> None:
    """Stand in for a callback: a polled node's subscriptions are read by taking."""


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
