"""What the depth-plane model's constructors and helpers must guarantee (auv_plant_sim.model).

Families: defaults (inertia, name and unit scale of a PlantModel; scaled() without factors is
the identity), dynamics (f without a disturbance is A x + B u; the pitch transfer function
follows the scale factors), constructors (names and inertia pass through; each coefficient and
entry validated, boundaries included), discretization (any number of inputs; a non-finite dt
refused), immutability.
"""

import dataclasses
import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.linalg import expm

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import (
    discretize_zoh,
    model_from_coefficients,
    model_from_matrices,
    model_from_preset,
    PlantModel,
    PRESETS,
)

BASE = dict(a_q=-0.8, a_theta=-0.7, b_delta=-0.4, a_z=-3.0)


# --- defaults --------------------------------------------------------------------------------

def test_plant_model_defaults():
    """A PlantModel has inertia 8.33 kg m^2 (Table 1's Iyy - M_qdot), name 'custom' and unit
    scale factors unless given."""
    m = PlantModel(**BASE)
    assert (m.inertia, m.name, m.scale) == (8.33, 'custom', (1.0, 1.0, 1.0, 1.0))
    assert m.coefficients == (-0.8, -0.7, -0.4, -3.0)


def test_scaled_without_factors_is_the_identity():
    """scaled() with no factor keeps every coefficient; each keyword scales its own one."""
    m = model_from_preset('table1')
    assert m.scaled().coefficients == m.coefficients
    s = m.scaled(u=2.0)
    assert s.coefficients == m.coefficients[:3] + (2.0 * m.coefficients[3],)
    s = m.scaled(m_theta=0.5)
    assert s.coefficients[1] == 0.5 * m.coefficients[1]
    assert s.coefficients[::2] == m.coefficients[::2] and s.coefficients[3] == m.coefficients[3]


# --- dynamics --------------------------------------------------------------------------------

def test_f_without_disturbance_is_a_x_plus_b_u():
    """f(t, x, u) with no disturbance argument is A x + B[:, 0] u; the disturbance columns act
    only when given (moment / inertia on q_dot, heave on z_dot)."""
    m = PlantModel(**BASE, inertia=2.0)
    a, b = m.matrices()
    x = np.array([0.1, 5.0, -0.2])
    assert_allclose(m.f(0.0, x, 0.3), a @ x + b[:, 0] * 0.3, rtol=1e-15)
    assert_allclose(m.f(0.0, x, 0.3, (4.0, 0.5)) - m.f(0.0, x, 0.3), [2.0, 0.5, 0.0],
                    rtol=1e-15)


def test_pitch_tf_follows_the_scale_factors():
    """theta / delta_s = b_delta / (s^2 - a_q s - a_theta) with the scaled coefficients."""
    m = PlantModel(**BASE).scaled(m_q=2.0, m_theta=3.0, m_delta_s=0.5)
    num, den = m.pitch_tf()
    assert_allclose(num, [-0.2], rtol=1e-15)
    assert_allclose(den, [1.0, 1.6, 2.1], rtol=1e-15)


# --- constructors ----------------------------------------------------------------------------

def test_coefficients_pass_name_and_inertia_through():
    """model_from_coefficients keeps the name and computes inertia = Iyy - M_qdot."""
    m = model_from_coefficients(iyy=2.0, m_qdot=-1.0, m_q=-3.0, m_theta=-6.0, m_delta_s=1.5,
                                u=2.0, name='mine')
    assert (m.name, m.inertia) == ('mine', 3.0)
    assert m.coefficients == (-1.0, -2.0, 0.5, -2.0)


@pytest.mark.parametrize('kwargs,field', [
    (dict(iyy=1.0, m_qdot=1.0), '^Iyy'),            # inertia exactly 0
    (dict(u=-1.0), '^U'),
    (dict(iyy=float('nan')), '^Iyy'),
    (dict(m_qdot=float('inf')), '^M_qdot'),
    (dict(m_theta=float('nan')), '^M_theta'),
    (dict(u=float('inf')), '^U'),
])
def test_coefficient_boundaries_are_refused(kwargs, field):
    """Zero inertia, negative speed and every non-finite coefficient raise ConfigError."""
    with pytest.raises(ConfigError, match=field):
        model_from_coefficients(**kwargs)


def test_small_positive_inertia_and_speed_are_accepted():
    """Just above the boundaries the model builds (the checks are strict, not off by one)."""
    m = model_from_coefficients(iyy=0.5, m_qdot=0.0, u=0.1)
    assert m.inertia == 0.5 and m.coefficients[3] == -0.1


