"""When has an observer of the lockstep loop seen all of a run? (no rclpy: plain bookkeeping)"""


class LockstepTally:
    """Counts the states and DSP outputs of a run and the commands its samples are owed."""

    def __init__(self):
        self.states = 0
        self.pwm_ticks = 0
        self.commands = set()          # stamps of the commands received
        self.awaiting_command = set()  # stamps of samples whose command has not arrived yet

    def state(self) -> None:
        self.states += 1

    def command(self, stamp: int) -> None:
        self.commands.add(stamp)
        self.awaiting_command.discard(stamp)

    def pwm(self, stamp: int, sampled: bool) -> None:
        self.pwm_ticks += 1
        if sampled and stamp not in self.commands:
            self.awaiting_command.add(stamp)

    def complete(self, ticks: int) -> bool:
        """Every state, every DSP output and the command of every sample of ``ticks`` ticks arrived."""
        return self.states >= ticks and self.pwm_ticks >= ticks and not self.awaiting_command
