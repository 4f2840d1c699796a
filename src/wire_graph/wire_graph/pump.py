"""A lean receive loop: one rcl wait set over a fixed set of subscriptions, no executor.

The executor builds a new wait set and a task per callback on every spin; for a
subscriber that handles several messages per 200 us tick that machinery is the cost.
``SubscriptionPump`` takes every pending message of every subscription, in subscription
order, and waits on its one wait set only when there is none. A subscription given a batch
callback has its pending messages taken in one call (``rcl_take``: the loop in C) and handed over
as one list (an observer of the lockstep topics does its bookkeeping a batch at a time, not per
message). An observer in a process of its own also lets messages gather between two takes
(``gather``) instead of waking on each one.
"""

import time

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.serialization import deserialize_message

from . import rcl_take

OBSERVER_GATHER = 0.02   # s an observer in its own process lets messages gather (``gather``)


class SubscriptionPump:
    def __init__(self, context, subscriptions, with_info: bool = False, batches: dict | None = None,
                 gather: float = 0.0):
        """``with_info``: callbacks get (message, message info) — sequence numbers, timestamps.
        ``batches``: {subscription: callback} called once per dispatch with the list of what it took,
        serialized (CDR bytes; ``with_info``: the lists of the messages, their source timestamps and
        their publication sequence numbers), instead of the subscription's callback. ``gather``: s
        of wall time ``pump`` sleeps after it dispatched messages, so that the next pump takes what
        came meanwhile as one batch (an observer in its own process: it wakes a few hundred times a
        second instead of on every message, and holds nothing back, its readers' keep-all histories
        holding what comes). A raw subscription without a batch callback is taken through
        ``rcl_take`` too, unless ``with_info``."""
        self.context = context
        self.gather = gather
        self.with_info = with_info
        self.batches = dict(batches or {})
        self.subscriptions = list(subscriptions)
        self.handles = [subscription.handle for subscription in self.subscriptions]
        self.take_batch = rcl_take.take_all_with_info if with_info else rcl_take.take_all
        self.wait_set = _rclpy.WaitSet(len(self.subscriptions), 0, 0, 0, 0, 0, context.handle)

    def pump(self, timeout_sec: float) -> int:
        """Take and dispatch every pending message; if there was none, wait up to ``timeout_sec``
        for one and dispatch what came. Returns the count. (The handles' context managers, which
        guard against a concurrent destroy, are left out: this loop owns the node.)"""
        handled = self.dispatch()
        if not handled:
            self.wait_set.clear_entities()
            for handle in self.handles:
                self.wait_set.add_subscription(handle)
            self.wait_set.wait(round(timeout_sec * 1e9))
            handled = self.dispatch()
        if handled and self.gather:
            time.sleep(self.gather)
        return handled

    def dispatch(self) -> int:
        """Take and dispatch every pending message, without waiting; returns the count."""
        handled = 0
        for subscription, handle in zip(self.subscriptions, self.handles):
            batch = self.batches.get(subscription)
            if batch is not None:
                taken = self.take_batch(handle.pointer)
                if self.with_info:
                    if taken[0]:
                        batch(*taken)
                        handled += len(taken[0])
                elif taken:
                    batch(taken)
                    handled += len(taken)
                continue
            if subscription.raw and not self.with_info:
                while (taken := rcl_take.take(handle.pointer)) is not None:
                    subscription.callback(taken)
                    handled += 1
                continue
            while True:
                taken = handle.take_message(subscription.msg_type, subscription.raw)
                if taken is None:
                    break
                if self.with_info:
                    subscription.callback(*taken)
                else:
                    subscription.callback(taken[0])
                handled += 1
        return handled


def latest_message(subscription):
    """A batch callback that gives the subscription's callback the last message of the batch only,
    decoded: for a node's /clock reader (rclpy's TimeSource), as a clock only ever reads the latest
    time and the lockstep callbacks take time from the messages' stamps."""
    return lambda batch: subscription.callback(deserialize_message(batch[-1], subscription.msg_type))


def clock_batches(subscriptions) -> dict:
    """``batches`` for the /clock readers among ``subscriptions`` (``latest_message``)."""
    return {subscription: latest_message(subscription) for subscription in subscriptions
            if subscription.topic_name == "/clock"}
