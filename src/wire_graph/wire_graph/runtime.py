"""Running a lockstep node: refuse bad parameters in one line, start once peers match, stop cleanly.

Start-up rule that makes the first tick safe: a node subscribes to its inputs only once
its outputs have matched their subscribers. The controller is then ready before the
bridge listens, the bridge before the plant publishes tick 0, and no message is lost.

Stop rule: SIGINT and SIGTERM only ask the loop to stop (``stop_on_signals``); the loop ends at
its next pass and cleans up. No KeyboardInterrupt: raised inside rclpy's C++ (taking or
converting a message) it comes out as a RuntimeError ("Unable to convert call argument"), and
raised while a bag is being closed it loses the bag.
"""

from contextlib import contextmanager
import signal
import sys
import time

from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from wire_core.kernels import load_kernels
from wire_core.validation import ConfigError

from .parameters import refuse
from .pump import SubscriptionPump, clock_batches

SERVICE_PERIOD = 0.05  # s of wall time between executor passes for services and timers
FINAL_ACK_WAIT = 10.0  # s a stopping node waits for its readers to acknowledge what it published
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextmanager
def stop_on_signals(stop, ignore_once_stopped: bool = False, ignore_after: bool = False):
    """While in effect, SIGINT and SIGTERM call ``stop()`` and raise nothing (``stop`` only sets
    flags: it may run inside any bytecode, a second signal inside the first one's ``stop``). A
    signal that came while they were blocked (a process wire-sim starts, until it gets here) is
    taken now. ``ignore_once_stopped``: after a signal, later ones are ignored for good (the
    process is ending, and a second signal must not cut short what is left of it, its exit
    included: Python's own handlers are gone by then). ``ignore_after``: signals are ignored for
    good once the block is left, signalled or not (a node's process, whose work is done and which
    only exits then: a stop sent as it ends, by wire-sim or ros2 launch, must not kill it with
    SIGINT's status). A block inside this one that ignored them for good keeps them ignored."""
    signalled = False

    def on_signal(_signum, _frame):
        nonlocal signalled
        signalled = True
        stop()
    previous = {signum: signal.signal(signum, on_signal) for signum in STOP_SIGNALS}
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            for_good = signal.getsignal(signum) is not on_signal   # an inner block's SIG_IGN
            signal.signal(signum, signal.SIG_IGN if for_good or ignore_after or (ignore_once_stopped and signalled)
                          else handler)


