"""Tests of the depth-plane model (auv_depth_control.model).

Families: presets (the three descriptions of the paper's plant), matrices (structural
validation of model_from_matrices), discretization (ZOH against an ODE solver), scaling
(robustness factors hit the right coefficients), signs (a positive stern plane dives).
"""

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import ss2tf

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import (
    discretize_zoh,
    model_from_coefficients,
    model_from_matrices,
    model_from_preset,
    PlantModel,
    PRESETS,
)

# Table 1 of the paper: Iyy, M_qdot, M_q, M_theta, M_delta_s, and the forward speed U.
TABLE1 = dict(iyy=3.45, m_qdot=-4.88, m_q=-6.87, m_theta=-5.77, m_delta_s=-3.46, u=3.0)
# Half a unit of the last printed digit of -0.415/(s^2 + 0.825 s + 0.693).
PRINTED_3_DIGITS = 5e-4


# --- presets ---------------------------------------------------------------------------------

def test_table1_pitch_tf_matches_printed_digits():
    """table1 gives theta/delta_s = -0.415/(s^2 + 0.825 s + 0.693) to the printed digits."""
    num, den = model_from_preset('table1').pitch_tf()
    assert_allclose(num, [-0.415], atol=PRINTED_3_DIGITS, rtol=0)
    assert_allclose(den, [1.0, 0.825, 0.693], atol=PRINTED_3_DIGITS, rtol=0)


def test_table1_is_built_from_the_table_coefficients():
    """table1 equals the model computed by hand from Table 1 (M / (Iyy - M_qdot), a_z = -U)."""
    m = model_from_preset('table1')
    inertia = TABLE1['iyy'] - TABLE1['m_qdot']
    assert_allclose(m.coefficients,
                    (TABLE1['m_q'] / inertia, TABLE1['m_theta'] / inertia,
                     TABLE1['m_delta_s'] / inertia, -TABLE1['u']), rtol=1e-15)
    assert_allclose(m.inertia, 8.33, rtol=1e-15)
    assert model_from_coefficients(**TABLE1).coefficients == m.coefficients


def test_paper_eq8_9_pitch_tf():
    """paper_eq8_9 gives theta/delta_s = -4.16/(s^2 + 0.82 s + 0.69) exactly."""
    num, den = model_from_preset('paper_eq8_9').pitch_tf()
    assert_allclose(num, [-4.16], rtol=1e-15)
    assert_allclose(den, [1.0, 0.82, 0.69], rtol=1e-15)


def test_paper_eq6_depth_row():
    """paper_eq6 keeps the printed depth row z_dot = -1.54 theta."""
    a, _ = model_from_preset('paper_eq6').matrices()
    assert_allclose(a[1], [0.0, 0.0, -1.54], rtol=1e-15)


@pytest.mark.parametrize('preset,speed', [('table1', 3.0), ('paper_eq8_9', 3.0),
                                          ('paper_eq6', 1.54)])
def test_depth_tf_is_pitch_tf_times_minus_u_over_s(preset, speed):
    """From the state-space matrices, z/delta_s = (theta/delta_s) * (-U/s) for each preset."""
    m = model_from_preset(preset)
    a, b = m.matrices()
    c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])   # outputs z, theta
    num, den = ss2tf(a, b[:, :1], c, np.zeros((2, 1)))
    pnum, pden = m.pitch_tf()
    # den = s * (pitch denominator); z row = -U b_delta; theta row = b_delta s (padded to 4).
    b_delta = pnum[0]
    assert_allclose(den, np.polymul([1.0, 0.0], pden), atol=1e-12, rtol=0)
    assert_allclose(num[0], [0.0, 0.0, 0.0, -speed * b_delta], atol=1e-12, rtol=0)
    assert_allclose(num[1], [0.0, 0.0, b_delta, 0.0], atol=1e-12, rtol=0)


def test_unknown_preset_is_refused():
    """An unknown preset name raises ConfigError (a ValueError) naming the parameter."""
    with pytest.raises(ConfigError, match='plant.preset'):
        model_from_preset('nope')
    assert issubclass(ConfigError, ValueError)


@pytest.mark.parametrize('kwargs,field', [
    (dict(iyy=1.0, m_qdot=2.0), 'Iyy'),
    (dict(u=0.0), 'U'),
    (dict(m_q=float('nan')), 'M_q'),
    (dict(m_delta_s=float('inf')), 'M_delta_s'),
])
def test_bad_coefficients_are_refused(kwargs, field):
    """Non-physical or non-finite coefficients raise ConfigError naming the coefficient."""
    with pytest.raises(ConfigError, match=f'^{field}'):
        model_from_coefficients(**kwargs)


@pytest.mark.parametrize('kwargs,field', [
    (dict(inertia=0.0), 'inertia'),
    (dict(a_q=float('nan')), 'a_q'),
    (dict(scale=(1.0, 1.0, 1.0)), 'scale'),
    (dict(scale=(1.0, 0.0, 1.0, 1.0)), r'scale\[1\]'),
])
def test_bad_plant_model_is_refused(kwargs, field):
    """PlantModel validates itself: bad inertia, coefficients or scale factors are refused."""
    base = dict(a_q=-0.8, a_theta=-0.7, b_delta=-0.4, a_z=-3.0)
    base.update(kwargs)
    with pytest.raises(ConfigError, match=f'^{field}'):
        PlantModel(**base)


