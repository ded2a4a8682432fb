"""The lockstep pairing rule (auv_depth_control.lockstep), used by the controller node and by
replay_check: a state stamped t is answered once a setpoint stamped t or later is in.

Families: ordering (state first, setpoint first), waiting (an older setpoint does not release
a newer state), re-sends (the pending and the answered stamp are recognised), sequences.
"""

from auv_depth_control.lockstep import LockstepPairing

MS = 1_000_000   # ns


def test_state_then_its_setpoint_is_answered_once():
    """The state waits; its setpoint releases it, exactly once."""
    p = LockstepPairing()
    assert p.offer_state(20 * MS) is None
    assert p.is_pending(20 * MS) and not p.is_answered(20 * MS)
    assert p.offer_setpoint(20 * MS) == 20 * MS
    assert p.is_answered(20 * MS) and not p.is_pending(20 * MS)
    assert p.offer_setpoint(20 * MS) is None   # nothing pending any more


def test_setpoint_first_then_state_is_answered_at_once():
    """A setpoint of the same instant already in: the state is answered on arrival."""
    p = LockstepPairing()
    assert p.offer_setpoint(40 * MS) is None
    assert p.offer_state(40 * MS) == 40 * MS


def test_an_older_setpoint_does_not_release_a_newer_state():
    """Setpoint 1 ns older than the state: wait; the next setpoint releases it."""
    p = LockstepPairing()
    p.offer_setpoint(60 * MS - 1)
    assert p.offer_state(60 * MS) is None
    assert p.offer_setpoint(60 * MS) == 60 * MS


def test_a_newer_setpoint_releases_an_older_state():
    """A setpoint ahead of the state (the setpoint node ran first) answers it at once."""
    p = LockstepPairing()
    p.offer_setpoint(100 * MS)
    assert p.offer_state(80 * MS) == 80 * MS


def test_a_sequence_answers_every_stamp_in_order():
    """Alternating arrivals over 50 steps: every state answered once, in order."""
    p, answered = LockstepPairing(), []
    for k in range(50):
        t = k * 20 * MS
        for r in ((p.offer_state(t), p.offer_setpoint(t)) if k % 2 else
                  (p.offer_setpoint(t), p.offer_state(t))):
            if r is not None:
                answered.append(r)
    assert answered == [k * 20 * MS for k in range(50)]


def test_restart_forgets_the_old_time_base():
    """After time goes back, an old setpoint stamp no longer releases the new states; one of
    exactly the new instant is kept."""
    p = LockstepPairing()
    p.offer_setpoint(500 * MS)
    p.offer_state(500 * MS)
    p.restart(0)
    assert p.offer_state(0) is None            # the 500 ms setpoint is forgotten
    assert p.offer_setpoint(0) == 0
    p.offer_setpoint(20 * MS)
    p.restart(20 * MS)                         # a setpoint of the new instant is kept
    assert p.offer_state(20 * MS) == 20 * MS
