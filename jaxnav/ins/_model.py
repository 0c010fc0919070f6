"""The paper's 22-state RTK/MIMU model (Sec. 2, Eqs. 4-9) as a process and an observation.

State ``x (22,) = [lat, lon, h, v_N, v_E, v_D, q0..q3, b_g (3), b_a (3), s_g (3), s_a (3)]``
(rad, rad, m, m/s, unit quaternion q_b^n, rad/s, m/s^2, -, -); with a position ``origin``
(``ins_model(..., origin=(lat0, lon0))``) the first two are ``lat - lat0, lon - lon0``
(docs/design.md, "Position origin (float32)"). Noise ``w (18,) = [w_v, w_phi,
w_gb, w_ab, w_gs, w_as]`` with ``Q = diag(ImuErrorSpec.noise_std()**2)``: it enters through the
raw IMU increments (non-additive, Eq. 1-2) and drives the Gauss-Markov states (Eq. 3).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._model import Model, Observation
from ._aids import GnssVelocityObservation, NhcObservation, ZaruObservation
from ._earth import earth_terms, local_earth, local_earth_offsets, radii
from ._imu import ImuErrorSpec, gm_phi
from ._layout import NOISE, NOISE_DIM, STATE, STATE_DIM, TANGENT_DIM
from ._rotation import _matvec, dcm_from_quat, rows
from ._space import InsSpace, _lat, _origin_shift, position_origin
from ._strapdown import RowsOf, strapdown_rows

__all__ = [
    "ImuSample",
    "InsProcess",
    "RtkObservation",
    "STATE_DIM",
    "NOISE_DIM",
    "TANGENT_DIM",
    "imu_samples",
    "ins_propagate",
    "compensate_increments",
    "ins_model",
    "ins_observation",
    "initial_cov",
    "INS_NOISE_SCOPE",
]

#: The Gauss-Markov driving noise changes only the sensor-error states (``Model.noise_scope``).
INS_NOISE_SCOPE = ((NOISE.gm.start, NOISE.gm.stop, STATE.sensor.start, STATE.sensor.stop),)


class ImuSample(eqx.Module):
    """One step's input: the raw (measured) increments of this and the previous sample [rad,
    m/s] and the interval [s]; with a leading time axis ``*T`` for a whole run.

    ``noise_scale`` (optional) multiplies the white IMU noise of the step (``w_v``, ``w_phi``):
    greater than 1 on steps whose increments were not measured but bridged across a gap in the
    data (their motion is only interpolated; docs/design.md). ``None``: 1 everywhere.
    """

    dtheta_prev: Float[ArrayLike, "*T 3"]
    dvel_prev: Float[ArrayLike, "*T 3"]
    dtheta: Float[ArrayLike, "*T 3"]
    dvel: Float[ArrayLike, "*T 3"]
    dt: Float[ArrayLike, "*T"]
    noise_scale: Float[ArrayLike, "*T"] | None = None


def compensate_increments(dtheta, dvel, dt, bg, ba, sg, sa, w_phi=None, w_v=None):
    """Invert Eqs. (1)-(2): ``dtheta = (dtheta~ - b_g dt - w_phi sqrt(dt)) / (1 + s_g)`` etc."""
    sq = jnp.sqrt(dt)
    if w_phi is not None:
        dtheta = dtheta - w_phi * sq
        dvel = dvel - w_v * sq
    return (dtheta - bg * dt) / (1.0 + sg), (dvel - ba * dt) / (1.0 + sa)


class InsProcess(eqx.Module):
    """``f(x, w, u)`` of Eq. (5): compensate the raw increments with the state's sensor errors
    and the noise, mechanize one step, propagate the Gauss-Markov states.

    Attributes:
        corr_time: correlation times ``(4,)`` of ``(b_g, b_a, s_g, s_a)`` [s] (differentiable).
        origin: ``None`` (absolute position) or ``(lat0, lon0)`` [rad]: the state's latitude and
            longitude are offsets from it (:class:`InsSpace`). The mechanization reads the
            latitude only through the Earth terms and never reads the longitude, so the step is
            the same with the Earth terms taken at ``lat0 + (lat - lat0)``. Static.
    """

    corr_time: Float[ArrayLike, "4"]
    origin: tuple[float, float] | None = eqx.field(static=True, default=None, converter=position_origin)

    def __call__(self, x: Float[ArrayLike, "22"], w: Float[ArrayLike, "18"], u: ImuSample):
        if self.origin is None:
            return self._step(x, w, u, earth_terms)
        lat0 = self.origin[0]
        return self._step(x, w, u, lambda dlat, h: earth_terms(lat0 + dlat, h))

    def points(self, X: Float[ArrayLike, "N 22"], W: Float[ArrayLike, "N 18"], u: ImuSample):
        """``f`` at a batch of nearby points (the sigma points): the Earth terms come from one
        expansion about the points' mean latitude and height (:func:`jaxnav.ins.local_earth`),
        which is exact to round-off for points within a few kilometres of each other, and the
        points then need no sines, square roots or divisions for them. The step runs on the
        points' components as rows (``X.T``; :func:`jaxnav.ins.strapdown_rows`), the same
        arithmetic as one point's, vectorised over the points."""
        return self.columns(X.T, W.T, u).T

    def columns(self, X: Float[ArrayLike, "22 N"], W: Float[ArrayLike, "18 N"], u: ImuSample):
        """:meth:`points` with the points as columns (``X (22, N)``, ``W (18, N)`` -> ``(22, N)``;
        ``jaxnav.Model.propagate_columns``): the layout the step computes in, no transposes."""
        ref = jax.lax.stop_gradient(jnp.mean(X[:3], axis=1))
        if self.origin is None:
            return self._step(X, W, u, local_earth(ref[0], ref[2]))
        # Offsets: expand about the mean's absolute latitude, and give the expansion each point's
        # offset from the mean as a difference of offsets (exact in float32).
        terms = local_earth_offsets(self.origin[0] + ref[0], ref[2])
        return self._step(X, W, u, lambda dlat, h: terms(dlat - ref[0], h))

    def _step(self, x, w, u: ImuSample, earth):
        """Eq. (5) for a state ``x (22, *N)`` and noise ``w (18, *N)`` (components on the first
        axis; ``*N`` empty for one state, the points for a batch)."""
        S = STATE
        extra = (1,) * (x.ndim - 1)

        def col(v):  # a per-step input (k,) against the points' trailing axes
            return jnp.reshape(v, jnp.shape(v) + extra)

        bg, ba, sg, sa = x[S.gyro_bias], x[S.accel_bias], x[S.gyro_scale], x[S.accel_scale]
        w_v, w_phi = w[NOISE.vel], w[NOISE.att]
        if u.noise_scale is not None:  # bridged steps: interpolated motion, more noise
            w_v, w_phi = w_v * u.noise_scale, w_phi * u.noise_scale
        dt = u.dt
        dth, dv = compensate_increments(col(u.dtheta), col(u.dvel), dt, bg, ba, sg, sa, w_phi, w_v)
        dth_p, dv_p = compensate_increments(col(u.dtheta_prev), col(u.dvel_prev), dt, bg, ba, sg, sa)

        if x.ndim > 1:  # points: whole arrays into the stages, rows taken inside (no copies)
            vecs = (
                RowsOf(x, S.pos.start, 3),
                RowsOf(x, S.vel.start, 3),
                RowsOf(x, S.quat.start, 4),
                dth_p,
                dv_p,
                dth,
                dv,
            )
        else:  # one state (the EKF's Jacobians): its components, as the single-point step takes them
            vecs = tuple(rows(a) for a in (x[S.pos], x[S.vel], x[S.quat], dth_p, dv_p, dth, dv))
        pos, vel, q = strapdown_rows(*vecs, dt, earth)
        phi = gm_phi(dt, self.corr_time)
        gain = jnp.sqrt(1.0 - phi**2)
        errs = (
            x[S.sensor].reshape((4, 3) + x.shape[1:]) * col(phi)[:, None]
            + w[NOISE.gm].reshape((4, 3) + w.shape[1:]) * col(gain)[:, None]
        )
        return jnp.concatenate([jnp.stack(pos + vel + q), errs.reshape((12,) + x.shape[1:])])


