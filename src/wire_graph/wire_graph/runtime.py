"""Running a lockstep node: refuse bad parameters in one line, start once peers match, stop cleanly.

Start-up rule that makes the first tick safe: a node subscribes to its inputs only once
its outputs have matched their subscribers. The controller is then ready before the
bridge listens, the bridge before the plant publishes tick 0, and no message is lost.
"""

import sys
import time

from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from wire_core.kernels import load_kernels
from wire_core.validation import ConfigError

from .parameters import refuse
from .pump import SubscriptionPump

SERVICE_PERIOD = 0.05  # s of wall time between executor passes for services and timers
PUBLISH_BLOCKED = 1e-3  # s: a publish that took longer (normally ~5 us) blocked on a reader


class LockstepNode(Node):
    """A node of the lockstep loop. Subclasses list the peers they need, what ``start`` does and
    which parameters may change at run time (RUN_TIME); every other one is read at start-up."""

    RUN_TIME: tuple = ()   # parameter names, or prefixes ending in "." (e.g. "faults.")

    def __init__(self, name: str):
        super().__init__(name)
        self.finished = False
        self.observers = self.declare_parameter("lockstep_observers", 0).value
        self.publish_waits = 0        # publishes that blocked (over PUBLISH_BLOCKED) on a slow reader
        self.publish_wait_time = 0.0  # s of wall time they took

    def send(self, publisher, data: bytes) -> None:
        """Publish a lockstep message (CDR bytes). A reliable keep-all reader that does not keep up
        fills the writer's history: publish then blocks until it acknowledges, and Fast DDS gives
        up after its blocking time (RCLError "cannot publish data"); the node tries again. So a
        slow subscriber slows the loop down but never makes a node fail or lose a message; the
        time publishes spent blocked is counted. (The guard against a concurrent destroy is left
        out, as in the pump: the loop owns the node.)"""
        started = time.perf_counter()
        while True:
            try:   # the handle's publish, without Publisher.publish's type checks and destroy guard
                publisher.handle.publish_raw(data)
                break
            except _rclpy.RCLError:
                if not rclpy.ok(context=self.context):
                    raise
        blocked = time.perf_counter() - started
        if blocked > PUBLISH_BLOCKED:
            self.publish_waits += 1
            self.publish_wait_time += blocked

    def required_peers(self) -> list:
        """[(publisher or subscription, matched peers needed)] before ``start``."""
        raise NotImplementedError

    def start(self) -> None:
        raise NotImplementedError

    def poll(self) -> None:
        """Called after every pass of the receive loop (at least every SERVICE_PERIOD of wall
        time): where a node checks its wall-clock timeouts. Default: nothing."""

    def fixed_refusal(self, parameters) -> SetParametersResult | None:
        """The refusal of a change to a parameter outside RUN_TIME (None: every one may change)."""
        for parameter in parameters:
            name = parameter.name
            if name != "use_sim_time" and not any(name == allowed or (allowed.endswith(".") and name.startswith(allowed))
                                                  for allowed in self.RUN_TIME):
                return SetParametersResult(successful=False, reason=f"{name}: fixed at start-up")
        return None

    def refuse_unknown_overrides(self) -> None:
        """A parameter given to this node that it does not declare is a mistake: refuse it."""
        unknown = sorted(set(self._parameter_overrides) - set(self._parameters))
        if unknown:
            raise ConfigError(f"{unknown[0]}: unknown parameter of {self.get_name()}")

    def peers_matched(self) -> bool:
        for endpoint, needed in self.required_peers():
            matched = (endpoint.get_subscription_count() if hasattr(endpoint, "get_subscription_count")
                       else endpoint.get_publisher_count())
            if matched < needed:
                return False
        return True


def run(node_class, argv=None) -> None:
    """Construct, wait for peers, start, spin until finished or signalled (SIGINT/SIGTERM)."""
    rclpy.init(args=sys.argv if argv is None else argv)
    node = None
    try:
        try:
            node = node_class()
            node.refuse_unknown_overrides()
        except ConfigError as error:
            refuse(node_class.NODE_NAME, error)
        load_kernels()   # before the peers can match: no compile stall inside the loop
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.peers_matched():
            executor.spin_once(timeout_sec=0.01)
        node.get_logger().info("peers matched, starting")
        node.start()
        # Lockstep messages go through the lean pump; services and timers (parameters) through
        # the executor every SERVICE_PERIOD of wall time.
        pump = SubscriptionPump(node.context, node.subscriptions)
        next_service = 0.0
        while rclpy.ok() and not node.finished:
            pump.pump(timeout_sec=SERVICE_PERIOD)
            node.poll()
            if time.monotonic() >= next_service:
                executor.spin_once(timeout_sec=0.0)
                next_service = time.monotonic() + SERVICE_PERIOD
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
