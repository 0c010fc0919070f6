"""Sensor simulation on top of a reference trajectory: IMU errors and RTK fixes."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
from jaxtyping import Array, ArrayLike, Float, Key, PRNGKeyArray

from ._earth import ned_to_geodetic_offset
from ._imu import ImuErrors, ImuErrorSpec, simulate_imu_errors
from ._model import RtkObservation
from ._trajectory import AbstractTrajectory, TruthData, simulate_truth

__all__ = [
    "RtkFixes",
    "simulate_rtk",
    "SimulatedDataset",
    "simulate_dataset",
    "RTK_STD",
    "simulate_sensor_draws",
]

RTK_STD = (0.05, 0.05, 0.10)  # paper Sec. 4: N, E, D standard deviations [m]


class RtkFixes(eqx.Module):
    """Simulated RTK fixes at the antenna: times, geodetic position, per-axis NED std [m]."""

    t: Float[ArrayLike, " M"]
    pos: Float[ArrayLike, "M 3"]
    std: Float[ArrayLike, "M 3"]


def simulate_rtk(
    key: PRNGKeyArray,
    truth: TruthData,
    lever_arm,
    rate_hz: float = 1.0,
    std=RTK_STD,
    imu_rate: float | None = None,
) -> RtkFixes:
    """Fixes at ``rate_hz`` (on IMU sample times, from ``t = 1/rate_hz``), white NED noise.

    The noise is drawn in metres in the local NED frame of each fix and mapped to geodetic
    coordinates exactly through that frame's chart. ``imu_rate`` (Hz) is read from
    ``truth.t`` unless given (give it when ``truth`` is traced, e.g. under ``jit``).
    """
    if imu_rate is None:
        imu_rate = 1.0 / float(truth.t[1] - truth.t[0])
    step = int(round(imu_rate / rate_hz))
    if step < 1 or abs(step * rate_hz - imu_rate) > 1e-6 * imu_rate:
        raise ValueError(f"`simulate_rtk(rate_hz={rate_hz})` must divide the IMU rate {imu_rate:g} Hz.")
    idx = jnp.arange(step, truth.t.shape[0], step)
    std = jnp.broadcast_to(jnp.asarray(std, dtype=float), (3,))
    x = jnp.concatenate([truth.pos, truth.vel, truth.quat], axis=1)[idx]
    lever = jnp.asarray(lever_arm, dtype=float)
    noise = jr.normal(key, (idx.shape[0], 3)) * std[None, :]

    def one(xk, nk):
        ant = RtkObservation(lever_arm=lever, ref=xk[0:3]).antenna(xk)
        return ned_to_geodetic_offset(nk, ant)  # the noise in the antenna's own NED chart

    pos = jax.vmap(one)(x, noise)
    return RtkFixes(t=truth.t[idx], pos=pos, std=jnp.broadcast_to(std, pos.shape))


class SimulatedDataset(eqx.Module):
    """Everything a scenario run produces: truth, measured IMU increments, errors, RTK fixes."""

    truth: TruthData
    imu: ImuErrors
    rtk: RtkFixes
    lever_arm: Float[ArrayLike, "3"]


def simulate_dataset(
    key: PRNGKeyArray,
    traj: AbstractTrajectory,
    spec: ImuErrorSpec,
    imu_rate: float = 50.0,
    gnss_rate: float = 1.0,
    lever_arm=(0.0, 0.0, -0.3),
    rtk_std=RTK_STD,
    duration: float | None = None,
    truth: TruthData | None = None,
) -> SimulatedDataset:
    """Simulate one run: exact increments of ``traj``, IMU errors of ``spec``, RTK fixes.

    ``truth`` may be passed to reuse one trajectory integration across many seeds (the
    expensive part is deterministic). Deterministic in ``key``.
    """
    if truth is None:
        truth = simulate_truth(traj, imu_rate, duration=duration)
    imu, rtk = _draw(
        key,
        spec,
        truth,
        jnp.asarray(lever_arm, dtype=float),
        jnp.asarray(rtk_std, dtype=float),
        float(gnss_rate),
        float(imu_rate),
    )
    return SimulatedDataset(truth=truth, imu=imu, rtk=rtk, lever_arm=jnp.asarray(lever_arm, dtype=float))


@eqx.filter_jit
def _draw(key, spec, truth, lever_arm, rtk_std, gnss_rate: float, imu_rate: float):
    """One seed's IMU errors and RTK fixes on ``truth``, as one compiled program."""
    k_imu, k_rtk = jr.split(key)
    dt = jnp.diff(truth.t)
    imu = simulate_imu_errors(k_imu, spec, truth.dtheta, truth.dvel, dt)
    rtk = simulate_rtk(k_rtk, truth, lever_arm, gnss_rate, rtk_std, imu_rate=imu_rate)
    return imu, rtk


def simulate_sensor_draws(
    keys: Key[Array, " R"],
    truth: TruthData,
    spec: ImuErrorSpec,
    imu_rate: float = 50.0,
    gnss_rate: float = 1.0,
    lever_arm=(0.0, 0.0, -0.3),
    rtk_std=RTK_STD,
) -> tuple[ImuErrors, RtkFixes]:
    """Monte-Carlo sensor draws on one truth: the IMU errors and RTK fixes of every key in
    ``keys`` (shape ``(R,)``), vmapped over the keys (one compiled program; leading axis ``R``).
    Draw ``r`` equals :func:`simulate_dataset` with ``keys[r]`` on the same truth."""
    lever = jnp.asarray(lever_arm, dtype=float)
    std = jnp.asarray(rtk_std, dtype=float)
    return _draws(keys, spec, truth, lever, std, float(gnss_rate), float(imu_rate))


@eqx.filter_jit
def _draws(keys, spec, truth, lever_arm, rtk_std, gnss_rate: float, imu_rate: float):
    return jax.vmap(lambda k: _draw(k, spec, truth, lever_arm, rtk_std, gnss_rate, imu_rate))(keys)