class RtkObservation(eqx.Module):
    """``h(x)`` of Eqs. (7)-(8) in metres: the antenna position ``r_G = r_M + D^-1 C_b^n l^b``
    in a local curvilinear NED chart about ``ref`` ([lat, lon, h]):
    ``[(lat - lat0)(R_M0 + h0), (lon - lon0)(R_N0 + h0) cos lat0, -(h - h0)]``.

    Fixes given as geodetic coordinates are mapped through the same chart (``chart``), so the
    observation is exact; metres keep R well scaled.

    ``origin`` (static; ``None``: absolute): the state's position and ``ref`` are offsets
    ``[lat - lat0, lon - lon0, h]`` from ``(lat0, lon0)`` [rad] (:class:`InsSpace`), and
    ``chart``/``antenna`` take and give positions in that form; the radii are taken at the
    absolute latitudes. :func:`ins_observation` converts an absolute ``ref`` for it.
    """

    lever_arm: Float[ArrayLike, "3"]
    ref: Float[ArrayLike, "3"]
    time_offset: Float[ArrayLike, ""] | None = None
    origin: tuple[float, float] | None = eqx.field(static=True, default=None, converter=position_origin)

    def chart(self, pos: Float[ArrayLike, "3"]) -> Float[ArrayLike, "3"]:
        lat = _lat(self.ref[0], self.origin)
        rm, rn = radii(lat)
        return jnp.stack(
            [
                (pos[0] - self.ref[0]) * (rm + self.ref[2]),
                (pos[1] - self.ref[1]) * (rn + self.ref[2]) * jnp.cos(lat),
                -(pos[2] - self.ref[2]),
            ]
        )

    def antenna(self, x: Float[ArrayLike, " n"]) -> Float[ArrayLike, "3"]:
        """Geodetic antenna position (Eq. 7), in the state's form (offsets with an ``origin``)."""
        pos = x[STATE.pos]
        l_n = _matvec(dcm_from_quat(x[STATE.quat]), self.lever_arm)
        lat = _lat(pos[0], self.origin)
        rm, rn = radii(lat)
        return pos + jnp.stack([l_n[0] / (rm + pos[2]), l_n[1] / ((rn + pos[2]) * jnp.cos(lat)), -l_n[2]])

    def __call__(self, x: Float[ArrayLike, " n"]) -> Float[ArrayLike, "3"]:
        y = self.chart(self.antenna(x))
        if self.time_offset is None:
            return y
        # A time offset tau added to the IMU times: the fix at t sees the state the filter has
        # at t - tau, r(t - tau) ~= r(t) - tau v(t) (first order; the lever arm's rotation
        # over tau is left out). The chart is NED metres, as the velocity.
        return y - self.time_offset * x[STATE.vel]


