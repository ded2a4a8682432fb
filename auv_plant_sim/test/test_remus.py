"""Tests of the nonlinear REMUS 100 depth-plane plant (auv_plant_sim.remus).

Families:
- coefficients: Prestero's (2001) published values are what the model uses (a table).
- linearization: the finite-difference Jacobian equals the one written by hand from the
  coefficients; the comparison with the paper's ``table1`` at the matching speed, with the
  stated agreement and the reasons for each disagreement.
- steady state: trim pitch for a pitch-moment and a buoyancy offset from the steady equations
  equals the simulated open-loop steady state (at a speed where the open loop is stable); the
  depth-keeping trim equals the steady state of the closed loop with the project's controller.
- energy: with no forward speed and no input, kinetic (+ restoring potential) energy decays.
- surface, stall, integration (RK4 step against the fastest eigenvalue, 4th-order
  convergence), determinism, speed profile, interface (same actuator as DepthPlanePlant).
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import model_from_preset
from auv_plant_sim.remus import (
    derivatives,
    effective_fin_angle,
    kinetic_energy,
    linearize,
    open_loop_steady_state,
    plant_for,
    PRESTERO_2001,
    RemusMeasurement,
    RemusModel,
    RemusPlant,
    trim,
)
from auv_plant_sim.simulator import (
    ActuatorConfig,
    DepthPlanePlant,
    DisturbanceConfig,
    Measurement,
    NoiseConfig,
)

# --- coefficients ----------------------------------------------------------------------------

# Prestero (2001): name, value, unit, where. The same values appear in public transcriptions
# of his tables (e.g. the remus.m simulator of the thesis, appendix; see docs/remus100.md).
PUBLISHED = [
    ('m', 30.51, 'kg', 'mass, ch. 4'),
    ('W', 299.0, 'N', 'measured weight, ch. 4'),
    ('Iyy', 3.45, 'kg m^2', 'ch. 4'),
    ('z_G', 0.0196, 'm', 'table A.4, CG w.r.t. CB'),
    ('x_G', 0.0, 'm', 'table A.4'),
    ('Z_wdot', -35.5, 'kg', 'table C.5'),
    ('Z_qdot', -1.93, 'kg m/rad', 'table C.5'),
    ('M_wdot', -1.93, 'kg m', 'table C.5'),
    ('M_qdot', -4.88, 'kg m^2/rad', 'table C.5'),
    ('Z_ww', -131.0, 'kg/m', 'table C.2 (Z_w|w|)'),
    ('Z_qq', -0.632, 'kg m/rad^2', 'table C.2 (Z_q|q|)'),
    ('M_ww', 3.18, 'kg', 'table C.2 (M_w|w|)'),
    ('M_qq', -188.0, 'kg m^2/rad^2', 'table C.2 (M_q|q|)'),
    ('Z_uw', -28.6, 'kg/m', 'table B.1, body + fin lift'),
    ('Z_uq', -5.22, 'kg/rad', 'table B.1 = Z_uqa 0.93 + Z_uqf -6.15'),
    ('M_uw', 24.0, 'kg', 'table B.1 = M_uwa 34.6 + M_uwb -4.47 + M_uwf -6.15'),
    ('M_uq', -2.00, 'kg m/rad', 'table B.1 = M_uqa 1.93 + M_uqf -3.93'),
    ('Z_uuds', -9.64, 'kg/(m rad)', 'table C.10'),
    ('M_uuds', -6.15, 'kg/rad', 'table C.10'),
    ('X_uu', -1.62, 'kg/m', 'table C.1 (axial drag)'),
    ('X_udot', -0.930, 'kg', 'table C.5'),
]


@pytest.mark.parametrize('name,value,unit,where', PUBLISHED)
def test_published_coefficient(name, value, unit, where):
    """Each coefficient the model uses equals Prestero's published value (to the digit)."""
    assert getattr(PRESTERO_2001, name) == value


