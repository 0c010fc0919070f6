"""Self-checks of the alignment against what the filter later estimates (``jaxnav run``, exit 3).

A static window that was not at rest (a unit handled in place, a car rocked by someone getting
in) gives a wrong gyro bias (the turning is averaged into it) and a wrong tilt, and the run may
still look consistent at the fixes. The filter, once it has seen the fixes, estimates both again:

* **Gyro bias.** The aligned bias ``b_a`` is the filter's prior mean; after the run its estimate
  is ``b_f`` with sigma ``s_f``. Under the model the prior mean decays as ``b_a e^(-t/T)`` and its
  variance goes from ``s_0^2`` to ``s_0^2 e^(-2t/T) + s_gm^2 (1 - e^(-2t/T))`` (first-order
  Gauss-Markov, ``T = corrtime``; Groves 2013, Sec. 14.2.7). The check fails on an axis where
  ``|b_f - b_a e^(-t/T)| > K sqrt(s_prior^2 + s_f^2)``.
* **Tilt.** The levelled roll and pitch are the prior of the filter's attitude at the start. Its
  estimate at ``TILT_CHECK_S`` later is compared with the aligned start attitude carried there by
  the IMU alone (the strapdown of :func:`jaxnav.ins.ins_propagate` from the initial state, with
  the filter's sensor errors at that time): the navigation-frame rotation between the two, less
  its vertical part, is the filter's correction of the initial tilt (plus the gyro-bias error
  times the elapsed time, which enters the limit). The check fails when its norm exceeds
  ``K sqrt(s_0^2 + s_f^2 + (s_bg t)^2)`` with ``s_0`` the larger of the initial roll/pitch sigmas.

``K`` is :data:`ALIGN_SIGMA_FACTOR`.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .. import ins
from .._units import DEG_PER_H
from ..ins import STATE, TANGENT

__all__ = ["alignment_checks", "ALIGN_SIGMA_FACTOR", "TILT_CHECK_S"]

#: The alignment and the filter disagree when they differ by more than this many combined sigmas.
ALIGN_SIGMA_FACTOR = 3.0
#: The tilt is compared this long after the filter start (or at the end of a shorter run) [s].
TILT_CHECK_S = 30.0


def _bias_check(problem, solution):
    from ._run import Check

    si = problem.si
    T = float(si.corrtime)
    t = float(solution.t[-1] - solution.t[0])
    decay = np.exp(-t / T) if T > 0 else 1.0
    b_a = np.asarray(problem.init.gyro_bias, float) * decay
    s0 = np.sqrt(np.diag(np.asarray(problem.P0))[TANGENT.gyro_bias])
    s_prior = np.sqrt(s0**2 * decay**2 + np.asarray(si.gbstd, float) ** 2 * (1 - decay**2))
    b_f = solution.mean[-1, STATE.gyro_bias]
    s_f = solution.sigma[-1, TANGENT.gyro_bias]
    lim = ALIGN_SIGMA_FACTOR * np.sqrt(s_prior**2 + s_f**2)
    diff = np.abs(b_f - b_a)
    ok = bool(np.all(diff <= lim))
    al = problem.alignment
    dh = lambda a: ", ".join(f"{v / DEG_PER_H:.0f}" for v in a)  # noqa: E731
    msg = (
        ""
        if ok
        else (
            f"the gyro bias from the alignment ({dh(problem.init.gyro_bias)} deg/h, axes x, y, z) "
            f"disagrees with the filter's estimate at the end ({dh(b_f)} deg/h) by more than "
            f"{ALIGN_SIGMA_FACTOR:g} sigma ({dh(lim)} deg/h): the static window "
            f"{al.static_start:.2f}-{al.static_end:.2f} s was probably not at rest (alignresttest, "
            "alignmargin, alignminstatic), or initbgstd is too small for this gyro"
        )
    )
    return Check(
        "alignment_gyro_bias",
        ok,
        [float(v / DEG_PER_H) for v in diff],
        f"<= {', '.join(f'{v / DEG_PER_H:.0f}' for v in lim)} deg/h",
        msg,
    )


def _tilt_check(problem, solution):
    from scipy.spatial.transform import Rotation

    from ._run import Check

    w = problem.window
    t_c = min(float(w.t[0]) + TILT_CHECK_S, float(solution.t[-1]))
    k = int(np.searchsorted(solution.t, t_c - 1e-9))
    k = min(k, len(solution.t) - 1)
    n = int(np.searchsorted(w.t, solution.t[k] + 1e-9))
    xf = solution.mean[k]
    x0 = np.array(problem.x0, dtype=float)
    x0[STATE.sensor] = xf[STATE.sensor]  # the sensor errors the filter found
    process = ins.InsProcess(corr_time=jnp.full(4, problem.si.corrtime))
    xs = np.asarray(
        ins.ins_propagate(
            process,
            jnp.asarray(x0),
            jnp.asarray(w.dtheta[:n]),
            jnp.asarray(w.dvel[:n]),
            jnp.asarray(w.dt[:n]),
        )
    )
    C_p = np.asarray(ins.dcm_from_quat(jnp.asarray(xs[-1, STATE.quat])))
    C_f = np.asarray(ins.dcm_from_quat(jnp.asarray(xf[STATE.quat])))
    phi = Rotation.from_matrix(C_f @ C_p.T).as_rotvec()  # navigation frame (N, E, D)
    tilt = float(np.hypot(phi[0], phi[1]))
    P0 = np.diag(np.asarray(problem.P0))
    s0 = float(np.sqrt(max(P0[TANGENT.att][0], P0[TANGENT.att][1])))
    s_f = float(np.hypot(*solution.sigma[k, TANGENT.att][:2]))
    s_bg = float(np.linalg.norm(solution.sigma[k, TANGENT.gyro_bias][:2]))
    dt = float(solution.t[k] - w.t[0])
    lim = ALIGN_SIGMA_FACTOR * float(np.sqrt(s0**2 + s_f**2 + (s_bg * dt) ** 2))
    ok = tilt <= lim
    al = problem.alignment
    msg = (
        ""
        if ok
        else (
            f"the filter corrected the levelled tilt by {np.degrees(tilt):.2f} deg within "
            f"{dt:.0f} s of the start, more than {ALIGN_SIGMA_FACTOR:g} sigma "
            f"({np.degrees(lim):.2f} deg): the static window {al.static_start:.2f}-"
            f"{al.static_end:.2f} s was probably not at rest, or the platform turned before the "
            "start without the gyros seeing it (aligncarrytilt), or initattstd is too small"
        )
    )
    return Check("alignment_tilt", ok, float(np.degrees(tilt)), f"<= {np.degrees(lim):.3g} deg", msg)


def alignment_checks(problem, solution) -> tuple:
    """The checks of the module docstring for an aligned, aided run (``()`` otherwise)."""
    if problem.alignment is None or not problem.aided or solution.sigma is None:
        return ()
    return (_bias_check(problem, solution), _tilt_check(problem, solution))
