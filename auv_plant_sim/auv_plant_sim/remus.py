"""Nonlinear depth-plane plant of the REMUS 100 AUV (Prestero 2001), across forward speeds.

States (inside the plant): surge u (m/s, relative to the water), heave w (m/s, body z, down),
pitch rate q (rad/s), depth z (m, positive down), pitch theta (rad, positive nose up). The
stern-plane angle delta_s (rad) is positive when it pitches the nose down (the vehicle dives),
the convention of ``auv_plant_sim.model`` and of Prestero's coefficients (M_uu_delta_s < 0).

Equations (Prestero 2001, eq. 3.14-3.16 / 4.x with v = p = r = 0, phi = 0; body origin at the
centre of buoyancy, so x_B = z_B = 0):

    (m - Z_wdot) w_dot - (m x_G + Z_qdot) q_dot = Z
    -(m x_G + M_wdot) w_dot + (Iyy - M_qdot) q_dot = M - m z_G u_dot
    Z = (W - B) cos(theta) + Z_ww w|w| + Z_qq q|q| + Z_uw u w + (Z_uq + m) u q + m z_G q^2
        + Z_uuds u|u| delta_eff
    M = -(z_G W - z_B B) sin(theta) - (x_G W - x_B B) cos(theta) + M_ww w|w| + M_qq q|q|
        - m z_G w q + (M_uq - m x_G) u q + M_uw u w + M_uuds u|u| delta_eff + M_trim + M_dist
    z_dot = -u sin(theta) + w cos(theta) + w_current,   theta_dot = q
    u_dot = (u_cmd(t) - u) / speed_time_constant        (u = u_cmd(t) when the constant is 0)

Z_uw, Z_uq, M_uw, M_uq are Prestero's combined coefficients (added-mass cross terms, i.e. the
Munk moment, plus body lift plus fin lift). delta_eff is the stern-plane angle after the stall
model (``stall_angle``, ``post_stall_slope``). The surface is a one-sided boundary: depth never
goes above 0 (inelastic contact, see ``RemusPlant``).

The plant ``RemusPlant`` has the interface of ``DepthPlanePlant`` (step, measure, state,
delta_s, t, reset), integrates with classical RK4 at a substep <= ``max_step`` with the command
held over the step (ZOH) and the first-order actuator lag solved exactly inside the step.
Pure numpy/scipy, no ROS.
"""

from dataclasses import dataclass, fields, replace
import math

import numpy as np
from scipy.optimize import brentq, fsolve

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import PlantModel
from auv_plant_sim.simulator import (
    _check,
    ActuatorConfig,
    DelayLine,
    DisturbanceConfig,
    limit_command,
    Measurement,
    NoiseConfig,
    sensor_readings,
    wave_heave,
)

__all__ = [
    'PRESTERO_2001', 'RemusCoefficients', 'RemusModel', 'RemusMeasurement', 'RemusPlant',
    'HeavePitchModel', 'NONLINEAR_MODELS',
    'Linearization', 'effective_fin_angle', 'derivatives', 'linearize', 'trim',
    'open_loop_steady_state', 'kinetic_energy', 'remus_model', 'plant_for', 'REMUS_PARAMS',
    'pitch_plants', 'holdable_pitch',
]