def test_combined_coefficients_are_the_sums_of_their_parts():
    """The combined lift/Munk terms equal the sums of Prestero's component tables (3 digits)."""
    assert PRESTERO_2001.Z_uq == pytest.approx(0.93 - 6.15, abs=5e-3)
    assert PRESTERO_2001.M_uw == pytest.approx(34.6 - 4.47 - 6.15, abs=5e-2)
    assert PRESTERO_2001.M_uq == pytest.approx(1.93 - 3.93, abs=5e-3)
    # Munk moment = -(Z_wdot - X_udot) (Prestero's M_uwa).
    c = PRESTERO_2001
    assert -(c.Z_wdot - c.X_udot) == pytest.approx(34.6, abs=5e-2)


# --- linearization ---------------------------------------------------------------------------

def hand_jacobian(speed, c=PRESTERO_2001):
    """A (states w, q, z, theta) and B written from the equations at the origin, x_G = 0."""
    u = speed
    mm = c.mass_matrix()
    dz = np.array([c.Z_uw * u, (c.Z_uq + c.m) * u, 0.0, 0.0])
    dm = np.array([c.M_uw * u, c.M_uq * u, 0.0, -c.z_G * c.W])
    acc = np.linalg.solve(mm, np.vstack([dz, dm]))
    a = np.vstack([acc, [1.0, 0.0, 0.0, -u], [0.0, 1.0, 0.0, 0.0]])
    bacc = np.linalg.solve(mm, [c.Z_uuds * u * u, c.M_uuds * u * u])
    b = np.array([bacc[0], bacc[1], 0.0, 0.0]).reshape(4, 1)
    return a, b


@pytest.mark.parametrize('speed', [1.0, 1.5, 2.0, 2.5, 3.0])
def test_finite_difference_jacobian_matches_hand_derivation(speed):
    """The numerical linearization equals the hand Jacobian (1e-7: central differences)."""
    lin = linearize(RemusModel(), speed)
    a, b = hand_jacobian(speed)
    assert_allclose(lin.a4, a, atol=1e-7, rtol=1e-7)
    assert_allclose(lin.b4, b, atol=1e-7, rtol=1e-7)


def test_pitch_only_form_against_table1_at_its_speed():
    """REMUS with w frozen (Table 1's structure) at table1's U = 3 m/s against table1.

    - M_theta (hydrostatic -z_G W = -5.86 N m vs -5.77): within 2 %: speed-independent.
    - M_q (M_uq U = -6.00 vs -6.87 N m s): within 15 % (table1 would need U = 3.4 m/s).
    - M_delta_s (M_uuds U^2 = -55.4 vs -3.46 N m/rad): 16 times larger; Table 1's value is
      M_uuds U^2 at U = 0.75 m/s, so Table 1 mixes speeds (or another fin scaling).
    - z/theta = -U/s: identical by construction (U = 3).
    """
    t1 = model_from_preset('table1')
    po = linearize(RemusModel(), 3.0).pitch_only
    a_q, a_t, b_d, a_z = po.coefficients
    t_q, t_t, t_b, t_z = t1.coefficients
    assert po.inertia == pytest.approx(t1.inertia, rel=1e-12)
    assert abs(a_t / t_t - 1.0) < 0.02
    assert abs(a_q / t_q - 1.0) < 0.15
    assert b_d / t_b == pytest.approx(6.15 * 9.0 / 3.46, rel=1e-9)
    assert a_z == t_z == -3.0
    # The speeds at which each of Table 1's speed-dependent coefficients is reproduced.
    assert 6.87 / 2.00 == pytest.approx(3.435)
    assert math.sqrt(3.46 / 6.15) == pytest.approx(0.750, abs=1e-3)


# Pitch mode of the linearized models: (speed, natural frequency rad/s, damping ratio,
# static gain theta/delta_s rad/rad); full = with heave, w=0 = Table 1's structure.
TABLE1_MODE = (0.8323, 0.4955, -0.5997)
FULL_MODES = {1.0: (0.4906, -0.4308, -2.430), 1.5: (0.4664, -0.8987, -5.467),
              2.0: (0.4589, -1.3191, -9.719), 2.5: (0.4556, -1.7192, -15.19),
              3.0: (0.4538, -2.1090, -21.87)}