def test_matrices_pass_name_and_inertia_through():
    """model_from_matrices keeps the given inertia (default 8.33) and name."""
    a = [[-0.8, 0.0, -0.7], [0.0, 0.0, -3.0], [1.0, 0.0, 0.0]]
    m = model_from_matrices(a, [-0.4, 0.0, 0.0], inertia=4.0, name='mat')
    assert (m.inertia, m.name) == (4.0, 'mat')
    assert model_from_matrices(a, [-0.4, 0.0, 0.0]).inertia == 8.33
    assert m.coefficients == (-0.8, -0.7, -0.4, -3.0)


@pytest.mark.parametrize('b', [[float('nan'), 0.0, 0.0], [float('inf'), 0.0, 0.0]])
def test_matrices_refuse_a_non_finite_b(b):
    """A non-finite B entry is refused like a non-finite A entry, naming B."""
    a = [[-0.8, 0.0, -0.7], [0.0, 0.0, -3.0], [1.0, 0.0, 0.0]]
    with pytest.raises(ConfigError, match='^B: entries must be finite'):
        model_from_matrices(a, b)


@pytest.mark.parametrize('kwargs,field', [
    (dict(inertia=-1.0), '^inertia'),
    (dict(inertia=float('inf')), '^inertia'),
    (dict(a_z=float('nan')), '^a_z'),
    (dict(b_delta=float('inf')), '^b_delta'),
    (dict(a_theta=float('nan')), '^a_theta'),
    (dict(scale=(1.0, 1.0, 1.0, float('inf'))), r'^scale\[3\]'),
    (dict(scale=(-1.0, 1.0, 1.0, 1.0)), r'^scale\[0\]'),
    (dict(scale=(1.0,) * 5), '^scale'),
])
def test_every_plant_model_field_is_validated(kwargs, field):
    """PlantModel refuses non-finite coefficients, a non-positive inertia, bad scales."""
    base = dict(BASE)
    base.update(kwargs)
    with pytest.raises(ConfigError, match=field):
        PlantModel(**base)


def test_paper_eq6_pitch_rows_equal_eq8_9():
    """paper_eq6 takes its pitch rows from eq 8-9 (a_q, a_theta, b_delta) and only its depth
    row from eq 6; the inertia is Table 1's."""
    eq6, eq89 = model_from_preset('paper_eq6'), model_from_preset('paper_eq8_9')
    assert eq6.coefficients[:3] == eq89.coefficients[:3] == (-0.82, -0.69, -4.16)
    assert eq6.inertia == eq89.inertia == 8.33


def test_presets_are_returned_as_is():
    """model_from_preset returns the preset itself for every name."""
    for name, model in PRESETS.items():
        assert model_from_preset(name) is model
        assert model.name == name


# --- discretization --------------------------------------------------------------------------

def test_discretize_any_number_of_inputs():
    """discretize_zoh works for any B width: Ad = expm(A dt), Bd = int_0^dt expm(A s) ds B."""
    a = np.array([[-1.0, 0.5], [0.0, -2.0]])
    b = np.array([[1.0], [2.0]])
    ad, bd = discretize_zoh(a, b, 0.3)
    assert ad.shape == (2, 2) and bd.shape == (2, 1)
    assert_allclose(ad, expm(a * 0.3), rtol=1e-13)
    assert_allclose(bd, np.linalg.solve(a, (expm(a * 0.3) - np.eye(2)) @ b), rtol=1e-12)


@pytest.mark.parametrize('dt', [math.inf, -math.inf])
def test_discretize_refuses_an_infinite_dt(dt):
    """An infinite dt raises ConfigError naming dt."""
    a, b = model_from_preset('table1').matrices()
    with pytest.raises(ConfigError, match='^dt'):
        discretize_zoh(a, b, dt)


# --- immutability ----------------------------------------------------------------------------

def test_plant_model_is_immutable():
    """A PlantModel is frozen (presets are shared)."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        model_from_preset('table1').a_q = 0.0


def test_integer_coefficients_become_floats():
    """Coefficients given as integers are converted: the model holds floats only."""
    m = model_from_coefficients(iyy=3, m_qdot=-5, m_q=-7, m_theta=-6, m_delta_s=-3, u=3)
    assert all(isinstance(v, float) for v in m.coefficients + (m.inertia,))