# --- matrices --------------------------------------------------------------------------------

A_TABLE1 = [[-0.825, 0.0, -0.693], [0.0, 0.0, -3.0], [1.0, 0.0, 0.0]]
B_TABLE1 = [-0.415, 0.0, 0.0]
NON_STRUCTURAL = [(i, j) for i in range(3) for j in range(3)
                  if (i, j) not in {(0, 0), (0, 2), (1, 2), (2, 0)}]


def test_matrices_round_trip():
    """A structural A, B gives a model whose matrices() return them unchanged."""
    m = model_from_matrices(A_TABLE1, B_TABLE1)
    a, b = m.matrices()
    assert_allclose(a, A_TABLE1, rtol=0, atol=0)
    assert_allclose(b[:, 0], B_TABLE1, rtol=0, atol=0)


@pytest.mark.parametrize('i,j', NON_STRUCTURAL)
def test_matrices_refuse_non_structural_entry(i, j):
    """A non-zero entry the depth-plane form cannot hold raises ConfigError naming it."""
    a = np.array(A_TABLE1)
    a[i, j] = 0.5
    with pytest.raises(ConfigError, match=rf'^A: entry \[{i}\]\[{j}\]'):
        model_from_matrices(a, B_TABLE1)


def test_matrices_require_theta_dot_equal_q():
    """A[2][0] != 1 (theta_dot = q broken) raises ConfigError naming entry [2][0]."""
    a = np.array(A_TABLE1)
    a[2, 0] = 2.0
    with pytest.raises(ConfigError, match=r'^A: entry \[2\]\[0\]'):
        model_from_matrices(a, B_TABLE1)


@pytest.mark.parametrize('a,b,field', [
    (A_TABLE1, [-0.415, 1.0, 0.0], '^B'),
    (A_TABLE1, [-0.415, 0.0, 1.0], '^B'),
    (A_TABLE1, [-0.415, 0.0], '^B'),
    (np.zeros(8), B_TABLE1, '^A'),
    ([[float('nan')] * 3] * 3, B_TABLE1, '^A'),
])
def test_matrices_refuse_bad_shapes_and_inputs(a, b, field):
    """Wrong sizes, non-finite entries and a B acting on z or theta raise ConfigError."""
    with pytest.raises(ConfigError, match=field):
        model_from_matrices(a, b)


# --- discretization --------------------------------------------------------------------------

@pytest.mark.parametrize('preset', sorted(PRESETS))
@pytest.mark.parametrize('dt', [0.01, 0.3, 2.0])
def test_zoh_matches_ode_solver(preset, dt):
    """Ad x + Bd u equals a solve_ivp integration of model.f with the inputs held (1e-8)."""
    m = model_from_preset(preset)
    a, b = m.matrices()
    ad, bd = discretize_zoh(a, b, dt)
    rng = np.random.default_rng(7)
    for _ in range(3):
        x0 = rng.normal(size=3)
        u, moment, heave = rng.normal(size=3) * (0.2, 2.0, 0.1)
        sol = solve_ivp(m.f, (0.0, dt), x0, args=(u, (moment, heave)), method='DOP853',
                        rtol=1e-12, atol=1e-14)
        assert sol.success
        assert_allclose(ad @ x0 + bd @ [u, moment, heave], sol.y[:, -1], atol=1e-8, rtol=0)


def test_zoh_refuses_bad_dt():
    """dt <= 0 or non-finite raises ConfigError naming dt."""
    a, b = model_from_preset('table1').matrices()
    for dt in (0.0, -0.1, float('nan')):
        with pytest.raises(ConfigError, match='^dt'):
            discretize_zoh(a, b, dt)


# --- scaling ---------------------------------------------------------------------------------

@pytest.mark.parametrize('factor_index', range(4))
def test_each_scale_factor_multiplies_its_coefficient_only(factor_index):
    """scaled(m_q, m_theta, m_delta_s, u) multiplies a_q, a_theta, b_delta, a_z respectively."""
    m = model_from_preset('table1')
    factors = [1.0] * 4
    factors[factor_index] = 1.3
    s = m.scaled(*factors)
    expected = list(m.coefficients)
    expected[factor_index] *= 1.3
    assert_allclose(s.coefficients, expected, rtol=1e-15)
    a, b = s.matrices()
    assert_allclose([a[0, 0], a[0, 2], b[0, 0], a[1, 2]], expected, rtol=1e-15)
    # The scaled copy is a copy: the preset itself is untouched.
    assert m.scale == (1.0, 1.0, 1.0, 1.0)


def test_scaling_does_not_touch_the_disturbance_inputs():
    """Scale factors change neither the moment input 1/inertia nor the heave input."""
    m = model_from_preset('table1')
    _, b0 = m.matrices()
    _, b1 = m.scaled(0.7, 1.3, 0.7, 1.3).matrices()
    assert_allclose(b1[:, 1:], b0[:, 1:], rtol=0, atol=0)