def _mode(model):
    ev = np.roots(model.pitch_tf()[1])
    wn = abs(ev[0])
    return wn, -ev[0].real / wn, model.pitch_tf()[0][0] / model.pitch_tf()[1][2]


def test_table1_mode_numbers():
    """table1: theta/delta_s has wn 0.832 rad/s, zeta 0.496, static gain -0.600."""
    assert_allclose(_mode(model_from_preset('table1')), TABLE1_MODE, atol=1e-4)


@pytest.mark.parametrize('speed', sorted(FULL_MODES))
def test_heave_coupled_linearization_is_unstable_at_speed(speed):
    """With heave, the pitch pair is unstable from about 0.6 m/s up (damping < 0).

    Why: the Munk moment M_uw U w (M_uw = +24 kg, the destabilizing added-mass term, only
    partly offset by body and fin lift) and the kinematic q -> w coupling (Z_uq + m) U give a
    positive feedback loop w -> q -> w whose gain grows like U^2 while the hydrostatic
    restoring z_G W does not grow: Table 1 has neither w nor M_w, and is stable.
    """
    lin = linearize(RemusModel(), speed)
    wn, zeta = lin.pitch_mode()
    exp = FULL_MODES[speed]
    assert_allclose((wn, zeta, lin.pitch_static_gain()), exp, rtol=2e-3)
    assert max(lin.eigenvalues.real) > 0.0
    # The vertical-plane stability index (Z_w M_q - M_w (Z_q + m U)) is negative.
    c, u = PRESTERO_2001, speed
    assert c.Z_uw * u * c.M_uq * u - c.M_uw * u * (c.Z_uq + c.m) * u < 0.0


def test_open_loop_is_stable_at_low_speed():
    """Below about 0.58 m/s hydrostatic restoring wins: all non-integrator modes are stable."""
    for speed in (0.2, 0.4, 0.5):
        ev = linearize(RemusModel(), speed).eigenvalues
        assert max(e.real for e in ev if abs(e) > 1e-9) < 0.0
    assert max(linearize(RemusModel(), 0.6).eigenvalues.real) > 0.0


def test_depth_row_and_heave_contribution():
    """z_dot = -U theta + w at the origin: z/theta = -U/s holds only with w = 0."""
    for speed in (1.0, 2.5):
        lin = linearize(RemusModel(), speed)
        assert lin.depth_rate_per_pitch() == pytest.approx(-speed, rel=1e-9)
        assert lin.a4[2, 0] == pytest.approx(1.0, rel=1e-9)
        # Residualized heave changes the depth-per-pitch gain (w follows theta statically).
        assert lin.reduced.a_z != pytest.approx(-speed, rel=1e-3)


# --- steady state ----------------------------------------------------------------------------

def settle_time(model, speed, w, theta):
    """25 time constants of the slowest (w, q, theta) mode at the steady state (s)."""
    y0 = np.array((speed, w, 0.0, 50.0, theta))
    jac = np.zeros((5, 5))
    for j in range(5):
        e = np.zeros(5)
        e[j] = 1e-6
        jac[:, j] = (np.array(derivatives(model, speed, y0 + e, 0.0))
                     - np.array(derivatives(model, speed, y0 - e, 0.0))) / 2e-6
    ev = np.linalg.eigvals(jac[np.ix_([1, 2, 4], [1, 2, 4])])
    assert ev.real.max() < 0.0, 'the open loop must be stable here'
    return 25.0 / -ev.real.max()


def run_open_loop(model, seconds, dt=0.1):
    plant = RemusPlant(model, dt, x0=(0.0, 200.0, 0.0), max_step=0.05)
    for _ in range(int(round(seconds / dt))):
        plant.step(0.0)
    assert plant.state[1] > 0.0  # never reached the surface
    return plant