@dataclass(frozen=True)
class RemusCoefficients:
    """Depth-plane coefficients of the REMUS 100, SI units.

    Source: T. Prestero, "Verification of a six-degree of freedom simulation model for the
    REMUS autonomous underwater vehicle", MSc thesis, MIT/WHOI, 2001: vehicle parameters
    (ch. 4, table of mass properties; appendix A), the coefficient tables of appendix C
    (C.2 cross-flow drag, C.5 added mass, C.6/C.8 added-mass cross terms, C.10 fins) and
    their sums in the table of non-linear coefficients (appendix B, table B.1). Cross-checked
    against transcriptions of Prestero's tables in public REMUS simulators (see the report
    in docs and test_remus.py). ``W`` is Prestero's measured weight; ``B`` defaults to W
    (neutral) because the trim offset is a separate, explicit parameter of ``RemusModel``.
    """

    # Mass properties (Prestero 2001, ch. 4 / appendix A).
    m: float = 30.51         # kg, vehicle mass (Prestero: 3.05e+1 kg)
    W: float = 299.0         # N, measured weight (Prestero: 2.99e+2 N)
    B: float = 299.0         # N, buoyancy; Prestero's measured B is 3.06e+2 N (see note)
    Iyy: float = 3.45        # kg m^2, pitch inertia (Prestero: 3.45e+0)
    x_G: float = 0.0         # m, CG w.r.t. CB origin (Prestero table A.4: 0)
    z_G: float = 0.0196      # m, CG below CB (Prestero table A.4: 1.96e-2 m)
    x_B: float = 0.0         # m, CB is the body origin
    z_B: float = 0.0         # m
    # Added mass (Prestero table C.5).
    Z_wdot: float = -35.5    # kg
    Z_qdot: float = -1.93    # kg m/rad
    M_wdot: float = -1.93    # kg m
    M_qdot: float = -4.88    # kg m^2/rad
    # Cross-flow drag (Prestero table C.2).
    Z_ww: float = -131.0     # kg/m       (Z_w|w|)
    Z_qq: float = -0.632     # kg m/rad^2 (Z_q|q|)
    M_ww: float = 3.18       # kg         (M_w|w|)
    M_qq: float = -188.0     # kg m^2/rad^2 (M_q|q|)
    # Combined lift / Munk / added-mass cross terms (Prestero table B.1 = sums of C.4, C.6,
    # C.8, C.10): Z_uw = body lift + fin lift; Z_uq = Z_uqa + Z_uqf = 0.93 - 6.15;
    # M_uw = M_uwa + M_uwb + M_uwf = 34.6 - 4.47 - 6.15 (the Munk moment dominates);
    # M_uq = M_uqa + M_uqf = 1.93 - 3.93.
    Z_uw: float = -28.6      # kg/m
    Z_uq: float = -5.22      # kg/rad
    M_uw: float = 24.0       # kg
    M_uq: float = -2.00      # kg m/rad
    # Stern-plane (fin) lift (Prestero table C.10).
    Z_uuds: float = -9.64    # kg/(m rad)
    M_uuds: float = -6.15    # kg/rad
    # Surge (for the default speed time constant only; Prestero tables C.1 and C.5).
    X_uu: float = -1.62      # kg/m (X_u|u|)
    X_udot: float = -0.930   # kg

    def __post_init__(self):
        for f in fields(self):
            _check(f'remus.{f.name}', getattr(self, f.name))
        if self.m <= 0.0 or self.W <= 0.0 or self.B <= 0.0:
            raise ConfigError('remus.m: mass, weight and buoyancy must be > 0')
        a = self.mass_matrix()
        if not (a[0, 0] > 0.0 and np.linalg.det(a) > 0.0):
            raise ConfigError('remus.Z_wdot: the heave/pitch mass matrix must be positive '
                              'definite')

    def mass_matrix(self):
        """Rigid-body plus added mass for (w, q): [[m - Z_wdot, ...], [..., Iyy - M_qdot]]."""
        return np.array([[self.m - self.Z_wdot, -(self.m * self.x_G + self.Z_qdot)],
                         [-(self.m * self.x_G + self.M_wdot), self.Iyy - self.M_qdot]])

    def surge_time_constant(self, speed):
        """Linearized surge time constant (m - X_udot) / (2 |X_uu| u), s."""
        return (self.m - self.X_udot) / (2.0 * abs(self.X_uu) * max(speed, 1e-9))


PRESTERO_2001 = RemusCoefficients()


def effective_fin_angle(delta, stall_angle, post_stall_slope=0.0):
    """Fin angle that produces lift: linear up to ``stall_angle``, then lift falls.

    Beyond the stall angle the effective angle is stall_angle - post_stall_slope * (|delta| -
    stall_angle) (never below 0), with the sign of delta: slope 0 saturates the lift, slope > 0
    makes it drop. ``stall_angle`` 0 switches stall off.
    """
    a = abs(delta)
    if stall_angle <= 0.0 or a <= stall_angle:
        return delta
    eff = max(stall_angle - post_stall_slope * (a - stall_angle), 0.0)
    return math.copysign(eff, delta)