def imu_samples(dtheta, dvel, dt, noise_scale=None) -> ImuSample:
    """Per-step inputs ``(N,)`` from raw increments: sample ``k`` with its predecessor (the first
    sample is its own predecessor); ``noise_scale (N,)`` optional (:class:`ImuSample`)."""
    dth_p = jnp.concatenate([dtheta[:1], dtheta[:-1]])
    dv_p = jnp.concatenate([dvel[:1], dvel[:-1]])
    return ImuSample(
        dtheta_prev=dth_p, dvel_prev=dv_p, dtheta=dtheta, dvel=dvel, dt=dt, noise_scale=noise_scale
    )


@eqx.filter_jit
def ins_propagate(process: InsProcess, x0: Float[ArrayLike, "22"], dtheta, dvel, dt):
    """Pure inertial navigation with sensor-error compensation from the state (no noise):
    ``x_k = f(x_{k-1}, 0, u_k)`` over all samples; returns ``(N, 22)``."""

    def step(x, u):
        x = process(x, jnp.zeros(NOISE_DIM), u)
        return x, x

    _, xs = jax.lax.scan(step, x0, imu_samples(dtheta, dvel, dt))
    return xs


def ins_observation(
    lever_arm: ArrayLike | tuple,
    ref: ArrayLike | tuple,
    R: ArrayLike | tuple = (0.05, 0.05, 0.10),
    gate: float | None = None,
    gate_reset: int | None = None,
    time_offset: ArrayLike | None = None,
    origin: ArrayLike | tuple | None = None,
) -> Observation:
    """The RTK position fix (Eqs. 7-8) as an :class:`jaxnav.Observation` named ``"position"``:
    :class:`RtkObservation` with the lever arm [m] in the chart of ``ref``; ``R`` a covariance
    ``(3, 3)`` or standard deviations ``(3,)`` [m]; ``gate``/``gate_reset`` as for
    :class:`jaxnav.Observation`; ``time_offset`` [s] a further offset of the IMU times
    (:class:`RtkObservation`; ``None``: none). ``ref`` is absolute ``[lat, lon, h]``; with an
    ``origin`` (:class:`InsSpace`) it is stored as its offsets from it, subtracted here in the
    precision ``ref`` is given in (build the model in float64, then cast it)."""
    R = jnp.asarray(R, dtype=float)
    R = jnp.diag(R**2) if R.ndim == 1 else R
    tau = None if time_offset is None else jnp.asarray(time_offset, dtype=float)
    origin = position_origin(origin)
    ref = jnp.asarray(ref, dtype=float)
    if origin is not None:
        ref = ref - _origin_shift(origin, ref.dtype)
    return Observation(
        RtkObservation(
            lever_arm=jnp.asarray(lever_arm, dtype=float), ref=ref, time_offset=tau, origin=origin
        ),
        R,
        name="position",
        gate=gate,
        gate_reset=gate_reset,
    )