class LockstepNode(Node):
    """A node of the lockstep loop. Subclasses name their ROLE (a key of ``contract.NODE_NAMES``: the
    kernels their process loads), list the peers they need, what ``start`` does and which
    parameters may change at run time (``OneLineRefusals.RUN_TIME``); every other one is read at
    start-up."""

    def __init__(self, name: str):
        super().__init__(name)
        self.finished = False
        self.observers = self.declare_parameter("lockstep_observers", 0).value
        self.publish_waits = 0        # publishes held back by a reader whose history was full
        self.publish_wait_time = 0.0  # s of wall time they took
        self.stopping = False         # the run is being stopped: a blocked publish gives up
        self.foreign = None           # another graph's message on an input topic, in words (poll stops the run)

    def send(self, publisher, data: bytes) -> None:
        """Publish a lockstep message (CDR bytes). A reliable keep-all reader that does not keep up
        fills the writer's history: publish then blocks until it acknowledges, and Fast DDS gives
        up after its blocking time (RCLError "cannot publish data"); the node tries again. So a
        slow subscriber slows the loop down but never makes a node fail or lose a message; the
        publishes that had to wait so, and the time they took, are counted (a publish that was
        only slow, the thread preempted on a busy machine, is not). Once the run is ``stopping`` a
        blocked message is dropped instead, so that a reader that stopped reading cannot hold the
        stop. (The guard against a concurrent destroy is left out, as in the pump: the loop owns
        the node.)"""
        try:   # the handle's publish, without Publisher.publish's type checks and destroy guard
            publisher.handle.publish_raw(data)
            return
        except _rclpy.RCLError:
            if not rclpy.ok(context=self.context):
                raise
        started = time.perf_counter()
        while not self.stopping:
            try:
                publisher.handle.publish_raw(data)
                break
            except _rclpy.RCLError:
                if not rclpy.ok(context=self.context):
                    raise
        self.publish_waits += 1
        self.publish_wait_time += time.perf_counter() - started

    def declare_number(self, name: str, default: float, rule) -> float:
        """A numeric parameter read as a ROS parameter file means it and as the core checks it: a
        whole number stands for the float (``duration: 4``), anything but a number is refused,
        and ``rule(name, value)`` (wire_core.validation) checks the range."""
        descriptor = ParameterDescriptor(dynamic_typing=True)
        return rule(name, self.declare_parameter(name, default, descriptor).value)

    def refuse_foreign(self, topic: str, stamp_ns: int, expected: str) -> None:
        """An input message this run's graph did not send (a stamp off its timeline): ignored, and
        the run stops at the next poll."""
        if self.foreign is None:
            self.foreign = (f"{topic} carried a message stamped {stamp_ns * 1e-9:.4f} s {expected}: another "
                            f"graph publishes on ROS_DOMAIN_ID {self.context.get_domain_id()}; this run stops "
                            "(give each graph its own domain)")
            self.get_logger().error(self.foreign)

    def flush(self, deadline: float | None = None) -> None:
        """Wait (until ``deadline``, monotonic s; default FINAL_ACK_WAIT from now) until every
        reader has what this node published: a node that stops must not take its last messages
        with it (a recorder in another process misses them)."""
        deadline = time.monotonic() + FINAL_ACK_WAIT if deadline is None else deadline
        for publisher in self.publishers:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                break
            publisher.wait_for_all_acked(Duration(seconds=remaining))

    def required_peers(self) -> list:
        """[(publisher or subscription, matched peers needed)] before ``start``."""
        raise NotImplementedError

    def start(self) -> None:
        raise NotImplementedError

    def poll(self) -> None:
        """Called after every pass of the receive loop (at least every SERVICE_PERIOD of wall
        time): stops the run (ConfigError) once another graph's message came, then checks the
        node's wall-clock timeouts."""
        if self.foreign:
            raise ConfigError(self.foreign)
        self.check_timeouts()

    def check_timeouts(self) -> None:
        """The node's wall-clock timeouts (poll). Default: none."""

    def peers_matched(self) -> bool:
        for endpoint, needed in self.required_peers():
            matched = (endpoint.get_subscription_count() if hasattr(endpoint, "get_subscription_count")
                       else endpoint.get_publisher_count())
            if matched < needed:
                return False
        return True


def run(node_class, argv=None) -> None:
    """Construct, wait for peers, start, pump until finished or until SIGINT/SIGTERM."""
    node = None
    stopped = False

    def stop():
        nonlocal stopped
        stopped = True
        if node is not None:
            node.stopping = True

    with stop_on_signals(stop, ignore_after=True):
        rclpy.init(args=sys.argv if argv is None else argv, signal_handler_options=SignalHandlerOptions.NO)
        try:
            try:
                node = node_class()
                node.refuse_unknown_overrides()
            except ConfigError as error:
                refuse(node_class.NODE_NAME, error)
            load_kernels((node_class.ROLE,))   # its own, before the peers can match: no compile stall in the loop
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            while not stopped and not node.peers_matched():
                executor.spin_once(timeout_sec=0.01)
            if stopped:
                return
            node.get_logger().info("peers matched, starting")
            node.start()
            # Lockstep messages go through the lean pump; services and timers (parameters) through
            # the executor every SERVICE_PERIOD, right after the node's clock is set to the last
            # /clock its reader holds (the only code that reads it), as the composed container
            # does: the /clock of every tick does not wake the process.
            readers = clock_batches(node.subscriptions)
            pump = SubscriptionPump(node.context, [subscription for subscription in node.subscriptions
                                                   if subscription not in readers])
            clocks = SubscriptionPump(node.context, readers, batches=readers)
            next_service = 0.0
            while not stopped and not node.finished:
                pump.pump(timeout_sec=SERVICE_PERIOD)
                try:
                    node.poll()
                except ConfigError as error:
                    refuse(node_class.NODE_NAME, error)
                if time.monotonic() >= next_service:
                    clocks.dispatch()
                    executor.spin_once(timeout_sec=0.0)
                    next_service = time.monotonic() + SERVICE_PERIOD
            node.flush()
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