@dataclass(frozen=True)
class RemusModel:
    """The REMUS 100 depth-plane plant: coefficients, fin stall, trim offsets, speed profile.

    Speed: ``speed`` (m/s) from t = 0, ``step_speed`` from ``step_time`` on (no step when
    ``step_time`` < 0); the surge follows the command with the first-order
    ``speed_time_constant`` (0: the speed is prescribed exactly, no surge lag).
    """

    coefficients: RemusCoefficients = PRESTERO_2001
    speed: float = 1.5                 # m/s, commanded forward speed (Prestero's nominal)
    speed_time_constant: float = 5.0   # s; (m - X_udot)/(2|X_uu| u) = 6.5 s at 1.5, 3.9 at 2.5
    step_time: float = -1.0            # s, time of the speed step (< 0: none)
    step_speed: float = 1.5            # m/s, speed commanded after step_time
    stall_angle: float = math.radians(20.0)  # rad; engineering estimate, not from Prestero
    post_stall_slope: float = 0.5      # lift drop beyond stall (0 = saturate)
    buoyancy_offset: float = 0.0       # N, B - W (positive: buoyant, the vehicle rises)
    pitch_trim_moment: float = 0.0     # N m, constant pitch moment (positive nose up)
    name: str = 'remus100'

    def __post_init__(self):
        _check('remus.speed', self.speed, 0.0, 5.0)
        _check('remus.speed_time_constant', self.speed_time_constant, 0.0, 1000.0)
        _check('speed_profile.step_time', self.step_time)
        _check('speed_profile.step_speed', self.step_speed, 0.0, 5.0)
        _check('remus.fin.stall_angle', self.stall_angle, 0.0, math.pi / 2)
        _check('remus.fin.post_stall_slope', self.post_stall_slope, 0.0, 10.0)
        _check('remus.trim.buoyancy_offset', self.buoyancy_offset, -100.0, 100.0)
        _check('remus.trim.pitch_moment', self.pitch_trim_moment, -50.0, 50.0)

    def speed_command(self, t):
        """Commanded forward speed at time t (m/s)."""
        if self.step_time >= 0.0 and t >= self.step_time:
            return self.step_speed
        return self.speed

    @property
    def weight(self):
        return self.coefficients.W

    @property
    def buoyancy(self):
        return self.coefficients.B + self.buoyancy_offset


@dataclass(frozen=True)
class HeavePitchModel:
    """An identified depth plane as a nonlinear plant: ``identify``'s heave-pitch fit (states
    w, q, theta at one speed, the cross-flow drag w|w| and q|q| beside the linear terms),
    stepped by ``RemusPlant`` like the REMUS 100 (its RK4, actuator, delays, noise, surface):
    w_dot = A[0] . (w, q, theta) + B[0] delta + Z_ww w|w| + Z_qq q|q|, q_dot alike with M_..
    plus the pitch-moment disturbance / ``inertia``, theta_dot = q, z_dot = a_zw w + a_ztheta
    theta + heave current. The speed is held (no surge dynamics)."""

    speed: float
    a: tuple                      # 9, row major, rows w_dot, q_dot, theta_dot
    b: tuple                      # 3
    drag: tuple = (0.0, 0.0, 0.0, 0.0)   # Z_ww, Z_qq, M_ww, M_qq
    depth_row: tuple = (1.0, None)       # a_zw, a_ztheta (None: -speed)
    inertia: float = 8.33         # kg m^2, only for the pitch-moment disturbance
    name: str = 'identified'
    speed_time_constant: float = 0.0

    def __post_init__(self):
        if len(self.a) != 9 or len(self.b) != 3 or len(self.drag) != 4 \
                or len(self.depth_row) != 2:
            raise ConfigError('heave_pitch: A needs 9 values, B 3, drag 4, depth_row 2')
        vals = list(self.a) + list(self.b) + list(self.drag) + [
            v for v in self.depth_row if v is not None]
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError('heave_pitch: every coefficient must be finite')
        _check('heave_pitch.speed', self.speed, 0.0, low_open=True)
        _check('heave_pitch.inertia', self.inertia, 0.0, low_open=True)

    def speed_command(self, t):
        return self.speed

    def derivatives(self, u_cmd, y, delta, pitch_moment=0.0, heave_rate=0.0):
        _, w, q, _, theta = y
        a, b = self.a, self.b
        z_ww, z_qq, m_ww, m_qq = self.drag
        ww, qq = w * abs(w), q * abs(q)
        w_dot = a[0] * w + a[1] * q + a[2] * theta + b[0] * delta + z_ww * ww + z_qq * qq
        q_dot = (a[3] * w + a[4] * q + a[5] * theta + b[1] * delta + m_ww * ww + m_qq * qq
                 + pitch_moment / self.inertia)
        a_zw, a_zt = self.depth_row
        a_zt = -self.speed if a_zt is None else a_zt
        return (0.0, w_dot, q_dot, a_zw * w + a_zt * theta + heave_rate,
                a[6] * w + a[7] * q + a[8] * theta)


# The plants RemusPlant steps (nonlinear, RK4): every other model is a linear PlantModel.
NONLINEAR_MODELS = (RemusModel, HeavePitchModel)


def remus_model(**kwargs):
    """A ``RemusModel`` with Prestero's coefficients; keyword arguments override fields."""
    return RemusModel(**kwargs)


