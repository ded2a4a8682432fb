"""What the lead compensator's state and configuration must do (auv_depth_control.lead).

Families: state (``output`` is the last output after every call, not only after a reset; a
reset then a run equals a compensator that saw the same input for ever), configuration (the
documented defaults; a configuration is immutable).
"""

import dataclasses

from numpy.testing import assert_allclose
import pytest

from auv_depth_control.lead import LeadCompensator, LeadConfig

# --- state -----------------------------------------------------------------------------------

def test_output_is_the_last_output_after_every_call():
    """``output`` reports the value the last call returned."""
    lead = LeadCompensator(LeadConfig(2.0, 1.5, 0.2), 0.05)
    for u in (0.3, -1.0, 0.0, 2.0):
        y = lead(u)
        assert lead.output == y


def test_steady_reset_equals_a_long_run_at_that_input():
    """reset(u) gives the state of a compensator fed u for ever: the next outputs for a new
    input match a twin that really ran at u until steady."""
    cfg, dt = LeadConfig(1.5, 2.0, 0.1), 0.02
    ran = LeadCompensator(cfg, dt)
    for _ in range(5000):
        ran(0.4)
    reset = LeadCompensator(cfg, dt)
    reset.reset(0.4)
    assert_allclose([reset(-0.2) for _ in range(20)], [ran(-0.2) for _ in range(20)],
                    rtol=0, atol=1e-12)


# --- configuration ---------------------------------------------------------------------------

def test_no_defaults():
    """LeadConfig has no defaults: its values are the lead.* parameters of the schema."""
    with pytest.raises(TypeError):
        LeadConfig()


def test_configuration_is_immutable():
    """LeadConfig is frozen: a running compensator cannot see its configuration change."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        LeadConfig(1.0, 2.0, 0.1).gain = 2.0
