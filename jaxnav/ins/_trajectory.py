"""Reference trajectories and their exact IMU increments.

A trajectory gives the NED velocity ``v^n(t)`` and the attitude ``C_b^n(t)`` as smooth closed-form
functions of time; the position follows from ``d[lat, lon, h]/dt = D^-1 v^n`` (paper Eq. 4).
Everything an ideal IMU senses is then derived by automatic differentiation:

* ``f^n = dv^n/dt + (2 w_ie + w_en) x v^n - g``,  ``f^b = C_n^b f^n``;
* ``w_nb^b = vee(C_n^b dC_b^n/dt)``,  ``w_ib^b = w_nb^b + C_n^b (w_ie + w_en)``;

and the position and the increments ``dtheta_k = int w_ib^b dt``, ``dvel_k = int f^b dt`` over
``(t_{k-1}, t_k]`` are integrated together by classical RK4 with several sub-steps per IMU
interval (errors ~1e-12 m and rad: "exact" for every test here). The increments are therefore
consistent with the mechanization of :mod:`jaxnav.ins` up to its own algorithm error.

Scenarios (:func:`scenario`):
* ``circle`` -- the paper's Sec. 4: clockwise uniform circle, radius 100 m, 10 m/s, in a plane
  inclined 30 deg, 400 s, vehicle attitude following the plane (body z along its normal).
* ``uav`` -- a small-UAV flight of the character of Sec. 5 (simulated; the real flight is not
  available): static start, take-off, clockwise then anticlockwise circles, speeds up to
  115 km/h, sideslip episodes up to 48 km/h, descent and landing, 700 s.
* ``static`` -- a stationary, slightly tilted IMU.
"""

from __future__ import annotations

import abc
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ._earth import gravity_ned, omega_en_n, omega_ie_n
from ._rotation import dcm_from_euler, dcm_from_quat, euler_from_dcm, quat_from_dcm
from ._strapdown import _pos_rate

__all__ = [
    "AbstractTrajectory",
    "InclinedCircle",
    "UavFlight",
    "Static",
    "scenario",
    "TruthData",
    "simulate_truth",
    "SCENARIOS",
    "trajectory_summary",
    "euler_output",
]

from .._units import DEG  # noqa: E402
from .._units import STANDARD_GRAVITY as G0  # noqa: E402


class AbstractTrajectory(eqx.Module):
    """``v^n(t)`` and ``C_b^n(t)``, smooth in ``t``; ``origin`` is ``[lat, lon, h]`` at ``t=0``."""

    origin: eqx.AbstractVar[tuple[float, float, float]]
    duration: eqx.AbstractVar[float]

    @abc.abstractmethod
    def vel_ned(self, t):
        """NED velocity [m/s] at time ``t`` [s]."""

    @abc.abstractmethod
    def dcm_bn(self, t):
        """``C_b^n`` at time ``t`` [s]."""

    def gnss_visible(self, t) -> np.ndarray:
        """Whether a GNSS fix is simulated at each time ``t`` [s] (NumPy, not traced): always,
        unless a trajectory says otherwise (a motion definition's visibility column)."""
        return np.ones(np.shape(t), dtype=bool)

    def interval(self, k, dt) -> AbstractTrajectory:
        """The trajectory as seen by the integration of IMU interval ``k`` (``[k dt, (k+1) dt]``).

        A trajectory that is smooth only piecewise, with its pieces on the IMU sample grid
        (:class:`jaxnav.ins.GisMotion`), returns the smooth piece of interval ``k``, so that
        the RK4 stages at the interval's ends see that piece and not its neighbour's."""
        return self