def derivatives(model, u_cmd, y, delta, pitch_moment=0.0, heave_rate=0.0):
    """Time derivative of y = (u, w, q, z, theta) for the stern-plane angle ``delta`` (rad).

    ``u_cmd`` is the commanded speed (used with a speed time constant > 0); ``pitch_moment``
    (N m) and ``heave_rate`` (m/s, a uniform vertical water current, positive down) are the
    disturbances of ``DisturbanceConfig``. Returns a tuple of five floats.
    """
    if not isinstance(model, RemusModel):
        return model.derivatives(u_cmd, y, delta, pitch_moment, heave_rate)
    c = model.coefficients
    u, w, q, _, theta = y
    tau = model.speed_time_constant
    u_dot = (u_cmd - u) / tau if tau > 0.0 else 0.0
    d = effective_fin_angle(delta, model.stall_angle, model.post_stall_slope)
    st, ct = math.sin(theta), math.cos(theta)
    m, W, B = c.m, c.W, model.buoyancy
    uu = u * abs(u)
    fz = ((W - B) * ct + c.Z_ww * w * abs(w) + c.Z_qq * q * abs(q) + c.Z_uw * u * w
          + (c.Z_uq + m) * u * q + m * c.z_G * q * q + c.Z_uuds * uu * d)
    fm = (-(c.z_G * W - c.z_B * B) * st - (c.x_G * W - c.x_B * B) * ct
          + c.M_ww * w * abs(w) + c.M_qq * q * abs(q) - m * c.z_G * w * q
          + (c.M_uq - m * c.x_G) * u * q + c.M_uw * u * w + c.M_uuds * uu * d
          + model.pitch_trim_moment + pitch_moment - m * c.z_G * u_dot)
    a11, a12 = m - c.Z_wdot, -(m * c.x_G + c.Z_qdot)
    a21, a22 = -(m * c.x_G + c.M_wdot), c.Iyy - c.M_qdot
    det = a11 * a22 - a12 * a21
    w_dot = (a22 * fz - a12 * fm) / det
    q_dot = (a11 * fm - a21 * fz) / det
    z_dot = -u * st + w * ct + heave_rate
    return (u_dot, w_dot, q_dot, z_dot, q)


def kinetic_energy(model, u, w, q):
    """Kinetic energy of the body plus added mass in (w, q) at surge u (J).

    The (u, w, q) mass matrix about the CB origin: m - X_udot, the (w, q) block of
    ``mass_matrix`` and the m z_G surge-pitch coupling.
    """
    c = model.coefficients
    mm = np.zeros((3, 3))
    mm[0, 0] = c.m - c.X_udot
    mm[0, 2] = mm[2, 0] = c.m * c.z_G
    mm[1:, 1:] = c.mass_matrix()
    nu = np.array([u, w, q], float)
    return 0.5 * float(nu @ mm @ nu)


@dataclass(frozen=True)
class Linearization:
    """Linearization of the depth plane at a speed (u held constant).

    ``a4``, ``b4``: states [w, q, z, theta], input delta_s (the full heave-pitch model).
    ``reduced``: the [q, z, theta] ``PlantModel`` with the heave residualized (w_dot = 0):
    its pitch row is exact at low frequency; ``z_from_q``/``z_from_delta`` are the depth-rate
    terms through w that the structured form cannot hold (dropped from ``reduced``).
    ``pitch_only``: the [q, z, theta] ``PlantModel`` with w frozen at 0, the form of the
    paper's Table 1 (M_q = M_uq U, M_theta = -z_G W, M_delta_s = M_uuds U^2, z_dot = -U theta).
    """

    speed: float
    trim_state: tuple   # (w, q, z, theta) at the linearization point
    trim_delta: float
    a4: np.ndarray
    b4: np.ndarray
    reduced: PlantModel
    pitch_only: PlantModel
    z_from_q: float
    z_from_delta: float

    @property
    def eigenvalues(self):
        return np.linalg.eigvals(self.a4)

    def pitch_mode(self):
        """(natural frequency rad/s, damping ratio) of the oscillatory or slowest pitch pair.

        Taken from the [w, q, theta] subsystem (depth is an integrator and does not feed
        back at constant speed and neutral buoyancy).
        """
        idx = [0, 1, 3]
        ev = np.linalg.eigvals(self.a4[np.ix_(idx, idx)])
        cplx = [e for e in ev if abs(e.imag) > 1e-9]
        if cplx:
            e = cplx[0]
            wn = abs(e)
            return wn, -e.real / wn
        ev = sorted(ev.real, key=abs)[:2]
        wn = math.sqrt(ev[0] * ev[1])
        return wn, -(ev[0] + ev[1]) / (2.0 * wn)

    def pitch_static_gain(self):
        """theta/delta_s at DC with heave in steady state (rad/rad) from the 4-state model."""
        idx = [0, 1, 3]
        a, b = self.a4[np.ix_(idx, idx)], self.b4[idx, 0]
        return float(-np.linalg.solve(a, b)[2])

    def depth_rate_per_pitch(self):
        """d(z_dot)/d(theta) at fixed w (the -U of z/theta = -U/s)."""
        return float(self.a4[2, 3])


