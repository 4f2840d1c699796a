"""When has an observer of the lockstep loop seen all of a run? (no rclpy: plain bookkeeping)"""

import numpy as np


class LockstepTally:
    """Counts the messages of a run on the six lockstep topics, and the commands its samples are owed.

    Per tick the plant publishes /clock and its state and the bridge the PWM; per sample the bridge
    publishes an ADC sample and, unless the watchdog answers it, the measurement the controller's
    command answers. Topics arrive in any order across processes: the run is complete when each
    has all it is owed."""

    def __init__(self):
        self.clocks = 0
        self.states = 0
        self.adc_samples = 0
        self.measurements = 0
        self.pwm_ticks = 0
        self.sampled_ticks = 0
        self.commands = 0
        # Kept small whatever the run's length: a command or a sample leaves its set once the
        # other arrives (only the samples the watchdog answered stay)
        self.unmatched_commands = set()  # stamps of commands whose sample's PWM has not arrived yet
        self.awaiting_command = set()    # stamps of samples whose command has not arrived yet

    def clock(self) -> None:
        self.clocks += 1

    def state(self) -> None:
        self.states += 1

    def adc(self) -> None:
        self.adc_samples += 1

    def measurement(self) -> None:
        self.measurements += 1

    def clock_batch(self, batch: list, _rows=None) -> None:
        self.clocks += len(batch)

    def adc_batch(self, batch: list, _rows=None) -> None:
        self.adc_samples += len(batch)

    def measurement_batch(self, batch: list, _rows=None) -> None:
        self.measurements += len(batch)

    def command(self, stamp: int) -> None:
        self.commands += 1
        if stamp in self.awaiting_command:
            self.awaiting_command.discard(stamp)
        else:
            self.unmatched_commands.add(stamp)

    def commands_batch(self, stamps) -> None:
        """``command`` of each of distinct stamps, in one go."""
        self.commands += len(stamps)
        new = set(stamps)
        answered = new & self.awaiting_command
        self.awaiting_command -= answered
        self.unmatched_commands |= new - answered

    def pwm_batch(self, stamps, sampled) -> None:
        """``pwm`` of each of distinct stamps (numpy arrays), in one go."""
        self.pwm_ticks += len(stamps)
        sampled_stamps = set(stamps[sampled].tolist())
        self.sampled_ticks += len(sampled_stamps)
        matched = sampled_stamps & self.unmatched_commands
        self.unmatched_commands -= matched
        self.awaiting_command |= sampled_stamps - matched

    def pwm(self, stamp: int, sampled: bool) -> None:
        self.pwm_ticks += 1
        self.sampled_ticks += sampled
        if sampled:
            if stamp in self.unmatched_commands:
                self.unmatched_commands.discard(stamp)
            else:
                self.awaiting_command.add(stamp)

    def complete(self, ticks: int) -> bool:
        """Every message of ``ticks`` ticks arrived: /clock, states, PWM, the ADC sample of every
        sampled tick, the measurement of every command, and the command of every sample."""
        return (self.clocks >= ticks and self.states >= ticks and self.pwm_ticks >= ticks
                and self.adc_samples >= self.sampled_ticks and self.measurements >= self.commands
                and not self.awaiting_command)


class StampGuard:
    """Tells a lockstep message of this run from another graph's on the same domain (no rclpy).

    In one lockstep run the plant's /clock and state and the bridge's PWM carry every tick in
    order (stamps 0, tick, 2 tick, ...), and the samples' topics (ADC, measurement, command)
    strictly increasing stamps on whole ticks. A message that breaks its topic's rule is another
    graph's (or a replay's): ``accept`` returns False for it and records ``foreign``, the first
    such message in words (the run then stops); this run's own messages are still accepted until
    it has, so that what was kept stays tick-complete."""

    def __init__(self, every_tick: set, tick_ns: int):
        self.every_tick, self.tick_ns = set(every_tick), int(tick_ns)
        self.last = {}            # topic -> last accepted stamp (ns)
        self.foreign = None       # the first refused message, in words
        self.refused = 0          # messages refused

    def accept_all(self, topic: str, stamps: np.ndarray) -> bool:
        """``accept`` of every stamp (int64, in arrival order) when each one follows its topic's rule:
        True, and they are accepted; False (nothing recorded) when one does not, and each has to be
        put to ``accept`` in turn."""
        if self.foreign is not None or not len(stamps):
            return False
        last = self.last.get(topic)
        steps = np.diff(stamps)
        if topic in self.every_tick:
            good = stamps[0] == (0 if last is None else last + self.tick_ns) and bool(np.all(steps == self.tick_ns))
        else:
            good = ((last is None or stamps[0] > last) and bool(np.all(steps > 0))
                    and bool(np.all(stamps % self.tick_ns == 0)))
        if good:
            self.last[topic] = int(stamps[-1])
        return good

    def accept(self, topic: str, stamp: int) -> bool:
        last = self.last.get(topic)
        if topic in self.every_tick:
            expected = 0 if last is None else last + self.tick_ns
            good = stamp == expected
        else:
            expected = None
            good = stamp % self.tick_ns == 0 and (last is None or stamp > last)
        if good:
            self.last[topic] = stamp
            return True
        if self.foreign is None:
            where = (f"where this run is at {expected * 1e-9:.4f} s" if expected is not None
                     else f"after this run's {last * 1e-9:.4f} s" if last is not None else "off this run's ticks")
            self.foreign = (f"{topic} carried a message stamped {stamp * 1e-9:.4f} s {where}: another graph "
                            "publishes on this ROS_DOMAIN_ID")
        self.refused += 1
        return False