def test_trim_pitch_for_a_pitch_moment_offset():
    """A 1 N m nose-up moment at 0.3 m/s: theta = asin(M / (z_G W)) analytic vs simulated
    (w = 0: no vertical force; 25 time constants of the slowest mode)."""
    model = RemusModel(speed=0.3, pitch_trim_moment=1.0)
    expected = math.asin(1.0 / (0.0196 * 299.0))
    w, theta = open_loop_steady_state(model, 0.3)
    assert theta == pytest.approx(expected, abs=1e-12)
    assert w == 0.0
    plant = run_open_loop(model, settle_time(model, 0.3, w, theta))
    _, w_sim, q, _, theta_sim = plant.full_state
    assert theta_sim == pytest.approx(expected, abs=1e-6)
    assert abs(w_sim) < 1e-6 and abs(q) < 1e-6


def test_trim_pitch_for_a_buoyancy_offset():
    """A 1 N buoyancy excess at 0.3 m/s: steady (w, theta) from the steady equations (a
    closed-form quadratic for w and a scalar root for theta, independent of the integrator)
    vs the simulated open-loop steady state: the vehicle rises nose-down (the Munk moment of
    the upward w pitches it down against z_G W)."""
    model = RemusModel(speed=0.3, buoyancy_offset=1.0)
    w, theta = open_loop_steady_state(model, 0.3)
    assert w < 0.0 and theta < 0.0
    plant = run_open_loop(model, settle_time(model, 0.3, w, theta))
    _, w_sim, q, _, theta_sim = plant.full_state
    assert w_sim == pytest.approx(w, abs=1e-6)
    assert theta_sim == pytest.approx(theta, abs=1e-6)
    assert abs(q) < 1e-6
    # The general trim solver (delta_s = 0) agrees with the closed-form route.
    (w2, _, _, t2), d2 = trim(model, 0.3, depth_keeping=False)
    assert (w2, t2, d2) == pytest.approx((w, theta, 0.0), abs=1e-10)


def test_depth_keeping_trim_is_the_closed_loop_steady_state():
    """With 3 N of excess buoyancy at 1.5 m/s the project's dual-loop PID (integral action
    in both loops) settles at the depth-keeping trim computed by ``trim``: delta_s, theta, w.

    (The paper's Z-N gains; its fuzzy_lead mode has no integral action: it holds 14 cm shallow and
    oscillates slowly instead; that is a controller finding, not a plant property.)"""
    from auv_depth_control.dual_loop import DualLoopController
    from auv_depth_control.parameters.controller import paper_controller_config
    model = RemusModel(speed=1.5, buoyancy_offset=3.0)
    (w_t, _, _, theta_t), d_t = trim(model, 1.5)
    dt = 0.02
    plant = RemusPlant(model, dt, x0=(0.0, 10.0, 0.0))
    ctrl = DualLoopController(paper_controller_config(mode='pid'), dt)
    for _ in range(int(150.0 / dt)):
        m = plant.measure()
        plant.step(ctrl.update(10.0, m.depth, m.pitch, 0.0))
    u, w, q, z, theta = plant.full_state
    assert z == pytest.approx(10.0, abs=1e-3)
    assert plant.delta_s == pytest.approx(d_t, abs=1e-4)
    assert theta == pytest.approx(theta_t, abs=1e-4)
    assert w == pytest.approx(w_t, abs=1e-4)
    # Nose-down trim; the stern plane (delta_s < 0) pushes down (Z > 0) and its nose-up
    # moment balances the Munk moment of the upward heave w.
    assert d_t < 0.0 and theta_t < 0.0


# --- energy ----------------------------------------------------------------------------------

def test_energy_decays_without_speed_and_input():
    """At u = 0, delta_s = 0, neutral buoyancy: T + z_G W (1 - cos theta) never increases.

    The Coriolis terms (m z_G q^2 in Z, -m z_G w q in M) do no work and the cross-flow drag
    terms dissipate (|Z_qq|, |M_ww| are small against |Z_ww|, |M_qq|), so the total energy is
    a Lyapunov function. With forward speed the lift and Munk terms exchange energy with the
    surge (the propeller), and no such bound holds.
    """
    model = RemusModel(speed=0.0, speed_time_constant=0.0)
    c = model.coefficients
    rng = np.random.default_rng(7)
    for _ in range(5):
        w0, q0, th0 = rng.uniform(-0.5, 0.5), rng.uniform(-0.8, 0.8), rng.uniform(-0.4, 0.4)
        plant = RemusPlant(model, 0.01, x0=(q0, 50.0, th0))
        plant._y[1] = w0
        energies = []
        for _ in range(2000):
            _, w, q, _, th = plant.full_state
            energies.append(kinetic_energy(model, 0.0, w, q) + c.z_G * c.W * (1 - math.cos(th)))
            plant.step(0.0)
        de = np.diff(energies)
        assert de.max() <= 1e-12 * energies[0]
        assert energies[-1] < 0.5 * energies[0]


