"""The simulation-time lockstep pairing rule, once, for the controller node and replay_check.

In lockstep the plant publishes the state stamped t_k and waits for the command stamped t_k.
The controller answers a state once the setpoint for that instant is in (a setpoint stamped
t_k or later: the setpoint node publishes one per /clock tick). A state that repeats the one
being waited for, or the one last answered, is a re-send by the plant, not a new sample.
Stamps are integer nanoseconds. Pure Python, no ROS.
"""

__all__ = ['LockstepPairing']


class LockstepPairing:
    """Pairs state stamps with setpoint stamps; ``offer_*`` return the stamp to answer now."""

    def __init__(self) -> None:
        self.pending: int | None = None        # state stamp waiting for its setpoint
        self.setpoint_stamp: int | None = None
        self.last_answered: int | None = None

    def is_answered(self, stamp: int) -> bool:
        """The plant re-sent the state just answered (the command must be sent again)."""
        return stamp == self.last_answered

    def is_pending(self, stamp: int) -> bool:
        """The plant re-sent the state that still waits for its setpoint."""
        return stamp == self.pending

    def offer_state(self, stamp: int) -> int | None:
        """An accepted new state: returns ``stamp`` if it can be answered now, else None."""
        self.pending = stamp
        return self._ready()

    def offer_setpoint(self, stamp: int) -> int | None:
        """An accepted setpoint: returns the pending state's stamp if it is now answerable."""
        self.setpoint_stamp = stamp
        return self._ready()

    def restart(self, stamp: int) -> None:
        """Time went back (a restarted simulation) to ``stamp``: forget the old time base,
        keeping a setpoint already received for exactly this instant of the new one."""
        keep = self.setpoint_stamp if self.setpoint_stamp == stamp else None
        self.pending, self.last_answered, self.setpoint_stamp = None, None, keep

    def _ready(self) -> int | None:
        if self.pending is None or self.setpoint_stamp is None:
            return None
        if self.setpoint_stamp < self.pending:
            return None   # wait for the setpoint of this instant
        stamp, self.pending, self.last_answered = self.pending, None, self.pending
        return stamp