# ---- smooth building blocks (C^2, compact support) -----------------------------------------
def smoothstep(t, t0, width):
    """0 before ``t0``, 1 after ``t0 + width``; ``6x^5 - 15x^4 + 10x^3`` between (C^2).

    Written with ``where`` rather than ``clip``: at a knot hit exactly, ``clip``'s derivative
    splits a tie (1/2), which would corrupt the IMU rates derived by autodiff.
    """
    x = (t - t0) / width
    xi = jnp.where((x > 0.0) & (x < 1.0), x, 0.0)
    return jnp.where(x >= 1.0, 1.0, jnp.where(x <= 0.0, 0.0, xi**3 * (xi * (6.0 * xi - 15.0) + 10.0)))


def smoothstep_integral(t, t0, width):
    """``int_{-inf}^t smoothstep``: ``width (x^6 - 3x^5 + 5x^4/2)`` on the ramp, then linear."""
    x = (t - t0) / width
    xi = jnp.where((x > 0.0) & (x < 1.0), x, 0.0)
    ramp = xi**4 * (xi * (xi - 3.0) + 2.5)
    return width * jnp.where(x >= 1.0, x - 0.5, jnp.where(x <= 0.0, 0.0, ramp))


class InclinedCircle(AbstractTrajectory):
    """Paper Sec. 4: clockwise circle (seen from above) in a plane inclined by ``slope``."""

    origin: tuple[float, float, float] = (28.2 * DEG, 112.9 * DEG, 100.0)
    duration: float = 400.0
    radius: float = 100.0
    speed: float = 10.0
    slope: float = 30.0 * DEG

    def _axes(self):
        e1 = jnp.array([0.0, 1.0, 0.0])  # East: horizontal axis of the plane
        e2 = jnp.array([math.cos(self.slope), 0.0, -math.sin(self.slope)])  # up-slope, north
        return e1, e2

    def vel_ned(self, t):
        e1, e2 = self._axes()
        w = self.speed / self.radius
        # p(t) = R (cos(wt) e2 + sin(wt) e1) - R e2: north-most point at t = 0, heading east.
        return self.speed * (-jnp.sin(w * t) * e2 + jnp.cos(w * t) * e1)

    def dcm_bn(self, t):
        e1, e2 = self._axes()
        x = self.vel_ned(t) / self.speed
        z = jnp.cross(e2, e1)  # plane normal; Down component cos(slope) > 0
        y = jnp.cross(z, x)
        return jnp.stack([x, y, z], axis=1)


class UavFlight(AbstractTrajectory):
    """A small-UAV flight (simulated stand-in for the paper's Sec. 5 flight).

    Speed, course rate, flight-path angle and sideslip are sums of C^2 smooth steps; the course
    is their closed-form integral; roll is that of a coordinated turn ``atan(s chi' / g)``,
    pitch the flight-path angle, yaw the course plus the sideslip angle.
    """

    origin: tuple[float, float, float] = (28.2 * DEG, 112.9 * DEG, 50.0)
    duration: float = 700.0
    course0: float = 30.0 * DEG

    # (time, width, change) of each smooth step
    _SPEED = (
        (20.0, 20.0, 25.0),
        (90.0, 20.0, 5.0),
        (380.0, 20.0, 2.0),
        (585.0, 15.0, -7.0),
        (660.0, 25.0, -25.0),
    )
    _RATE = ((60.0, 10.0, 0.2), (320.0, 15.0, -0.4), (575.0, 10.0, 0.2))  # rad/s
    _GAMMA = (
        (40.0, 8.0, 6.0 * DEG),
        (65.0, 8.0, -6.0 * DEG),
        (600.0, 8.0, -5.0 * DEG),
        (629.0, 10.0, 5.0 * DEG),
    )
    _BETA = (
        (285.0, 8.0, 31.0 * DEG),
        (305.0, 8.0, -31.0 * DEG),
        (450.0, 6.0, -10.0 * DEG),
        (470.0, 6.0, 10.0 * DEG),
    )

    @staticmethod
    def _sum(t, steps):
        return sum(d * smoothstep(t, t0, w) for t0, w, d in steps)

    def _controls(self, t):
        s = self._sum(t, self._SPEED)
        rate = self._sum(t, self._RATE)
        course = self.course0 + sum(d * smoothstep_integral(t, t0, w) for t0, w, d in self._RATE)
        return s, rate, course, self._sum(t, self._GAMMA), self._sum(t, self._BETA)

    def vel_ned(self, t):
        s, _, chi, gamma, _ = self._controls(t)
        return s * jnp.stack([jnp.cos(gamma) * jnp.cos(chi), jnp.cos(gamma) * jnp.sin(chi), -jnp.sin(gamma)])

    def dcm_bn(self, t):
        s, rate, chi, gamma, beta = self._controls(t)
        roll = jnp.arctan(s * rate / G0)
        return dcm_from_euler(jnp.stack([roll, gamma, chi + beta]))