def ins_model(
    spec: ImuErrorSpec,
    lever_arm: ArrayLike | tuple,
    ref: ArrayLike | tuple,
    R: ArrayLike | tuple = (0.05, 0.05, 0.10),
    observations: tuple = (),
    gate: float | None = None,
    gate_reset: int | None = None,
    time_offset: ArrayLike | None = None,
    origin: ArrayLike | tuple | None = None,
) -> Model:
    """The paper's 22-state model as a :class:`jaxnav.Model` on :class:`InsSpace`: process
    :class:`InsProcess` with ``Q = diag(spec.noise_std()^2)`` (Eq. 5, non-additive noise) and
    the RTK position observation (:func:`ins_observation`; per-epoch ``Rs`` override ``R``),
    then ``observations`` (further :class:`jaxnav.Observation` s, applied after it). Declares
    :data:`INS_NOISE_SCOPE`: the Gauss-Markov drivers move only the sensor-error states. With a
    ``gate`` the position observation is gated (it is then ``model.observations[0]``; without,
    it is also ``model.h``/``model.R``). ``time_offset`` [s]: see :class:`RtkObservation`.

    ``origin`` (``None``: absolute positions, the default): ``(lat0, lon0)`` [rad] or a position
    whose height is not used; the state's position is then ``[lat - lat0, lon - lon0, h]`` in
    the process, the space, the RTK observation (``ref`` stays absolute here) and the aids of
    ``observations`` that read the latitude (:class:`GnssVelocityObservation`,
    :class:`ZaruObservation`, :class:`NhcObservation`, given the origin here). What lets float32
    hold the position to the fixes' centimetres; ``x0`` and the estimates convert with
    :func:`to_origin` / :func:`from_origin` (docs/design.md, "Position origin (float32)"). An
    observation of your own that reads the absolute latitude must add ``origin[0]`` itself."""
    origin = position_origin(origin)
    pos = ins_observation(lever_arm, ref, R, gate, gate_reset, time_offset, origin)
    if origin is not None:
        observations = tuple(_with_origin(o, origin) for o in observations)
    process = dict(
        f=InsProcess(corr_time=jnp.asarray(spec.corr_time), origin=origin),
        Q=jnp.diag(spec.noise_std() ** 2),
        space=InsSpace(origin=origin),
        noise_scope=INS_NOISE_SCOPE,
    )
    if gate is None:
        return Model(h=pos.h, R=pos.R, observations=observations, **process)
    return Model(observations=(pos, *observations), **process)


_ORIGIN_AIDS = (GnssVelocityObservation, ZaruObservation, NhcObservation)


def _with_origin(obs: Observation, origin: tuple[float, float]) -> Observation:
    """``obs`` with ``origin`` given to its ``h`` where ``h`` is an aid that reads the latitude
    (``_ORIGIN_AIDS``); an aid that already has another origin is an error."""
    h = obs.h
    if not isinstance(h, _ORIGIN_AIDS):
        return obs
    if h.origin is None:
        return eqx.tree_at(lambda o: o.h, obs, dataclasses.replace(h, origin=origin))
    if h.origin != origin:
        raise ValueError(
            f"ins_model(origin={origin}): observation {obs.name!r} ({type(h).__name__}) was built "
            f"with another position origin {h.origin}; give it origin=None or the same origin."
        )
    return obs


def initial_cov(pos_std, vel_std, att_std, bg_std, ba_std, sg_std, sa_std) -> Array:
    """``P0 (21, 21)`` in the tangent layout (:data:`TANGENT`) from per-axis standard
    deviations (SI, attitude in rad; the attitude spread is used as the navigation-frame
    rotation-vector spread)."""
    parts = [
        jnp.broadcast_to(jnp.asarray(v, dtype=float), (3,))
        for v in (pos_std, vel_std, att_std, bg_std, ba_std, sg_std, sa_std)
    ]
    return jnp.diag(jnp.concatenate(parts) ** 2)