def _f4(model, speed, x4, delta, pitch_moment=0.0, heave_rate=0.0):
    hold = replace(model, speed_time_constant=0.0)
    w, q, z, theta = x4
    d = derivatives(hold, speed, (speed, w, q, z, theta), delta, pitch_moment, heave_rate)
    return np.array(d[1:])


def trim(model, speed, depth_keeping=True):
    """Steady state at ``speed``: returns ((w, q, z, theta), delta_s).

    With ``depth_keeping`` the stern plane is solved for with z_dot = 0 (the autopilot's
    steady state under a buoyancy or moment offset); otherwise delta_s = 0 and the vehicle
    climbs or dives at constant pitch.
    """
    speed = _check('speed', speed, 0.0, low_open=True)
    no_stall = replace(model, stall_angle=0.0)

    def res(v):
        if depth_keeping:
            w, theta, d = v
        else:
            (w, theta), d = v, 0.0
        f = _f4(no_stall, speed, (w, 0.0, 0.0, theta), d)
        r = [f[0], f[1]] + ([f[2]] if depth_keeping else [])
        return r

    x0 = [0.0, 0.0, 0.0] if depth_keeping else [0.0, 0.0]
    sol, _, _, msg = fsolve(res, x0, full_output=True, xtol=1e-12)
    if not np.max(np.abs(res(sol))) <= 1e-9:
        raise ConfigError(f'remus.trim: no steady state at {speed} m/s ({msg})')
    if depth_keeping:
        w, theta, d = sol
    else:
        (w, theta), d = sol, 0.0
    if abs(d) > model.stall_angle > 0.0:
        raise ConfigError(f'remus.trim: trim stern plane {d:.3f} rad beyond stall')
    return (float(w), 0.0, 0.0, float(theta)), float(d)


def open_loop_steady_state(model, speed):
    """Open-loop (delta_s = 0) steady (w, theta) from the steady equations, by root finding.

    q = 0 and the derivative of w and q vanish:
      (W - B) cos(theta) + Z_ww w|w| + Z_uw u w = 0
      -z_G W sin(theta) + M_ww w|w| + M_uw u w + M_trim = 0   (x_G = x_B = z_B = 0)
    The first gives w(theta) in closed form (a quadratic); the second is then solved for
    theta on (-pi/2, pi/2) with brentq. Independent of ``derivatives`` and of the integrator.
    """
    c, u = model.coefficients, speed
    dwb = c.W - model.buoyancy

    def w_of(theta):
        rhs = -dwb * math.cos(theta)      # Z_ww w|w| + Z_uw u w = rhs, both terms decreasing
        a, b = abs(c.Z_ww), abs(c.Z_uw) * u
        s = math.copysign(1.0, rhs) if rhs != 0.0 else 0.0
        r = abs(rhs)
        # a w^2 + b w - r = 0 for w >= 0 (times the sign), since Z_ww, Z_uw < 0.
        return -s * (-b + math.sqrt(b * b + 4.0 * a * r)) / (2.0 * a) if s else 0.0

    def g(theta):
        w = w_of(theta)
        return (-c.z_G * c.W * math.sin(theta) + c.M_ww * w * abs(w) + c.M_uw * u * w
                + model.pitch_trim_moment)

    lo, hi = -math.pi / 2 + 1e-9, math.pi / 2 - 1e-9
    theta = brentq(g, lo, hi, xtol=1e-14)
    return w_of(theta), theta