class Static(AbstractTrajectory):
    """A stationary IMU with a fixed attitude ``[roll, pitch, yaw]``."""

    origin: tuple[float, float, float] = (30.5 * DEG, 114.3 * DEG, 20.0)
    duration: float = 600.0
    euler: tuple[float, float, float] = (1.0 * DEG, -2.0 * DEG, 30.0 * DEG)

    def vel_ned(self, t):
        return jnp.zeros(3) * t

    def dcm_bn(self, t):
        return dcm_from_euler(jnp.asarray(self.euler) + 0.0 * t)


SCENARIOS = {"circle": InclinedCircle, "uav": UavFlight, "static": Static}


def scenario(name: str, **kwargs) -> AbstractTrajectory:
    """A scenario trajectory: a built-in by name (``circle``, ``uav`` or ``static``), or a file:
    a motion-definition CSV or a KF-GINS ``.nav`` truth (:func:`jaxnav.ins.load_trajectory`)."""
    if name in SCENARIOS:
        return SCENARIOS[name](**kwargs)
    import os

    if os.path.isfile(name):
        if kwargs:
            raise ValueError(f"scenario({name!r}): a trajectory file takes no keyword arguments.")
        from ._motion import load_trajectory

        return load_trajectory(name)
    raise ValueError(
        f"unknown scenario {name!r}: expected one of {sorted(SCENARIOS)}, or a "
        "motion-definition .csv or KF-GINS .nav file that exists."
    )


class TruthData(eqx.Module):
    """The reference solution at the IMU sample times ``t[0..N]`` and the ideal increments.

    ``dtheta[k-1]``, ``dvel[k-1]`` are the increments over ``(t[k-1], t[k]]`` (rad, m/s).
    """

    t: Float[ArrayLike, " N1"]
    pos: Float[ArrayLike, "N1 3"]
    vel: Float[ArrayLike, "N1 3"]
    quat: Float[ArrayLike, "N1 4"]
    euler: Float[ArrayLike, "N1 3"]
    dtheta: Float[ArrayLike, "N 3"]
    dvel: Float[ArrayLike, "N 3"]


def _imu_rates(traj: AbstractTrajectory, t, pos):
    """Ideal ``(w_ib^b, f^b)`` at time ``t`` and position ``pos``, and ``v^n``."""
    one = jnp.ones_like(t)
    v, dv = jax.jvp(traj.vel_ned, (t,), (one,))
    C, dC = jax.jvp(traj.dcm_bn, (t,), (one,))
    lat, h = pos[0], pos[2]
    w_ie = omega_ie_n(lat)
    w_en = omega_en_n(lat, h, v)
    f_n = dv + jnp.cross(2.0 * w_ie + w_en, v) - gravity_ned(lat, h)
    W = C.T @ dC  # [w_nb^b x]
    w_nb = jnp.stack([W[2, 1], W[0, 2], W[1, 0]])
    return w_nb + C.T @ (w_ie + w_en), C.T @ f_n, v


#: Longest RK4 sub-step [s] of :func:`simulate_truth`'s default (4 sub-steps at 50 Hz).
MAX_SUBSTEP = 1.0 / 200.0


