"""The three lockstep nodes composed in one process, as a ROS 2 component container hosts them.

The nodes are the same classes as in their own processes, in one rclpy context (one DDS
participant); they still exchange every message over DDS, so any process of the domain sees the
same topics. Fast DDS delivers a sample to a reader of the same participant inside ``publish``,
so one thread runs each tick as a fixed schedule, taking one message per hop:

    plant --wire/joint_states--> bridge --dsp/measured_joint_states--> controller
          <------dsp/pwm-------- bridge <-----controller/command-------

(the two middle hops only on a DSP sample). A pass of the schedule that ends without the plant
having taken its dsp/pwm is a *miss*: the schedule then waits on the hops' wait set, and counts
it (a healthy composed run has none). Every ``OBSERVER_BATCH`` ticks the container drains the
in-process observers (recorder, run monitor), sets each node's simulated clock to the last /clock
its reader holds (``pump.latest_message``) and, every ``SERVICE_PERIOD`` of wall time, serves parameters
and services. At the end, finished or stopped, every node waits (together, at most FINAL_ACK_WAIT)
until readers in other processes have acknowledged what it published, as a node in its own
process does. The lockstep callbacks take time from the message stamps; a node's clock is read
only by those services, so it is exact wherever it is read.
"""

import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from wire_core.kernels import load_kernels
from wire_core.validation import ConfigError

from . import rcl_take
from .pump import SubscriptionPump, clock_batches
from .runtime import FINAL_ACK_WAIT, SERVICE_PERIOD

OBSERVER_BATCH = 100   # ticks between two drains of the observers (20 ms simulated)
START_POLL = 0.005    # s of wall time between two looks at the peers before the start


class LockstepSchedule:
    """One tick per pass: take one message on each hop in order (serialized, ``rcl_take``) and dispatch it."""

    def __init__(self, context, hops, end_hop):
        self.hops = [(subscription.handle.pointer, subscription.callback) for subscription in hops]
        self.end = hops.index(end_hop)
        self.wait_set = _rclpy.WaitSet(len(hops), 0, 0, 0, 0, 0, context.handle)
        self.handles = [subscription.handle for subscription in hops]
        self.misses = 0

    def run_pass(self, timeout_sec: float) -> bool:
        """One tick. On a miss, wait up to ``timeout_sec`` for any hop's message and return False."""
        end = self.end
        ended = False
        take = rcl_take.take
        for index, (pointer, callback) in enumerate(self.hops):
            taken = take(pointer)
            if taken is not None:
                callback(taken)
                ended = ended or index == end
        if ended:
            return True
        self.misses += 1
        self.wait_set.clear_entities()
        for handle in self.handles:
            self.wait_set.add_subscription(handle)
        self.wait_set.wait(round(timeout_sec * 1e9))
        return False


class Container:
    """Hosts plant, bridge and controller, and in-process observers, in one context."""

    def __init__(self, node_classes: dict, observers=()):
        """``node_classes``: {"plant": cls, "bridge": cls, "controller": cls}, each built with the
        context's parameters (a refusal raises ConfigError "<node>: <reason>"); ``observers``:
        nodes with ``drain()`` (take what is pending) that the lockstep nodes wait for."""
        self.nodes = {}
        try:
            for role, node_class in node_classes.items():
                try:
                    node = node_class()
                    self.nodes[role] = node
                    node.refuse_unknown_overrides()
                except ConfigError as error:
                    raise ConfigError(f"{node_class.NODE_NAME}: {error}") from None
        except ConfigError:
            self.destroy()
            raise
        self.observers = list(observers)
        self.schedule = None
        self.stop_requested = False

    @property
    def plant(self):
        return self.nodes["plant"]

    def stop(self) -> None:
        """End the run at the next batch boundary, or at once while it waits for a message (a
        signal handler may call it: it only sets flags)."""
        self.stop_requested = True
        for node in self.nodes.values():
            node.stopping = True

    def run(self, on_batch=None) -> None:
        """Start each node once its peers match, then tick until the plant finishes, ``stop`` or
        rclpy shuts down. ``on_batch()`` runs after every drain (progress, dashboard, limits)."""
        if self.stopping():   # stopped before the start: not even the kernels
            return
        load_kernels()
        executor = SingleThreadedExecutor(context=self.plant.context)
        for node in [*self.nodes.values(), *self.observers]:
            executor.add_node(node)
        waiting = dict(self.nodes)
        while waiting and not self.stopping():
            for role, node in list(waiting.items()):
                if node.peers_matched():
                    node.start()
                    del waiting[role]
            if waiting:
                executor.spin_once(timeout_sec=START_POLL)
                if on_batch is not None:
                    on_batch()
        if waiting:
            return
        self.plant.get_logger().info(f"peers matched, {', '.join(self.nodes)} started")
        bridge, controller, plant = self.nodes["bridge"], self.nodes["controller"], self.nodes["plant"]
        readers = clock_batches([subscription for node in self.nodes.values() for subscription in node.subscriptions])
        clocks = SubscriptionPump(plant.context, readers, batches=readers)
        self.schedule = schedule = LockstepSchedule(
            plant.context, [bridge.state_subscription, controller.measurement_subscription,
                            bridge.command_subscription, plant.pwm_subscription], plant.pwm_subscription)
        nodes = list(self.nodes.values())
        next_service = 0.0
        countdown = OBSERVER_BATCH
        while not plant.finished:
            if not schedule.run_pass(SERVICE_PERIOD):
                for node in nodes:
                    node.poll()
                if self.stopping():
                    break
            countdown -= 1
            if countdown:
                continue
            countdown = OBSERVER_BATCH
            self.drain(on_batch)
            clocks.dispatch()
            now = time.monotonic()
            if now >= next_service:
                for node in nodes:
                    node.poll()
                executor.spin_once(timeout_sec=0.0)
                next_service = now + SERVICE_PERIOD
            if self.stopping():
                break
        deadline = time.monotonic() + FINAL_ACK_WAIT   # readers in other processes get the last messages
        for node in nodes:
            node.flush(deadline)
        self.drain(on_batch)

    def stopping(self) -> bool:
        return self.stop_requested or not rclpy.ok(context=self.plant.context)

    def drain(self, on_batch=None) -> None:
        for observer in self.observers:
            observer.drain()
        if on_batch is not None:
            on_batch()

    def destroy(self) -> None:
        for node in self.nodes.values():
            node.destroy_node()
        self.nodes.clear()