# --- surface, stall --------------------------------------------------------------------------

def test_surface_is_a_boundary():
    """A buoyant vehicle (at 0.3 m/s, where the open loop is stable) rises to the surface
    and stays there, never above it, with a non-negative depth rate at the surface."""
    model = RemusModel(speed=0.3, buoyancy_offset=20.0)
    plant = RemusPlant(model, 0.02, x0=(0.0, 3.0, 0.0))
    zs, rates = [], []
    for _ in range(3000):
        plant.step(0.0)
        zs.append(plant.state[1])
        rates.append(plant.measure().depth_rate)
    assert min(zs) >= 0.0
    assert zs[-1] == 0.0
    at_surface = np.array(zs) == 0.0
    assert at_surface.sum() > 1000
    assert min(np.array(rates)[at_surface]) >= 0.0


def test_pitching_up_hard_near_the_surface_does_not_fly_out():
    """Full nose-up stern plane from 1 m at 2 m/s: depth stays >= 0."""
    plant = RemusPlant(RemusModel(speed=2.0), 0.02, actuator=ActuatorConfig(limit=0.3),
                       x0=(0.0, 1.0, 0.0))
    for _ in range(1500):
        plant.step(-0.3)
        assert plant.state[1] >= 0.0


@pytest.mark.parametrize('delta,slope,expected', [
    (0.1, 0.5, 0.1), (-0.1, 0.5, -0.1), (0.3, 0.5, 0.3), (0.4, 0.5, 0.25),
    (-0.4, 0.5, -0.25), (0.4, 0.0, 0.3), (2.0, 0.5, 0.0)])
def test_effective_fin_angle(delta, slope, expected):
    """Linear to the stall angle (0.3 here), then lift drops with the slope (or saturates)."""
    assert effective_fin_angle(delta, 0.3, slope) == pytest.approx(expected, abs=1e-15)


def test_stall_reduces_the_fin_moment():
    """Beyond the stall angle a larger deflection gives less pitch moment, not more."""
    model = RemusModel()
    st = model.stall_angle
    y = (1.5, 0.0, 0.0, 10.0, 0.0)
    qd = [derivatives(model, 1.5, y, d)[2] for d in (0.5 * st, st, st + 0.1)]
    assert qd[0] < 0.0 and qd[1] < qd[0] and qd[2] > qd[1]
    no_stall = RemusModel(stall_angle=0.0)
    assert derivatives(no_stall, 1.5, y, st + 0.1)[2] < qd[1]


# --- integration -----------------------------------------------------------------------------

def _run(max_step, model=RemusModel(), dt=0.04, seconds=20.0):
    plant = RemusPlant(model, dt, x0=(0.0, 20.0, 0.0), max_step=max_step)
    for k in range(int(round(seconds / dt))):
        plant.step(0.08 * math.sin(0.6 * k * dt))
    return np.array(plant.full_state)


def test_rk4_at_dt_and_dt_over_4_agree():
    """The plant rate's substep h = 0.01 s and h/4 agree to 1e-7 (m, rad, m/s, rad/s) over
    20 s at 1.5 m/s: the integration error is far below the 2 cm depth noise."""
    assert np.abs(_run(0.01) - _run(0.01 / 4)).max() < 1e-7


