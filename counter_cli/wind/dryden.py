"""Dryden turbulence on top of a mean wind field: MIL-F-8785C / MIL-HDBK-1797, low altitude.

Sources: MIL-F-8785C, "Flying Qualities of Piloted Airplanes" (1980), section 3.7 (atmospheric
disturbances); MIL-HDBK-1797 (1997), which restates the same low-altitude model. Equations as
implemented (h altitude above ground, W20 the mean wind speed at 20 ft = 6.1 m, V the airspeed):

Scales (h clamped to 10..1000 ft, the range the low-altitude form is defined for; the formulas
are in feet, so h_ft = h / 0.3048 inside the parentheses)::

    L_w = h                      L_u = L_v = h / (0.177 + 0.000823 h_ft) ** 1.2
    sigma_w = 0.1 W20            sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h_ft) ** 0.4

Shaping filters (Taylor's frozen turbulence: a vehicle flying at V sees spatial frequency
Omega = omega / V), driven by unit-intensity white noise::

    H_u(s) = sigma_u sqrt(2 L_u / V) / (1 + (L_u / V) s)
    H_v(s) = sigma_v sqrt(L_v / V) (1 + sqrt(3) (L_v / V) s) / (1 + (L_v / V) s) ** 2
    H_w(s) = sigma_w sqrt(L_w / V) (1 + sqrt(3) (L_w / V) s) / (1 + (L_w / V) s) ** 2

(the MIL-spec forms with the sqrt(1 / pi) of their white-noise convention absorbed), whose
output variances are exactly sigma_u^2, sigma_v^2, sigma_w^2.

Discretization: each filter is stepped *exactly* for the fixed step dt (the exact transition
matrix and the exact covariance of the noise integrated over the step), in states
scaled to unit stationary variance, so the variance is right for any dt and stays right when
altitude or airspeed change the time constant. With x = V dt / L:

* u (first order): ``s <- e^-x s + sqrt(1 - e^-2x) xi``, ``u_g = sigma_u s``.
* v, w (double pole): ``s <- M s + N xi`` with ``M = e^-x [[1, 0], [2x, 1]]`` and ``N`` the
  Cholesky factor of the integrated noise covariance (closed forms below);
  ``v_g = sigma_v (cos 15 deg s1 - sin 15 deg s2)``.

Axes: at low altitude the spec aligns u with the mean wind: u_g along the local horizontal mean
wind (or along ``direction_from_deg`` where the mean wind is calm), v_g 90 deg to its left, w_g
up. Turbulence fades with the grid's fluid fraction (zero inside buildings) and is zero below
ground. Randomness: each vehicle i draws from its own generator, child i of the seed's
SeedSequence, so vehicle i's turbulence does not depend on how many vehicles fly.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from counter_cli.wind.field import WindField
from counter_cli.wind.turbulence_spec import (  # noqa: F401 (the spec, named here too)
    INTENSITY_W20_KT,
    KNOT_M_S,
    TurbulenceSpec,
    parse_turbulence,
    turbulence_spec,
)

# spawn_key of the turbulence streams: SeedSequence(seed, spawn_key=(TURBULENCE_SPAWN_KEY, ...)),
# above any consumer index of a mission run (0, 1, 2, ...), so no other draw moves with them
TURBULENCE_SPAWN_KEY = 1000

FT_M = 0.3048
H_MIN_M = 10 * FT_M
H_MAX_M = 1000 * FT_M
W20_HEIGHT_M = 20 * FT_M
_C15 = math.cos(math.radians(15.0))
_S15 = math.sin(math.radians(15.0))
@numba.njit(cache=True)
def _scales1(alt_m: float, w20_mps: float) -> tuple[float, float, float, float]:
    """(L_uv, L_w, sigma_uv, sigma_w) at one altitude (metres, m/s)."""
    h = min(max(alt_m, H_MIN_M), H_MAX_M)
    q = 0.177 + 0.000823 * (h / FT_M)
    sigma_w = 0.1 * w20_mps
    return h / q**1.2, h, sigma_w / q**0.4, sigma_w


def scales(alt_m: np.ndarray, w20_mps: float) -> tuple[np.ndarray, ...]:
    """(L_u, L_v, L_w) in metres and (sigma_u, sigma_v, sigma_w) in m/s at altitude ``alt_m``."""
    h = np.clip(np.asarray(alt_m, dtype=np.float64), H_MIN_M, H_MAX_M)
    q = 0.177 + 0.000823 * (h / FT_M)
    l_uv = h / q**1.2
    sigma_w = 0.1 * w20_mps * np.ones_like(h)
    sigma_uv = sigma_w / q**0.4
    return l_uv, l_uv, h, sigma_uv, sigma_uv, sigma_w


@numba.njit(cache=True)
def _j012(y: float) -> tuple[float, float, float]:
    """J_n(y) = integral_0^1 u^n e^(-y u) du for n = 0, 1, 2 (series below y = 1)."""
    if y < 1.0:
        term = 1.0
        j0 = 1.0
        j1 = 0.5
        j2 = 1.0 / 3.0
        for k in range(1, 25):
            term = term * (-y) / k
            j0 += term / (k + 1)
            j1 += term / (k + 2)
            j2 += term / (k + 3)
        return j0, j1, j2
    e = math.exp(-y)
    return (
        -math.expm1(-y) / y,
        (1.0 - e * (1.0 + y)) / (y * y),
        (2.0 - e * (2.0 + 2.0 * y + y * y)) / (y * y * y),
    )


@numba.njit(cache=True)
def _second_order1(x: float) -> tuple[float, float, float, float]:
    j0, j1, j2 = _j012(2.0 * x)
    q11 = x * j0
    q12 = x * x * j1
    n11 = math.sqrt(2.0 * q11)
    n21 = (4.0 * q12 - 2.0 * q11) / n11
    det_ratio = max(j0 * j2 - j1 * j1, 0.0)  # det Q / x^4
    n22 = math.sqrt(8.0 * x**3 * det_ratio / j0)
    return math.exp(-x), n11, n21, n22


def second_order_step(x: np.ndarray) -> tuple[np.ndarray, ...]:
    """(e^-x, N11, N21, N22) for the double-pole filter stepped by x = V dt / L.

    With the integrated noise covariance Q11 = x J0, Q12 = x^2 J1, Q22 = x^3 J2 (J_n at 2x) and
    the stationary Cholesky factor L = [[1/sqrt2, 0], [1/(2 sqrt2), 1/(2 sqrt2)]], the
    standardized noise covariance R = L^-1 Q L^-T has R11 = 2 Q11, R12 = 4 Q12 - 2 Q11 and
    det R = 16 det Q, so N11 = sqrt(R11), N21 = R12 / N11, N22 = sqrt(det R / R11).
    """
    flat = np.asarray(x, dtype=np.float64).ravel()
    rows = np.array([_second_order1(float(v)) for v in flat]).reshape(len(flat), 4)
    return tuple(rows[:, c].reshape(np.shape(x)) for c in range(4))


@numba.njit(cache=True)
def _advance_kernel(
    state: np.ndarray, xi: np.ndarray, speed: np.ndarray, alt: np.ndarray, dt: float
) -> None:
    """One exact step of the three filters for every vehicle (state (n, 5), unit variance)."""
    for i in range(state.shape[0]):
        l_uv, l_w, _, _ = _scales1(alt[i], 0.0)
        xu = speed[i] * dt / l_uv
        state[i, 0] = math.exp(-xu) * state[i, 0] + math.sqrt(-math.expm1(-2.0 * xu)) * xi[i, 0]
        for col in (1, 3):
            length = l_uv if col == 1 else l_w
            x = speed[i] * dt / length
            e, n11, n21, n22 = _second_order1(x)
            s1 = state[i, col]
            s2 = state[i, col + 1]
            state[i, col] = e * s1 + n11 * xi[i, col]
            state[i, col + 1] = e * (2.0 * x * s1 + s2) + n21 * xi[i, col] + n22 * xi[i, col + 1]


@numba.njit(cache=True)
def _output_kernel(state, alt, mean, w20_mps, calm_e, calm_n, fade, out):
    """The turbulence velocity ENU m/s ``out (n, 3)`` of the unit-variance filter states
    ``state (n, 5)`` at altitudes ``alt (n,)`` m, in the axes of the mean wind ``mean (n, 3)``
    (u_g along its horizontal part, or along ``(calm_e, calm_n)`` where that is calmer than
    0.1 m/s; v_g 90 deg to its left; w_g up), scaled by ``fade (n,)`` (the fluid fraction) and
    zero below ground."""
    for i in range(state.shape[0]):
        _, _, sig_uv, sig_w = _scales1(alt[i], w20_mps)
        ug = sig_uv * state[i, 0]
        vg = sig_uv * (_C15 * state[i, 1] - _S15 * state[i, 2])
        wg = sig_w * (_C15 * state[i, 3] - _S15 * state[i, 4])
        me, mn = mean[i, 0], mean[i, 1]
        norm = math.sqrt(me * me + mn * mn)
        if norm < 0.1:
            ee, en = calm_e, calm_n
        else:
            ee, en = me / norm, mn / norm
        scale = fade[i] if alt[i] >= 0.0 else 0.0
        out[i, 0] = (ug * ee - vg * en) * scale
        out[i, 1] = (ug * en + vg * ee) * scale
        out[i, 2] = wg * scale


class DrydenTurbulence:
    """A mean wind field plus Dryden turbulence, stepped at a fixed ``dt_s``.

    Args:
        mean: the mean wind field (GridWind, a profile, UniformWind, ...).
        w20_mps: mean wind speed at 20 ft (6.1 m), sets the intensities.
        dt_s: the fixed step of the filters; calls at times within one step see the same
            turbulence (so the integrator's sub-steps do not draw noise).
        airspeed_mps: vehicle airspeed V, scalar or (n,); can be overridden per call.
        seed: int or SeedSequence; vehicle i uses its child i.
        direction_from_deg: turbulence axis where the mean wind is calm (< 0.1 m/s).
        min_speed_mps: V is floored here (a hovering vehicle still sees the air move past).

    Call as a WindField: ``field(t_s, pos_enu_m (n, 3)) -> (n, 3)``. Time must not go
    backwards and n must stay the same between calls (vehicles are masked, never removed).
    """

    def __init__(
        self,
        mean: WindField,
        *,
        w20_mps: float,
        dt_s: float,
        airspeed_mps: float | np.ndarray = 10.0,
        seed: int | np.random.SeedSequence = 0,
        direction_from_deg: float = 270.0,
        min_speed_mps: float = 1.0,
        block: int = 256,
    ) -> None:
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        if not (w20_mps >= 0 and math.isfinite(w20_mps)):
            raise ValueError(f"w20_mps must be >= 0, got {w20_mps}")
        self.mean = mean
        self.w20_mps = float(w20_mps)
        self.dt_s = float(dt_s)
        self.airspeed_mps = airspeed_mps
        if not isinstance(seed, np.random.SeedSequence):
            seed = np.random.SeedSequence(seed)
        self._seed = seed
        rad = math.radians(direction_from_deg)
        self._calm_dir = np.array([-math.sin(rad), -math.cos(rad)])
        self.min_speed_mps = float(min_speed_mps)
        self._block = int(block)
        self._step: int | None = None
        self._state: np.ndarray | None = None  # (n, 5): u, v1, v2, w1, w2 (unit variance)
        self._gens: list[np.random.Generator] = []
        self._buf = np.empty((0, 0, 5))
        self._used = 0

    def _generator(self, i: int) -> np.random.Generator:
        s = self._seed
        child = np.random.SeedSequence(
            entropy=s.entropy, spawn_key=(*s.spawn_key, i), pool_size=s.pool_size
        )
        return np.random.Generator(np.random.PCG64(child))

    def _normals(self) -> np.ndarray:
        """The next 5 standard normals of every vehicle's own stream, (n, 5)."""
        if self._used >= self._buf.shape[1]:
            self._buf = np.stack([g.standard_normal((self._block, 5)) for g in self._gens])
            self._used = 0
        out = self._buf[:, self._used]
        self._used += 1
        return out

    def _advance(self, pos: np.ndarray, speed: np.ndarray) -> None:
        assert self._state is not None
        xi = np.ascontiguousarray(self._normals())
        _advance_kernel(self._state, xi, speed, np.ascontiguousarray(pos[:, 2]), self.dt_s)

    def turbulence(
        self, t_s: float, pos_enu_m: np.ndarray, airspeed_mps: float | np.ndarray | None = None
    ) -> np.ndarray:
        """Turbulence velocity ENU m/s (n, 3) at step floor(t_s / dt_s), with the mean it uses."""
        return self._evaluate(t_s, pos_enu_m, airspeed_mps)[1]

    def _evaluate(
        self, t_s: float, pos_enu_m: np.ndarray, airspeed_mps: float | np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        pos = np.ascontiguousarray(pos_enu_m, dtype=np.float64)
        n = pos.shape[0]
        step = math.floor(t_s / self.dt_s + 1e-9)
        v = self.airspeed_mps if airspeed_mps is None else airspeed_mps
        speed = np.maximum(
            np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)), self.min_speed_mps
        ).astype(np.float64)
        if self._state is None:
            self._gens = [self._generator(i) for i in range(n)]
            self._state = np.empty((n, 5))
            self._state[:] = self._normals()  # start in the stationary distribution
            self._step = step
        elif n != self._state.shape[0]:
            raise ValueError(
                f"DrydenTurbulence was started with {self._state.shape[0]} positions, "
                f"called with {n}"
            )
        assert self._step is not None  # set together with the state
        if step < self._step:
            raise ValueError(f"time went backwards: step {step} after step {self._step}")
        while self._step < step:
            self._advance(pos, speed)
            self._step += 1
        mean = np.ascontiguousarray(self.mean(t_s, pos), dtype=np.float64)
        fade = getattr(self.mean, "fluid_fraction", None)
        scale = (np.ascontiguousarray(fade(pos), dtype=np.float64) if fade is not None
                 else np.ones(n))
        turb = np.empty_like(pos)
        _output_kernel(self._state, np.ascontiguousarray(pos[:, 2]), mean, self.w20_mps,
                       float(self._calm_dir[0]), float(self._calm_dir[1]), scale, turb)
        return mean, turb

    def __call__(
        self, t_s: float, pos_enu_m: np.ndarray, airspeed_mps: float | np.ndarray | None = None
    ) -> np.ndarray:
        """Mean wind plus turbulence, ENU m/s (n, 3)."""
        mean, turb = self._evaluate(t_s, pos_enu_m, airspeed_mps)
        return mean + turb


def w20_of(profile_speed_at) -> float:
    """The 20 ft (6.1 m) wind speed of a profile: ``w20_of(profile.speed)``."""
    return float(profile_speed_at(W20_HEIGHT_M))