def linearize(model, speed, at_trim=False, h=1e-5):
    """Finite-difference linearization at ``speed`` (see ``Linearization``).

    At the origin (w = q = theta = 0, delta_s = 0), which is an equilibrium for a neutrally
    buoyant, untrimmed vehicle, or at the depth-keeping trim with ``at_trim``. The stall model
    is off (the linearization point is well inside the stall angle).
    """
    speed = _check('speed', speed, 0.0, low_open=True)
    lin_model = replace(model, stall_angle=0.0)
    if at_trim:
        x0, d0 = trim(model, speed)
    else:
        x0, d0 = (0.0, 0.0, 0.0, 0.0), 0.0
    x0 = np.array(x0, float)

    def central(fun, k):
        return (fun(k) - fun(-k)) / (2.0 * k)

    def deriv(fun):
        # Richardson on central differences: the cross-flow terms w|w|, q|q| are C1 but not C2
        # at 0, so a central difference has an O(h) error there; 2 D(h/2) - D(h) removes it.
        return 2.0 * central(fun, 0.5 * h) - central(fun, h)

    a4 = np.zeros((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = 1.0
        a4[:, j] = deriv(lambda k: _f4(lin_model, speed, x0 + k * e, d0))
    b4 = deriv(lambda k: _f4(lin_model, speed, x0, d0 + k)).reshape(4, 1)
    # Residualize w (row/col 0): w = -(a_wq q + a_wt theta + b_w d) / a_ww.
    aww, awq, awt, bw = a4[0, 0], a4[0, 1], a4[0, 3], b4[0, 0]
    a_q = a4[1, 1] - a4[1, 0] * awq / aww
    a_t = a4[1, 3] - a4[1, 0] * awt / aww
    b_d = b4[1, 0] - a4[1, 0] * bw / aww
    a_z = a4[2, 3] - a4[2, 0] * awt / aww
    z_q = a4[2, 1] - a4[2, 0] * awq / aww
    z_d = b4[2, 0] - a4[2, 0] * bw / aww
    inertia = model.coefficients.Iyy - model.coefficients.M_qdot
    reduced = PlantModel(a_q=a_q, a_theta=a_t, b_delta=b_d, a_z=a_z, inertia=inertia,
                         name=f'{model.name}@{speed:g}')
    c = model.coefficients
    pitch_only = PlantModel(a_q=(c.M_uq - c.m * c.x_G) * speed / inertia,
                            a_theta=-(c.z_G * c.W - c.z_B * model.buoyancy) / inertia,
                            b_delta=c.M_uuds * speed * speed / inertia, a_z=-speed,
                            inertia=inertia, name=f'{model.name}@{speed:g}/w=0')
    return Linearization(speed=speed, trim_state=tuple(float(v) for v in x0),
                         trim_delta=float(d0), a4=a4, b4=b4, reduced=reduced,
                         pitch_only=pitch_only, z_from_q=float(z_q), z_from_delta=float(z_d))


@dataclass(frozen=True)
class RemusMeasurement(Measurement):
    """``Measurement`` plus the true forward speed and heave (for gain scheduling)."""

    speed: float = math.nan   # m/s, true forward (surge) speed through the water
    heave: float = math.nan   # m/s, body heave velocity w


class RemusPlant:
    """Steps the nonlinear REMUS 100 depth plane by ``dt`` with the command held (ZOH).

    Same interface as ``DepthPlanePlant``: ``step(delta_cmd)``, ``measure()``, ``state``
    (q, z, theta), ``delta_s``, ``t``, ``reset(x0, t)``; plus ``speed``, ``heave`` and
    ``full_state`` (u, w, q, z, theta). The step is split into ceil(dt / max_step) RK4
    substeps; amplitude and rate limits act on the command once per step, before the
    first-order lag, which is solved exactly inside the step (delta(s) = c + (d0 - c)
    exp(-s / tau)) and sampled at the RK4 stage times.

    Surface: after each substep a depth above 0 is set to 0 and an upward earth-frame
    velocity is removed by setting w so that z_dot = 0 (an inelastic contact); emergence
    (loss of buoyancy as the hull leaves the water) and surface waves are not modelled (the
    regular heave wave of ``DisturbanceConfig`` is a uniform vertical water velocity).

    Command delay, depth-sensor delay and quantisation as in ``DepthPlanePlant`` (see
    ``auv_plant_sim.simulator``); a command delay that is not a whole number of steps splits
    the step at the switching time, each part with its own RK4 substeps.
    """

    def __init__(self, model: RemusModel, dt: float, actuator=ActuatorConfig(),
                 disturbance=DisturbanceConfig(), noise=NoiseConfig(), x0=(0.0, 0.0, 0.0),
                 max_step=0.01):
        if not isinstance(model, NONLINEAR_MODELS):
            raise ConfigError('model: RemusPlant needs a RemusModel or a HeavePitchModel')
        self.model = model
        self.dt = _check('dt', dt, 0.0, low_open=True)
        self.max_step = _check('max_step', max_step, 0.0, low_open=True)
        self.substeps = max(1, int(math.ceil(self.dt / self.max_step - 1e-9)))
        self.actuator = actuator
        self.disturbance = disturbance
        self.noise = noise
        self._delay = (DelayLine('actuator.delay', actuator.delay, self.dt)
                       if actuator.delay > 0.0 else None)
        self._depth_delay = (DelayLine('noise.depth_delay', noise.depth_delay, self.dt)
                             if noise.depth_delay > 0.0 else None)
        self.reset(x0)

    def reset(self, x0=(0.0, 0.0, 0.0), t=0.0):
        """Back to (q, z, theta) = x0 at time t, at the commanded speed, w = 0, delta_s = 0."""
        q, z, theta = (float(v) for v in x0)
        self._t0 = float(t)
        self._steps = 0
        u = self.model.speed_command(self._t0)
        self._y = [u, 0.0, q, max(z, 0.0), theta]
        self._delta = 0.0
        self._cmd = 0.0
        self._rng = np.random.default_rng(self.noise.seed)
        if self._delay is not None:
            self._delay.reset(0.0)
        if self._depth_delay is not None:
            self._depth_delay.reset(self._y[3])

    @property
    def t(self):
        return self._t0 + self._steps * self.dt

    @property
    def state(self):
        """True state (q, z, theta)."""
        return (self._y[2], self._y[3], self._y[4])

    @property
    def full_state(self):
        """True (u, w, q, z, theta)."""
        return tuple(self._y)

    @property
    def speed(self):
        """True forward speed u (m/s)."""
        return self._y[0]

    @property
    def heave(self):
        return self._y[1]

    @property
    def delta_s(self):
        """Actual stern-plane angle (rad)."""
        return self._delta

    @staticmethod
    def _surface(y):
        if y[3] < 0.0:
            y[3] = 0.0
            u, w, _, _, theta = y
            st, ct = math.sin(theta), math.cos(theta)
            zdot = -u * st + w * ct
            if zdot < 0.0:
                # A vertical contact impulse that stops the rise: it removes the earth-frame
                # vertical velocity, split onto the body axes (bounded at any pitch).
                y[0] = u + zdot * st
                y[1] = w - zdot * ct
        return y

    def step(self, delta_cmd):
        """Advance one step of dt with ``delta_cmd`` (rad) held; returns the new time."""
        t0 = self.t
        cmd = self._cmd = limit_command(self.actuator, float(delta_cmd), self._cmd, self.dt, t0,
                                        self._delta)
        d = self.disturbance
        pm = d.pitch_moment if t0 >= d.pitch_moment_start else 0.0
        hr = d.heave_rate if t0 >= d.heave_rate_start else 0.0
        wave = d.wave_amplitude > 0.0
        tau = self.actuator.time_constant
        # Segments of the step with one held command each: the whole step, or with a command
        # delay that is not a whole number of steps, the older command up to the switch and
        # the newer one after it (each segment its own RK4 substeps).
        if self._delay is None:
            segments = ((0.0, self.dt, cmd, self.substeps),)
        else:
            self._delay.push(cmd)
            older, newer = self._delay.held()
            r = self._delay.switch
            if r > 0.0:
                segments = ((0.0, r, older, self._substeps_of(r)),
                            (r, self.dt, newer, self._substeps_of(self.dt - r)))
            else:
                segments = ((0.0, self.dt, newer, self.substeps),)
        model = self.model
        y = self._y
        d0 = self._delta
        for a, b, c, n in segments:
            def fin(s, c=c, a=a, d0=d0):  # actual stern-plane angle s seconds into the step
                if tau > 0.0:
                    return c + (d0 - c) * math.exp(-(s - a) / tau)
                return c

            h = (b - a) / n
            for i in range(n):
                s0 = a + i * h
                # The speed command is held over each substep (a step takes effect at the
                # first substep boundary at or after its time).
                uc = model.speed_command(t0 + s0)
                if model.speed_time_constant <= 0.0:
                    y[0] = uc  # prescribed speed
                if wave:
                    h1 = hr + wave_heave(d, t0 + s0)
                    h2 = hr + wave_heave(d, t0 + s0 + 0.5 * h)
                    h4 = hr + wave_heave(d, t0 + s0 + h)
                else:
                    h1 = h2 = h4 = hr
                k1 = derivatives(model, uc, y, fin(s0), pm, h1)
                y2 = [v + 0.5 * h * k for v, k in zip(y, k1)]
                k2 = derivatives(model, uc, y2, fin(s0 + 0.5 * h), pm, h2)
                y3 = [v + 0.5 * h * k for v, k in zip(y, k2)]
                k3 = derivatives(model, uc, y3, fin(s0 + 0.5 * h), pm, h2)
                y4 = [v + h * k for v, k in zip(y, k3)]
                k4 = derivatives(model, uc, y4, fin(s0 + h), pm, h4)
                y = self._surface([v + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                                   for v, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)])
            d0 = fin(b)
        self._y = y
        self._delta = d0
        self._steps += 1
        if self._depth_delay is not None:
            self._depth_delay.push(y[3])
        return self.t

    def _substeps_of(self, span):
        return max(1, int(math.ceil(span / self.max_step - 1e-9)))

    def measure(self):
        """Sensor reading at the current time (``RemusMeasurement``)."""
        t = self.t
        u, w, q, z, theta = self._y
        d = self.disturbance
        heave = d.heave_rate if t >= d.heave_rate_start else 0.0
        if d.wave_amplitude > 0.0:
            heave += wave_heave(d, t)
        zdot = -u * math.sin(theta) + w * math.cos(theta) + heave
        if z <= 0.0 and zdot < 0.0:
            zdot = 0.0
        if self._depth_delay is not None:
            z = self._depth_delay.interpolated()
        depth, pitch, pitch_rate = sensor_readings(t, z, theta, q, d, self.noise, self._rng)
        return RemusMeasurement(t=t, depth=depth, depth_rate=zdot, pitch=pitch,
                                pitch_rate=pitch_rate, speed=u, heave=w)


def plant_for(model, dt, actuator=ActuatorConfig(), disturbance=DisturbanceConfig(),
              noise=NoiseConfig(), x0=(0.0, 0.0, 0.0)):
    """``RemusPlant`` for a ``RemusModel``, ``DepthPlanePlant`` for a linear ``PlantModel``."""
    if isinstance(model, NONLINEAR_MODELS):
        return RemusPlant(model, dt, actuator, disturbance, noise, x0)
    from auv_plant_sim.simulator import DepthPlanePlant
    return DepthPlanePlant(model, dt, actuator, disturbance, noise, x0)


# Proposed ROS plant parameters (name, default, unit/description, low, high). With
# model.preset = remus100 the linear model.* coefficients are ignored.
REMUS_PARAMS = (
    ('model.preset', 'remus100', "adds 'remus100' to the preset choices", None, None),
    ('remus.speed', 1.5, 'commanded forward speed, m/s', 0.0, 5.0),
    ('remus.speed_time_constant', 5.0, 'surge first-order time constant, s (0 = prescribed)',
     0.0, 1000.0),
    ('speed_profile.step_time', -1.0, 'time of a speed step, s (< 0 = none)', -1.0, 1e9),
    ('speed_profile.step_speed', 1.5, 'speed commanded after the step, m/s', 0.0, 5.0),
    ('remus.fin.stall_angle', math.radians(20.0), 'stern-plane stall angle, rad (0 = off)',
     0.0, math.pi / 2),
    ('remus.fin.post_stall_slope', 0.5, 'lift drop beyond stall (0 = saturate)', 0.0, 10.0),
    ('remus.trim.buoyancy_offset', 0.0, 'B - W, N (positive = buoyant)', -100.0, 100.0),
    ('remus.trim.pitch_moment', 0.0, 'constant pitch moment, N m (positive nose up)',
     -50.0, 50.0),
    ('remus.max_step', 0.01, 'RK4 substep bound, s', 1e-4, 0.05),
)


def pitch_plants(speeds, form='pitch_only'):
    """The pitch plants (design.PitchPlant) of the REMUS 100 at ``speeds`` from ``linearize``:
    ``pitch_only`` (heave frozen: M_q = M_uq U, M_delta_s = M_uuds U^2) or ``full`` (states w,
    q, theta). Registered for design.remus_pitch_plants (entry point remus100 of
    auv_depth_control.vehicle_models)."""
    from auv_depth_control.design import PitchPlant
    if form not in ('pitch_only', 'full'):
        raise ConfigError(f"form: expected 'pitch_only' or 'full', got {form!r}")
    out = []
    for u in speeds:
        lin = linearize(RemusModel(), u)
        if form == 'pitch_only':
            p = PitchPlant.from_model(lin.pitch_only)
            out.append(replace(p, name=f'remus100@{u:g}', speed=u))
            continue
        idx = [0, 1, 3]
        out.append(PitchPlant(lin.a4[np.ix_(idx, idx)], lin.b4[idx, 0],
                              np.array([0.0, 0.0, 1.0]), f'remus100@{u:g}/full', u))
    return out


def holdable_pitch(speeds, delta_limit=0.4, margin=0.1, model=None, hold_max=1.5):
    """The pitch (rad, > 0) the REMUS 100 can hold in a steady dive at each speed with the
    stern plane at ``delta_limit - margin`` (rad; the margin is left for control): the
    steady state of the nonlinear depth plane (w_dot = q_dot = 0, q = 0) with that fin angle
    (its post-stall lift included), solved for (w, theta). Where the fin can pitch the vehicle
    past any steady dive (no root below hold_max), hold_max. Registered as
    ``remus100_holdable`` for ``design.holdable_pitch``."""
    m = RemusModel() if model is None else model
    d = effective_fin_angle(delta_limit - margin, m.stall_angle, m.post_stall_slope)
    flat = replace(m, stall_angle=0.0)   # d is already the effective angle
    out = []
    for u in speeds:
        def res(v, u=u):
            f = _f4(flat, u, (v[0], 0.0, 0.0, v[1]), d)
            return [f[0], f[1]]
        best = hold_max
        for th0 in (-0.1, -0.3, -0.6, -1.0):
            sol, _, ok, _ = fsolve(res, [0.0, th0], full_output=True, xtol=1e-12)
            if ok == 1 and max(abs(r) for r in res(sol)) < 1e-9 and \
                    -hold_max < sol[1] < 0.0:
                best = min(best, -float(sol[1]))
        out.append(best)
    return tuple(out)
