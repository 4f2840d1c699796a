"""LockstepTally: when an observer has seen a whole run, whatever order the topics arrive in."""

import random

from wire_graph.tally import LockstepTally


def feed(tally, ticks, order, unanswered=()):
    """Every message of ``ticks`` ticks (a sample every tick, the samples in ``unanswered`` left to
    the watchdog: no measurement, no command), delivered in ``order``(messages)."""
    messages = []
    for tick in range(ticks):
        stamp = tick * 200_000
        messages += [("clock", stamp), ("state", stamp), ("adc", stamp), ("pwm", stamp)]
        if tick not in unanswered:
            messages += [("measurement", stamp), ("command", stamp)]
    for kind, stamp in order(messages):
        if kind == "command":
            tally.command(stamp)
        elif kind == "pwm":
            tally.pwm(stamp, True)
        else:
            getattr(tally, kind)()
    return tally


def test_in_order_the_run_is_complete_and_nothing_is_kept():
    tally = feed(LockstepTally(), 1000, list)
    assert tally.complete(1000) and not tally.complete(1001)
    assert tally.commands == 1000 and not tally.awaiting_command and not tally.unmatched_commands


def test_in_any_order_complete_only_once_everything_arrived():
    rng = random.Random(3)

    def shuffled(messages):
        rng.shuffle(messages)
        return messages
    tally = LockstepTally()
    feed(tally, 500, shuffled)
    assert tally.complete(500) and not tally.awaiting_command and not tally.unmatched_commands
    missing_command = feed(LockstepTally(), 10, lambda m: [x for x in m if x != ("command", 5 * 200_000)])
    assert not missing_command.complete(10) and missing_command.awaiting_command == {5 * 200_000}


def test_samples_the_watchdog_answered_are_the_ones_awaiting_a_command():
    tally = feed(LockstepTally(), 100, list, unanswered={40, 41})
    assert tally.awaiting_command == {40 * 200_000, 41 * 200_000} and not tally.complete(100)
    assert tally.commands == 98 and tally.measurements == 98