def simulate_truth(
    traj: AbstractTrajectory,
    rate_hz: float = 50.0,
    substeps: int | None = None,
    duration: float | None = None,
) -> TruthData:
    """Integrate the trajectory and its exact IMU increments at ``rate_hz``.

    Args:
        traj: the trajectory.
        rate_hz: IMU sampling rate [Hz].
        substeps: RK4 sub-steps per IMU interval (default: the fewest with sub-steps of at most
            ``MAX_SUBSTEP``: 4 at 50 Hz, 2 at 100 Hz, 1 from 200 Hz).
        duration: seconds to simulate (default: the trajectory's).
    """
    if rate_hz <= 0:
        raise ValueError(f"`simulate_truth(rate_hz=...)` must be > 0; got {rate_hz}.")
    own = getattr(traj, "rate_hz", None)
    if own is not None and abs(own - rate_hz) > 1e-9 * own:
        raise ValueError(
            f"`simulate_truth(rate_hz={rate_hz:g})`: this trajectory was generated "
            f"at {own:g} Hz (gnss-ins-sim semantics depend on the rate); load it "
            f"again with imu_rate={rate_hz:g}."
        )
    duration = traj.duration if duration is None else duration
    if substeps is None:
        substeps = max(1, math.ceil(1.0 / (rate_hz * MAX_SUBSTEP) - 1e-9))
    n = int(round(duration * rate_hz))
    dt = 1.0 / rate_hz
    return _simulate(traj, jnp.asarray(dt), n, substeps)


#: Stage evaluations per vectorised batch (memory bound of :func:`_simulate`).
_BATCH = 16384


@eqx.filter_jit
def _simulate(traj, dt, n: int, substeps: int):
    """Classical RK4 of ``y = (pos, int w_ib^b, int f^b)`` with ``substeps`` steps per interval.

    The IMU rates depend on the position only, never on the integrated increments, so the one
    sequential part is the position: it is integrated first (a cheap scan over the sub-steps,
    with the velocities at the RK4 stage times evaluated in advance, vectorised), then the rates
    at every stage time and stage position are evaluated in vectorised batches and summed with
    the RK4 weights. The result is the coupled RK4's, up to rounding."""
    h = dt / substeps
    m = n * substeps
    j = jnp.arange(m)
    k = j // substeps  # the interval of each sub-step
    t0 = k.astype(float) * dt + (j % substeps).astype(float) * h
    frac = jnp.array([0.0, 0.5, 0.5, 1.0])

    def vel_at(kk, t):
        return traj.interval(kk, dt).vel_ned(t)

    def batched(f, *xs):
        # one vmapped body over fixed batches (padded with the last row; no remainder body)
        size = xs[0].shape[0]
        b = min(_BATCH, size)
        nb = -(-size // b)
        pad = nb * b - size
        xs = [
            jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]).reshape((nb, b) + x.shape[1:]) for x in xs
        ]
        out = jax.lax.map(lambda a: jax.vmap(f)(*a), tuple(xs))
        return out.reshape((nb * b,) + out.shape[2:])[:size]

    # velocities at the stage times t, t + h/2, t + h of every sub-step
    tv = t0[:, None] + h * jnp.array([0.0, 0.5, 1.0])[None, :]
    v3 = batched(vel_at, jnp.repeat(k, 3), tv.reshape(-1)).reshape(m, 3, 3)

    def pos_step(p, vs):
        k1 = _pos_rate(p, vs[0])
        p2 = p + 0.5 * h * k1
        k2 = _pos_rate(p2, vs[1])
        p3 = p + 0.5 * h * k2
        k3 = _pos_rate(p3, vs[1])
        p4 = p + h * k3
        k4 = _pos_rate(p4, vs[2])
        return p + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), jnp.stack([p, p2, p3, p4])

    pos0 = jnp.asarray(traj.origin, dtype=float)
    pos_end, stages = jax.lax.scan(pos_step, pos0, v3)  # stages (m, 4, 3)

    def rates(kk, t, p):
        w, f, _ = _imu_rates(traj.interval(kk, dt), t, p)
        return jnp.concatenate([w, f])

    ts = t0[:, None] + h * frac[None, :]
    wf = batched(rates, jnp.repeat(k, 4), ts.reshape(-1), stages.reshape(-1, 3)).reshape(m, 4, 6)
    inc = h / 6.0 * (wf[:, 0] + 2.0 * wf[:, 1] + 2.0 * wf[:, 2] + wf[:, 3])
    inc = inc.reshape(n, substeps, 6).sum(axis=1)
    pos_grid = stages[::substeps, 0]  # position at each interval's start
    t = jnp.arange(n + 1, dtype=float) * dt
    pos = jnp.concatenate([pos_grid, pos_end[None, :]])
    ys = jnp.concatenate([pos[1:], inc], axis=1)
    vel = jax.vmap(traj.vel_ned)(t)
    C = jax.vmap(traj.dcm_bn)(t)
    return TruthData(
        t=t,
        pos=pos,
        vel=vel,
        quat=jax.vmap(quat_from_dcm)(C),
        euler=jax.vmap(euler_output)(C),
        dtheta=ys[:, 3:6],
        dvel=ys[:, 6:9],
    )


