"""Linear depth-plane model of an AUV.

State x = [q, z, theta] (pitch rate rad/s, depth m positive down, pitch rad positive nose up),
input delta_s (stern-plane angle, rad; positive pitches the nose down so the vehicle dives).

    (Iyy - M_qdot) q_dot = M_q q + M_theta theta + M_delta_s delta_s
    theta_dot = q
    z_dot = -U theta

The paper gives three descriptions of this plant that disagree with each other; they are kept as
three named presets (see ``PRESETS`` and the README). Pure numpy/scipy, no ROS.
"""

from dataclasses import dataclass, replace
import math

import numpy as np
from scipy.linalg import expm

from auv_depth_control.exceptions import ConfigError

__all__ = [
    'PlantModel', 'PRESETS', 'DEFAULT_PRESET', 'model_from_preset',
    'model_from_coefficients', 'model_from_matrices', 'discretize_zoh',
]


def _finite(name, value):
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f'{name}: must be finite, got {value}')
    return value


@dataclass(frozen=True)
class PlantModel:
    """Continuous depth-plane model in the structured form used by every preset.

    q_dot = a_q q + a_theta theta + b_delta delta_s + m_dist / inertia
    z_dot = a_z theta + w_heave
    theta_dot = q

    ``inertia`` (Iyy - M_qdot, kg m^2) converts a pitch-moment disturbance (N m) into an
    angular acceleration. Scale factors multiply a_q, a_theta, b_delta and a_z respectively.
    """

    a_q: float
    a_theta: float
    b_delta: float
    a_z: float
    inertia: float = 8.33
    name: str = 'custom'
    scale: tuple = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self):
        for attr in ('a_q', 'a_theta', 'b_delta', 'a_z', 'inertia'):
            _finite(attr, getattr(self, attr))
        if self.inertia <= 0.0:
            raise ConfigError(f'inertia: must be > 0, got {self.inertia}')
        if len(self.scale) != 4:
            raise ConfigError('scale: needs 4 factors (m_q, m_theta, m_delta_s, u)')
        for i, s in enumerate(self.scale):
            if not (math.isfinite(s) and s > 0.0):
                raise ConfigError(f'scale[{i}]: must be finite and > 0, got {s}')

    def scaled(self, m_q: float = 1.0, m_theta: float = 1.0, m_delta_s: float = 1.0,
               u: float = 1.0) -> 'PlantModel':
        """Return a copy with coefficient scale factors (for robustness studies)."""
        return replace(self, scale=(m_q, m_theta, m_delta_s, u))

    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        """Effective (a_q, a_theta, b_delta, a_z) after scale factors."""
        s = self.scale
        return (self.a_q * s[0], self.a_theta * s[1], self.b_delta * s[2], self.a_z * s[3])

    def matrices(self):
        """A (3x3) and B (3x3); the columns of B: delta_s, pitch moment (N m), heave (m/s)."""
        a_q, a_theta, b_delta, a_z = self.coefficients
        a = np.array([[a_q, 0.0, a_theta],
                      [0.0, 0.0, a_z],
                      [1.0, 0.0, 0.0]])
        b = np.array([[b_delta, 1.0 / self.inertia, 0.0],
                      [0.0, 0.0, 1.0],
                      [0.0, 0.0, 0.0]])
        return a, b

    def pitch_tf(self):
        """theta/delta_s as (num, den) polynomial coefficients in s."""
        a_q, a_theta, b_delta, _ = self.coefficients
        return np.array([b_delta]), np.array([1.0, -a_q, -a_theta])

    def f(self, t, x, u, disturbance=(0.0, 0.0)):
        """Continuous dynamics x_dot = f(t, x, u) for a cross-check with an ODE solver."""
        a, b = self.matrices()
        return a @ np.asarray(x, float) + b @ np.array([u, disturbance[0], disturbance[1]])