def test_rk4_is_fourth_order_on_the_smooth_part():
    """Without the cross-flow terms (w|w|, q|q| are C1 but not C2 at 0, which lowers the
    order to about 2-3 when w or q cross zero), halving h divides the error by ~16."""
    from dataclasses import replace
    smooth = RemusModel(speed=0.4, coefficients=replace(PRESTERO_2001, Z_ww=0.0, Z_qq=0.0,
                                                        M_ww=0.0, M_qq=0.0))
    ref = _run(0.08 / 64, smooth, dt=0.08)
    e = [np.abs(_run(h, smooth, dt=0.08) - ref).max() for h in (0.08, 0.04, 0.02)]
    assert 13.0 < e[0] / e[1] < 19.0 and 13.0 < e[1] / e[2] < 19.0


def test_step_is_small_against_the_fastest_eigenvalue():
    """Along an aggressive run (|delta_s| 0.35 rad at 2.5 m/s) the local Jacobian's largest
    |eigenvalue| times the RK4 substep stays < 0.5, far inside RK4's stability region
    (2.78 on the real axis): the nonlinear pitch damping 2 |M_qq q| / (Iyy - M_qdot) is the
    fastest term."""
    model = RemusModel(speed=2.5)
    plant = RemusPlant(model, 0.02, x0=(0.0, 30.0, 0.0))
    worst = 0.0
    for k in range(1000):
        plant.step(0.35 * math.copysign(1.0, math.sin(0.8 * k * 0.02)))
        if k % 20 == 0:
            y = np.array(plant.full_state)
            jac = np.zeros((5, 5))
            for j in range(5):
                e = np.zeros(5)
                e[j] = 1e-6
                jac[:, j] = (np.array(derivatives(model, 2.5, y + e, plant.delta_s))
                             - np.array(derivatives(model, 2.5, y - e, plant.delta_s))) / 2e-6
            worst = max(worst, np.abs(np.linalg.eigvals(jac)).max())
    assert worst * plant.dt / plant.substeps < 0.5
    assert worst > 1.0  # the run is aggressive enough to matter


def test_deterministic_and_reset_reproduces():
    """Same configuration and seed: bit-identical measurements; reset replays the run."""
    noise = NoiseConfig(depth_std=0.02, seed=3)

    def run(plant):
        out = []
        for k in range(300):
            plant.step(0.05 * math.sin(0.1 * k))
            out.append(plant.measure())
        return out

    a = RemusPlant(RemusModel(), 0.02, noise=noise, x0=(0.0, 5.0, 0.0))
    b = RemusPlant(RemusModel(), 0.02, noise=noise, x0=(0.0, 5.0, 0.0))
    first = run(a)
    assert first == run(b)
    a.reset((0.0, 5.0, 0.0))
    assert run(a) == first


# --- speed -----------------------------------------------------------------------------------

def test_speed_step_follows_first_order_response():
    """1.5 -> 2.5 m/s at 10 s with tau 5 s: u(t) = 2.5 - exp(-(t - 10) / 5) (1e-8)."""
    model = RemusModel(speed=1.5, step_time=10.0, step_speed=2.5, speed_time_constant=5.0)
    plant = RemusPlant(model, 0.02, x0=(0.0, 20.0, 0.0))
    t, u = [], []
    for _ in range(1500):
        t.append(plant.step(0.0))
        u.append(plant.measure().speed)
    t, u = np.array(t), np.array(u)
    expected = np.where(t <= 10.0, 1.5, 2.5 - np.exp(-(t - 10.0) / 5.0))
    assert_allclose(u, expected, atol=1e-8)


def test_prescribed_speed_steps_exactly():
    """speed_time_constant 0: the speed is the command, stepping at the step time."""
    model = RemusModel(speed=1.0, step_time=1.0, step_speed=2.0, speed_time_constant=0.0)
    plant = RemusPlant(model, 0.1, x0=(0.0, 20.0, 0.0))
    speeds = []
    for _ in range(20):
        plant.step(0.0)
        speeds.append(plant.speed)
    assert speeds[:10] == [1.0] * 10 and speeds[10:] == [2.0] * 10