#: Below this ``cos(pitch)`` the Euler output treats the attitude as gimbal-locked.
GIMBAL_LOCK_COS = 1e-9


def euler_output(C):
    """``[roll, pitch, yaw]`` written out for ``C_b^n``, at any attitude.

    Groves Eq. 2.23 (:func:`jaxnav.ins.euler_from_dcm`) away from pitch +-90 deg. At the
    singularity (``cos(pitch) < GIMBAL_LOCK_COS``) only ``yaw -+ roll`` is defined by ``C``; the
    output puts roll = 0 and the whole rotation about the vertical into the yaw,
    ``yaw = atan2(-C[0,1], C[1,1])`` (at pitch = +90 deg ``C[0,1] = sin(roll - yaw)``,
    ``C[1,1] = cos(roll - yaw)``; at -90 deg ``-sin(roll + yaw)``, ``cos(roll + yaw)``). The
    quaternion output is regular everywhere; the Euler angles stay a presentation."""
    e = euler_from_dcm(C)
    cp = jnp.sqrt(C[2, 1] ** 2 + C[2, 2] ** 2)
    locked = cp < GIMBAL_LOCK_COS
    yaw_locked = jnp.arctan2(-C[0, 1], C[1, 1])
    return jnp.stack([jnp.where(locked, 0.0, e[0]), e[1], jnp.where(locked, yaw_locked, e[2])])


@jax.jit
def _summary_numbers(quat, vel, pos):
    C = jax.vmap(dcm_from_quat)(quat)
    v_b = jnp.einsum("tji,tj->ti", C, vel)
    return (
        jnp.max(jnp.linalg.norm(vel, axis=1)),
        jnp.max(jnp.abs(v_b[:, 1])),
        jnp.min(pos[:, 2]),
        jnp.max(pos[:, 2]),
    )


def trajectory_summary(truth: TruthData, traj: AbstractTrajectory | None = None) -> dict:
    """Speed, sideslip and altitude ranges of a simulated truth (for docs and tests); one
    compiled reduction (the attitude is the truth's own quaternion, ``traj`` is not needed)."""
    speed, slip, hmin, hmax = (float(v) for v in _summary_numbers(truth.quat, truth.vel, truth.pos))
    return dict(
        max_speed=speed,
        max_sideslip=slip,
        height_range=(hmin, hmax),
        final_height=float(truth.pos[-1, 2]),
        final_speed=float(np.linalg.norm(truth.vel[-1])),
    )