def model_from_coefficients(iyy=3.45, m_qdot=-4.88, m_q=-6.87, m_theta=-5.77, m_delta_s=-3.46,
                            u=3.0, name='custom'):
    """Build the model from hydrodynamic coefficients (paper eq 4-5)."""
    iyy, m_qdot, m_q = _finite('Iyy', iyy), _finite('M_qdot', m_qdot), _finite('M_q', m_q)
    m_theta, m_delta_s = _finite('M_theta', m_theta), _finite('M_delta_s', m_delta_s)
    u = _finite('U', u)
    inertia = iyy - m_qdot
    if inertia <= 0.0:
        raise ConfigError(f'Iyy: Iyy - M_qdot must be > 0, got {inertia}')
    if u <= 0.0:
        raise ConfigError(f'U: forward speed must be > 0, got {u}')
    return PlantModel(a_q=m_q / inertia, a_theta=m_theta / inertia,
                      b_delta=m_delta_s / inertia, a_z=-u, inertia=inertia, name=name)


def model_from_matrices(a, b, inertia=8.33, name='custom'):
    """Build the model from A (3x3) and B (3x1) in the state order [q, z, theta].

    Only the structure of the depth-plane model is accepted: entries that the structured form
    cannot represent must be zero (and theta_dot = q), otherwise ConfigError.
    """
    a = np.asarray(a, float).reshape(-1)
    b = np.asarray(b, float).reshape(-1)
    if a.size != 9:
        raise ConfigError(f'A: needs 9 entries (3x3, row major), got {a.size}')
    if b.size != 3:
        raise ConfigError(f'B: needs 3 entries, got {b.size}')
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ConfigError('A: entries must be finite')
    a = a.reshape(3, 3)
    free = {(0, 0), (0, 2), (1, 2), (2, 0)}
    for i in range(3):
        for j in range(3):
            if (i, j) not in free and a[i, j] != 0.0:
                raise ConfigError(f'A: entry [{i}][{j}] must be 0 in the depth-plane form')
    if a[2, 0] != 1.0:
        raise ConfigError('A: entry [2][0] must be 1 (theta_dot = q)')
    if b[1] != 0.0 or b[2] != 0.0:
        raise ConfigError('B: only the q row may be non-zero')
    return PlantModel(a_q=a[0, 0], a_theta=a[0, 2], b_delta=b[0], a_z=a[1, 2],
                      inertia=inertia, name=name)


PRESETS = {
    # Table 1 coefficients with U = 3 m/s: the only self-consistent description.
    # theta/delta_s = -0.415/(s^2 + 0.825 s + 0.693), z/theta = -3/s.
    'table1': model_from_coefficients(name='table1'),
    # Transfer functions of the paper's eq 8-9: theta/delta_s = -4.16/(s^2 + 0.82 s + 0.69).
    'paper_eq8_9': PlantModel(a_q=-0.82, a_theta=-0.69, b_delta=-4.16, a_z=-3.0,
                              name='paper_eq8_9'),
    # The printed state-space matrices of eq 6: the depth row reads z_dot = -1.54 theta.
    # The pitch rows are taken equal to eq 8-9 (see README).
    'paper_eq6': PlantModel(a_q=-0.82, a_theta=-0.69, b_delta=-4.16, a_z=-1.54,
                            name='paper_eq6'),
}
DEFAULT_PRESET = 'table1'


def model_from_preset(name: str) -> PlantModel:
    try:
        return PRESETS[name]
    except KeyError:
        raise ConfigError(
            f'plant.preset: unknown preset {name!r}, expected one of {sorted(PRESETS)}') from None


def discretize_zoh(a, b, dt):
    """Exact zero-order-hold discretization: returns (Ad, Bd) for the step dt (s)."""
    dt = _finite('dt', dt)
    if dt <= 0.0:
        raise ConfigError(f'dt: must be > 0, got {dt}')
    n, m = a.shape[0], b.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * dt)
    return e[:n, :n], e[:n, n:]
