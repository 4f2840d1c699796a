"""A lean receive loop: one rcl wait set over a fixed set of subscriptions, no executor.

The executor builds a new wait set and a task per callback on every spin; for a
subscriber that handles several messages per 200 us tick that machinery is the cost.
``SubscriptionPump`` waits once and hands every pending message of every subscription
to its callback, in subscription order.
"""

from contextlib import ExitStack

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy


class SubscriptionPump:
    def __init__(self, context, subscriptions, with_info: bool = False):
        """``with_info``: callbacks get (message, message info) — sequence numbers, timestamps."""
        self.context = context
        self.with_info = with_info
        self.subscriptions = list(subscriptions)
        self.wait_set = _rclpy.WaitSet(len(self.subscriptions), 0, 0, 0, 0, 0, context.handle)

    def pump(self, timeout_sec: float) -> int:
        """Wait up to ``timeout_sec`` for a message, then dispatch all pending ones; return their count."""
        with ExitStack() as stack:
            stack.enter_context(self.context.handle)
            for subscription in self.subscriptions:
                stack.enter_context(subscription.handle)
            self.wait_set.clear_entities()
            for subscription in self.subscriptions:
                self.wait_set.add_subscription(subscription.handle)
            self.wait_set.wait(round(timeout_sec * 1e9))
            ready = self.wait_set.get_ready_entities("subscription")
        handled = 0
        for subscription in self.subscriptions:
            if subscription.handle.pointer not in ready:
                continue
            while True:
                with subscription.handle:
                    taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
                if taken is None:
                    break
                if self.with_info:
                    subscription.callback(*taken)
                else:
                    subscription.callback(taken[0])
                handled += 1
        return handled