@pytest.mark.parametrize('speed', [1.0, 1.5, 2.0, 2.5])
def test_fin_authority_grows_with_speed_squared(speed):
    """The stern-plane pitch acceleration at the origin scales as u^2 (Z_uuds, M_uuds)."""
    y = (speed, 0.0, 0.0, 10.0, 0.0)
    qd = derivatives(RemusModel(), speed, y, 0.1)[2]
    ref = derivatives(RemusModel(), 1.0, (1.0, 0.0, 0.0, 10.0, 0.0), 0.1)[2]
    assert qd == pytest.approx(ref * speed ** 2, rel=1e-12)


# --- interface -------------------------------------------------------------------------------

def test_same_interface_as_depth_plane_plant():
    """Measurement type, state shape, and the actuator chain equal DepthPlanePlant's."""
    act = ActuatorConfig(limit=0.2, rate_limit=0.5, time_constant=0.3)
    lin = DepthPlanePlant(model_from_preset('table1'), 0.02, actuator=act)
    non = RemusPlant(RemusModel(), 0.02, actuator=act, x0=(0.0, 20.0, 0.0))
    rng = np.random.default_rng(1)
    for cmd in rng.uniform(-1.0, 1.0, 200):
        assert lin.step(cmd) == pytest.approx(non.step(cmd), abs=1e-12)
        assert non.delta_s == pytest.approx(lin.delta_s, abs=1e-12)
    m = non.measure()
    assert isinstance(m, Measurement) and isinstance(m, RemusMeasurement)
    assert m.speed == pytest.approx(1.5) and len(non.state) == 3
    assert non.state == (m.pitch_rate, non.full_state[3], m.pitch)
    assert isinstance(plant_for(RemusModel(), 0.02), RemusPlant)
    assert isinstance(plant_for(model_from_preset('table1'), 0.02), DepthPlanePlant)


def test_disturbances_act_where_they_should():
    """heave_rate is a vertical current in z_dot; pitch_moment enters the pitch equation."""
    model = RemusModel()
    y = (1.5, 0.0, 0.0, 10.0, 0.0)
    assert derivatives(model, 1.5, y, 0.0, heave_rate=0.1)[3] == pytest.approx(0.1)
    assert derivatives(model, 1.5, y, 0.0, pitch_moment=5.0)[2] > 0.0
    plant = RemusPlant(model, 0.02, x0=(0.0, 10.0, 0.0),
                       disturbance=DisturbanceConfig(output_depth=2.0, heave_rate=0.1))
    m = plant.measure()
    assert m.depth == pytest.approx(12.0) and m.depth_rate == pytest.approx(0.1)


@pytest.mark.parametrize('kwargs', [dict(speed=-1.0), dict(speed=float('nan')),
                                    dict(stall_angle=-0.1), dict(speed_time_constant=-1.0),
                                    dict(buoyancy_offset=1e3)])
def test_invalid_configuration_is_refused(kwargs):
    """Out-of-range or non-finite model fields raise ConfigError naming the parameter."""
    with pytest.raises(ConfigError):
        RemusModel(**kwargs)


def test_non_finite_command_is_held():
    """A NaN command holds the last command, as in DepthPlanePlant."""
    plant = RemusPlant(RemusModel(), 0.02, x0=(0.0, 10.0, 0.0))
    plant.step(0.05)
    plant.step(float('nan'))
    assert plant.delta_s == 0.05
    assert all(math.isfinite(v) for v in plant.full_state)


def test_pitch_and_pitch_rate_noise_reach_the_measurement():
    """noise.pitch_std and pitch_rate_std act on the REMUS plant as on the linear one: the
    measured pitch and rate scatter around the true ones with the given std (4000 samples:
    the sample std is within 5 % of the true one with overwhelming probability)."""
    model = RemusModel(speed=1.5)
    plant = RemusPlant(model, 0.02, noise=NoiseConfig(pitch_std=0.01, pitch_rate_std=0.02,
                                                      seed=3), x0=(0.0, 10.0, 0.0))
    dp, dq = [], []
    for _ in range(4000):
        m = plant.measure()
        q, _, theta = plant.state
        dp.append(m.pitch - theta)
        dq.append(m.pitch_rate - q)
    assert np.std(dp) == pytest.approx(0.01, rel=0.05)
    assert np.std(dq) == pytest.approx(0.02, rel=0.05)
