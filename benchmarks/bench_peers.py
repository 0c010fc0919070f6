"""jaxnav against its peers: dynamax, cuthbert, kalman-py and FilterPy, on three problems.

What is measured
    Three problems, float64, measurements simulated once (seed 0):

    * ``pendulum``: dynamax's pendulum tutorial model (``dt = 0.0125``, ``g = 9.8``,
      ``q_c = 1``, ``r = 0.3``): state ``[angle, rate]``, ``z = sin(angle) + v``.
    * ``rangebearing``: a 2-D constant-velocity target ``[px, py, vx, vy]`` (``dt = 0.1``,
      white-acceleration ``Q``) seen by a range-bearing sensor at the origin.
    * ``linear``: the same constant-velocity target with position fixes: linear-Gaussian, the
      exact Kalman filter (NumPy, ``tests/reference/np_filters.py``) is the ground truth.

    Filters: EKF, UKF (``alpha = 1, beta = 2, kappa = 0``) and CKF on the nonlinear problems
    (the peers' UKF with ``alpha = 1, beta = 0, kappa = 0`` has the cubature rule's points and
    weights, so it is their CKF); the KF on the linear one (jaxnav: :class:`jaxnav.LinearModel`
    and ``jaxnav.KF()``, and the EKF on a generic ``Model`` of the same linear functions).

    Per (problem, filter, T, mode, library): accuracy (max abs difference of the filtered means
    and of the log-likelihood against jaxnav, and against the exact KF on the linear problem);
    compile time (``lower().compile()`` of the jitted filter); per-call time of the filter
    (filtered means and log-likelihood) and of the RTS smoother (smoothed means); the time of
    ``jax.grad`` and ``jax.value_and_grad`` of the negative log-likelihood with respect to a
    noise parameter ``s`` (``Q = s Q_0`` at ``s = 1``). Modes: ``single`` (one run) and
    ``vmap`` (``jax.vmap`` over independent measurement sequences: ``--batch`` runs at
    T = 1,000, ``--batch-long`` at T = 10,000, for memory on a shared host).

    Timing: all libraries' functions of one row are compiled first, then called in alternation,
    ``--rounds`` rounds, each call timed alone; the median (and minimum) per library, and the
    ratio peer / jaxnav of the medians (> 1: the peer is slower). One process, back to back.

    Peers run through their JAX entry points: dynamax's ``extended_kalman_filter``,
    ``unscented_kalman_filter``, their smoothers and ``lgssm_filter``/``lgssm_smoother``;
    kalman-py's JAX backend functions ``_ekf_filter``, ``_ukf_filter``, ``_kalman_filter`` and
    ``_rts_smoother`` (the public ``filter(..., backend="jax")`` adds a host-side check that
    cannot be traced under ``jax.grad``); cuthbert's exact square-root Kalman filter
    (``cuthbert.gaussian.kalman``, sequential scan) on the linear problem; FilterPy's NumPy loops
    (filter only, single run, at most ``--filterpy-T`` steps, reported per call of T steps).
    dynamax conditions on its first measurement before predicting; it gets jaxnav's first
    predicted moments as its prior (computed inside each timed function) so that both run the
    same recursion.

    Nothing is installed: a peer that does not import is skipped with a line saying so
    (``pip install jaxnav[peers]`` installs all four).

How to run
    python benchmarks/bench_peers.py                     # all (tens of minutes on 2 CPUs)
    python benchmarks/bench_peers.py --quick             # smoke test (T = 100, 2 rounds)
    python benchmarks/bench_peers.py --problems linear --T 1000 --merge
    python benchmarks/bench_peers.py --markdown docs/results/peers.md   # table from the JSON
    python benchmarks/bench_peers.py --what grad value_and_grad --merge   # only the gradient rows
    JSON: benchmarks/results/bench_peers.json (``--merge`` keeps the rows not measured again: a
    row is a problem, filter, T, mode, quantity and library).
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # FilterPy's tiny products: one thread

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.append(str(Path(__file__).resolve().parents[1]))  # after PYTHONPATH (an A/B checkout)
from _machine import cpu_model  # noqa: E402

import jaxnav  # noqa: E402  (enables float64)

RESULTS = Path(__file__).resolve().parent / "results" / "bench_peers.json"
PEERS = {"dynamax": "dynamax", "cuthbert": "cuthbert", "kalman-py": "kalman_py", "filterpy": "filterpy"}


def _available():
    out = {}
    for name, mod in PEERS.items():
        try:
            importlib.import_module(mod)
            out[name] = True
        except Exception as e:  # noqa: BLE001  (any import failure: skip the peer)
            print(f"skipping {name}: not importable ({type(e).__name__}: {e})", flush=True)
            out[name] = False
    return out


# ---------------------------------------------------------------- problems
def _cv(dt, q):
    F = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    Q = q * np.array(
        [
            [dt**3 / 3, 0, dt**2 / 2, 0],
            [0, dt**3 / 3, 0, dt**2 / 2],
            [dt**2 / 2, 0, dt, 0],
            [0, dt**2 / 2, 0, dt],
        ]
    )
    return F, Q


def make_problem(name: str, T: int, B: int, seed: int = 0) -> dict:
    """Model functions (jax.numpy, one state ``(n,)``), ``Q0``, ``R``, prior and ``zs (B, T, m)``
    (run 0 is the single run)."""
    rng = np.random.default_rng(seed)
    if name == "pendulum":  # dynamax's "EKF/UKF pendulum" tutorial
        dt, g, q_c, r = 0.0125, 9.8, 1.0, 0.3
        Q0 = q_c * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        R = np.array([[r**2]])

        def f(x):
            return jnp.array([x[0] + x[1] * dt, x[1] - g * jnp.sin(x[0]) * dt])

        def h(x):
            return jnp.array([jnp.sin(x[0])])

        m0, P0 = np.array([np.pi / 2, 0.0]), 0.1 * np.eye(2)
        F = H = None
    elif name == "rangebearing":
        dt = 0.1
        F, Q0 = _cv(dt, 0.5)
        Fj = jnp.asarray(F)
        R = np.diag([0.5**2, 0.01**2])

        def f(x):
            return Fj @ x

        def h(x):
            return jnp.array([jnp.sqrt(x[0] ** 2 + x[1] ** 2), jnp.arctan2(x[1], x[0])])

        m0, P0 = np.array([50.0, 20.0, 1.0, -1.0]), np.diag([1.0, 1.0, 0.1, 0.1])
        H = None
    elif name == "linear":
        dt = 0.1
        F, Q0 = _cv(dt, 0.5)
        H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
        Fj, Hj = jnp.asarray(F), jnp.asarray(H)
        R = 0.5**2 * np.eye(2)

        def f(x):
            return Fj @ x

        def h(x):
            return Hj @ x

        m0, P0 = np.array([50.0, 20.0, 1.0, -1.0]), np.diag([1.0, 1.0, 0.1, 0.1])
    else:
        raise ValueError(name)
    n, m = len(m0), R.shape[0]
    fv = jax.jit(jax.vmap(f))
    hv = jax.jit(jax.vmap(h))
    x = m0 + rng.standard_normal((B, n)) @ np.linalg.cholesky(P0).T
    LQ, LR = np.linalg.cholesky(Q0), np.linalg.cholesky(R)
    zs = np.empty((B, T, m))
    for k in range(T):
        x = np.asarray(fv(x)) + rng.standard_normal((B, n)) @ LQ.T
        zs[:, k] = np.asarray(hv(x)) + rng.standard_normal((B, m)) @ LR.T
    return dict(name=name, f=f, h=h, Q0=Q0, R=R, m0=m0, P0=P0, zs=zs, dt=dt, F=F, H=H)


# ---------------------------------------------------------------- jaxnav
def _jaxnav_filter(kind):
    return {
        "EKF": jaxnav.EKF(),
        "UKF": jaxnav.UKF(alpha=1.0, beta=2.0, kappa=0.0),
        "CKF": jaxnav.CKF(),
    }[kind]


def _jaxnav_model(pb, s):
    f, h = pb["f"], pb["h"]
    return jaxnav.Model(lambda x, w, u: f(x) + w, h, s * pb["Q0"], pb["R"], additive_noise=True)


def _jaxnav_linear(pb, s):
    return jaxnav.LinearModel(pb["F"], pb["H"], s * pb["Q0"], pb["R"])


def jaxnav_fns(pb, kind, lib):
    """``filter(zs) -> (means, ll)``, ``smooth(zs) -> means``, ``nll(s, zs)`` for one jaxnav path:
    ``jaxnav`` (``run_filter`` / ``rts_smoother``, ``throw=False``) or ``jaxnav-learn``
    (``jaxnav.learn.negative_log_likelihood``, the noise-learning loss, chunked checkpoints)."""
    m0, P0 = pb["m0"], pb["P0"]
    if kind == "KF":
        filt, mk = jaxnav.KF(), (lambda s: _jaxnav_linear(pb, s))
    elif kind == "EKF-generic":
        filt, mk = jaxnav.EKF(), (lambda s: _jaxnav_model(pb, s))
    else:
        filt, mk = _jaxnav_filter(kind), (lambda s: _jaxnav_model(pb, s))

    def filt_fn(zs):
        r = jaxnav.run_filter(filt, mk(1.0), m0, P0, zs, throw=False)
        return r.mean, r.log_likelihood

    def smooth_fn(zs):
        return jaxnav.rts_smoother(filt, mk(1.0), m0, P0, zs, throw=False).smoothed.mean

    if lib == "jaxnav-learn":
        import equinox as eqx  # noqa: PLC0415

        from jaxnav.learn import Sequence, negative_log_likelihood  # noqa: PLC0415

        base = mk(1.0)

        def nll(s, zs):
            mf = lambda v: eqx.tree_at(lambda mo: mo.Q, base, v * jnp.asarray(pb["Q0"]))  # noqa: E731
            return negative_log_likelihood(s, mf, filt, Sequence(m0, P0, zs))

        return dict(nll=nll)

    def nll(s, zs):
        return -jaxnav.run_filter(filt, mk(s), m0, P0, zs, throw=False).log_likelihood

    return dict(filter=filt_fn, smooth=smooth_fn, nll=nll)


# ---------------------------------------------------------------- kalman-py
_KPY_RULE = {"UKF": (1.0, 2.0, 0.0), "CKF": (1.0, 0.0, 0.0)}


def kpy_fns(pb, kind):
    from kalman_py.backends import jax_backend as kb  # noqa: PLC0415
    from kalman_py.backends.numpy_backend import sigma_weights  # noqa: PLC0415

    f, h = pb["f"], pb["h"]
    fdt = lambda x, dt: f(x)  # noqa: E731  (kalman-py's f(x, dt))
    R, m0, P0 = (jnp.asarray(pb[k]) for k in ("R", "m0", "P0"))
    Q0 = jnp.asarray(pb["Q0"])
    n = len(pb["m0"])

    if kind in ("KF", "EKF-generic"):
        F, H = jnp.asarray(pb["F"]), jnp.asarray(pb["H"])

        def run(s, zs):
            return kb._kalman_filter(F, H, s * Q0, R, m0, P0, zs, square_root=False)

        def cross(res):
            return jnp.matmul(F, res.covs[:-1])

    elif kind == "EKF":

        def run(s, zs):
            dts = jnp.full(zs.shape[0], pb["dt"])
            return kb._ekf_filter(
                s * Q0,
                R,
                m0,
                P0,
                zs,
                dts,
                f=fdt,
                h=h,
                jac_f=None,
                jac_h=None,
                residual=None,
                square_root=False,
            )

        def cross(res):
            return jnp.matmul(res.transition_jacobians[1:], res.covs[:-1])

    else:
        a, b, k = _KPY_RULE[kind]
        w = sigma_weights(n, a, b, k, np.dtype("float64"))
        wm, wc, gamma = jnp.asarray(w.mean), jnp.asarray(w.cov), jnp.asarray(w.gamma)

        def run(s, zs):
            dts = jnp.full(zs.shape[0], pb["dt"])
            return kb._ukf_filter(
                s * Q0, R, m0, P0, zs, dts, wm, wc, gamma, f=fdt, h=h, residual=None,
                square_root=False, vectorized=False, center_sign=1.0,
            )[0]  # fmt: skip

        def cross(res):
            return res.cross_covariances[1:]

    def filt_fn(zs):
        r = run(1.0, zs)
        return r.means, r.log_likelihood

    def smooth_fn(zs):
        r = run(1.0, zs)
        return kb._rts_smoother(cross(r), r).means

    def nll(s, zs):
        return -run(s, zs).log_likelihood

    return dict(filter=filt_fn, smooth=smooth_fn, nll=nll)


# ---------------------------------------------------------------- dynamax
def dynamax_fns(pb, kind):
    from dynamax.linear_gaussian_ssm import (  # noqa: PLC0415
        ParamsLGSSM,
        ParamsLGSSMDynamics,
        ParamsLGSSMEmissions,
        ParamsLGSSMInitial,
        lgssm_filter,
        lgssm_smoother,
    )
    from dynamax.nonlinear_gaussian_ssm import (  # noqa: PLC0415
        ParamsNLGSSM,
        UKFHyperParams,
        extended_kalman_filter,
        extended_kalman_smoother,
        unscented_kalman_filter,
        unscented_kalman_smoother,
    )

    f, h = pb["f"], pb["h"]
    R, Q0 = jnp.asarray(pb["R"]), jnp.asarray(pb["Q0"])
    jfilt = jaxnav.EKF() if kind in ("KF", "EKF", "EKF-generic") else _jaxnav_filter(kind)

    def prior(s):
        # jaxnav's first prediction (dynamax updates with z_0 before its first predict)
        mo = _jaxnav_model(pb, s)
        mp, Pp, _, _ = jfilt.predict(mo, jnp.asarray(pb["m0"]), jnp.asarray(pb["P0"]), None)
        return mp, Pp

    if kind in ("KF", "EKF-generic"):
        n, m = len(pb["m0"]), R.shape[0]

        def params(s):
            mp, Pp = prior(s)
            return ParamsLGSSM(
                initial=ParamsLGSSMInitial(mean=mp, cov=Pp),
                dynamics=ParamsLGSSMDynamics(
                    weights=jnp.asarray(pb["F"]),
                    bias=jnp.zeros(n),
                    input_weights=jnp.zeros((n, 0)),
                    cov=s * Q0,
                ),
                emissions=ParamsLGSSMEmissions(
                    weights=jnp.asarray(pb["H"]), bias=jnp.zeros(m), input_weights=jnp.zeros((m, 0)), cov=R
                ),
            )

        run = lambda s, zs: lgssm_filter(params(s), zs)  # noqa: E731
        smooth = lambda zs: lgssm_smoother(params(1.0), zs).smoothed_means  # noqa: E731
    else:

        def params(s):
            mp, Pp = prior(s)
            return ParamsNLGSSM(
                initial_mean=mp,
                initial_covariance=Pp,
                dynamics_function=f,
                dynamics_covariance=s * Q0,
                emission_function=h,
                emission_covariance=R,
            )

        if kind == "EKF":
            run = lambda s, zs: extended_kalman_filter(params(s), zs)  # noqa: E731
            smooth = lambda zs: extended_kalman_smoother(params(1.0), zs).smoothed_means  # noqa: E731
        else:
            hp = UKFHyperParams(*_KPY_RULE[kind])
            run = lambda s, zs: unscented_kalman_filter(params(s), zs, hp)  # noqa: E731
            smooth = lambda zs: unscented_kalman_smoother(params(1.0), zs, hp).smoothed_means  # noqa: E731

    def filt_fn(zs):
        r = run(1.0, zs)
        return r.filtered_means, r.marginal_loglik

    return dict(filter=filt_fn, smooth=smooth, nll=lambda s, zs: -run(s, zs).marginal_loglik)


# ---------------------------------------------------------------- cuthbert
def cuthbert_fns(pb, kind):
    if kind not in ("KF", "EKF-generic"):
        return None
    import cuthbert  # noqa: PLC0415

    F, H = jnp.asarray(pb["F"]), jnp.asarray(pb["H"])
    chol_R = jnp.linalg.cholesky(jnp.asarray(pb["R"]))
    LQ0 = jnp.linalg.cholesky(jnp.asarray(pb["Q0"]))
    n, m = F.shape[0], H.shape[0]

    def build(s, zs):
        kf = cuthbert.gaussian.kalman.build_filter(
            m0=jnp.asarray(pb["m0"]),
            chol_P0=jnp.linalg.cholesky(jnp.asarray(pb["P0"])),
            get_dynamics_params=lambda t: (F, jnp.zeros(n), jnp.sqrt(s) * LQ0),
            get_observation_params=lambda t: (H, jnp.zeros(m), chol_R, zs[t]),
        )
        return kf, jnp.arange(zs.shape[0])

    def run(s, zs):
        kf, inputs = build(s, zs)
        return cuthbert.filter(kf, inputs, kf.init_prepare())

    def filt_fn(zs):
        st = run(1.0, zs)
        return st.mean[1:], st.log_normalizing_constant[-1]

    def smooth_fn(zs):
        kf, inputs = build(1.0, zs)
        states = cuthbert.filter(kf, inputs, kf.init_prepare())
        sm = cuthbert.gaussian.kalman.build_smoother(lambda t: (F, jnp.zeros(n), LQ0))
        return cuthbert.smoother(sm, states, inputs).mean[1:]

    return dict(filter=filt_fn, smooth=smooth_fn, nll=lambda s, zs: -run(s, zs).log_normalizing_constant[-1])


# ---------------------------------------------------------------- FilterPy (NumPy)
def filterpy_run(pb, kind, zs_np):
    """Filtered means and log-likelihood of FilterPy's loop (predict, then update)."""
    from filterpy.kalman import (  # noqa: PLC0415
        KalmanFilter,
        MerweScaledSigmaPoints,
        UnscentedKalmanFilter,
    )

    n, m = len(pb["m0"]), pb["R"].shape[0]
    f_np = lambda x: np.asarray(pb["f"](x))  # noqa: E731
    h_np = lambda x: np.asarray(pb["h"](x))  # noqa: E731
    T = zs_np.shape[0]
    out, ll = np.empty((T, n)), 0.0
    if kind in ("KF", "EKF-generic"):
        kf = KalmanFilter(n, m)
        kf.F, kf.H = pb["F"].copy(), pb["H"].copy()
    elif kind == "EKF":
        return None  # FilterPy's EKF takes user Jacobians; not a like-for-like autodiff EKF
    else:
        a, b, k = _KPY_RULE[kind]
        kf = UnscentedKalmanFilter(
            n, m, pb["dt"], lambda x: h_np(x), lambda x, dt: f_np(x), MerweScaledSigmaPoints(n, a, b, k)
        )
    kf.x, kf.P, kf.Q, kf.R = pb["m0"].copy(), pb["P0"].copy(), pb["Q0"].copy(), pb["R"].copy()
    for t in range(T):
        kf.predict()
        kf.update(zs_np[t])
        out[t] = kf.x
        ll += float(kf.log_likelihood)
    return out, ll


# ---------------------------------------------------------------- exact KF (NumPy)
def exact_kf(pb, zs_np):
    from tests.reference import np_filters  # noqa: PLC0415

    means, _, ll = np_filters.run_kf(
        pb["F"], pb["Q0"], pb["H"], pb["R"], pb["m0"], pb["P0"], zs_np, np.ones(zs_np.shape[0], bool)
    )
    return means, ll


# ---------------------------------------------------------------- timing
def _timed_set(fns: dict, args_: tuple, rounds: int) -> dict:
    """Compile every function, then ``rounds`` alternating timed calls; per name the compile
    time and the median and minimum of the calls (seconds)."""
    out, compiled = {}, {}
    for name, fn in fns.items():
        t0 = time.perf_counter()
        c = jax.jit(fn).lower(*args_).compile()
        out[name] = dict(compile_s=time.perf_counter() - t0)
        jax.block_until_ready(c(*args_))
        compiled[name] = c
    for name in fns:  # one untimed round after all compiles
        jax.block_until_ready(compiled[name](*args_))
    times = {k: [] for k in fns}
    for r in range(rounds):
        names = list(fns) if r % 2 == 0 else list(reversed(fns))
        for name in names:
            t0 = time.perf_counter()
            jax.block_until_ready(compiled[name](*args_))
            times[name].append(time.perf_counter() - t0)
    for name, ts in times.items():
        out[name].update(median_s=statistics.median(ts), min_s=min(ts), rounds=len(ts))
    return out


FILTERS = {
    "pendulum": ("EKF", "UKF", "CKF"),
    "rangebearing": ("EKF", "UKF", "CKF"),
    "linear": ("KF", "EKF-generic"),
}


def bench(args, have, rows, checks):
    for pname in args.problems:
        for T in args.T:
            B = args.batch if T <= 1000 else args.batch_long
            pb = make_problem(pname, T, max(B, 1))
            zs1, zsB = jnp.asarray(pb["zs"][0]), jnp.asarray(pb["zs"][:B])
            for kind in FILTERS[pname]:
                if args.filters and kind not in args.filters:
                    continue
                libs = {"jaxnav": jaxnav_fns(pb, kind, "jaxnav")}
                if args.learn and kind not in ("EKF-generic",):
                    libs["jaxnav-learn"] = jaxnav_fns(pb, kind, "jaxnav-learn")
                if have["kalman-py"]:
                    libs["kalman-py"] = kpy_fns(pb, kind)
                if have["dynamax"]:
                    libs["dynamax"] = dynamax_fns(pb, kind)
                if have["cuthbert"]:
                    c = cuthbert_fns(pb, kind)
                    if c is not None:
                        libs["cuthbert"] = c
                libs = {k: v for k, v in libs.items() if k in args.libs or k == "jaxnav"}
                # accuracy (single run)
                truth = exact_kf(pb, np.asarray(zs1)) if pname == "linear" else None
                acc_libs = {k: v for k, v in libs.items() if "filter" in v}
                for lib, fns in acc_libs.items():
                    # compile time first: a later compile of the same computation hits JAX's cache
                    t0 = time.perf_counter()
                    exe = jax.jit(fns["filter"]).lower(zs1).compile()
                    compile_s = time.perf_counter() - t0
                    mm_, ll_ = (np.asarray(a) for a in exe(zs1))
                    if lib == "jaxnav":  # the first
                        ref_m, ref_ll = mm_, ll_
                    c = dict(problem=pname, filter=kind, T=T, library=lib, compile_s=compile_s)
                    c["max_abs_mean_vs_jaxnav"] = float(np.max(np.abs(mm_ - ref_m)))
                    c["abs_ll_vs_jaxnav"] = float(abs(ll_ - ref_ll))
                    if truth is not None:
                        c["max_abs_mean_vs_exact"] = float(np.max(np.abs(mm_ - truth[0])))
                        c["abs_ll_vs_exact"] = float(abs(ll_ - truth[1]))
                    checks.append(c)
                    txt = ", ".join(f"{k} {v:.2e}" for k, v in c.items() if k.startswith(("max", "abs")))
                    print(f"  check {pname} {kind} T={T} {lib}: {txt}", flush=True)
                if have["filterpy"] and "filterpy" in args.libs and T <= args.filterpy_T:
                    t0 = time.perf_counter()
                    fp = filterpy_run(pb, kind, np.asarray(zs1))
                    if fp is not None:
                        el = time.perf_counter() - t0
                        c = dict(problem=pname, filter=kind, T=T, library="filterpy")
                        c["max_abs_mean_vs_jaxnav"] = float(np.max(np.abs(fp[0] - ref_m)))
                        c["abs_ll_vs_jaxnav"] = float(abs(fp[1] - ref_ll))
                        if truth is not None:
                            c["max_abs_mean_vs_exact"] = float(np.max(np.abs(fp[0] - truth[0])))
                            c["abs_ll_vs_exact"] = float(abs(fp[1] - truth[1]))
                        checks.append(c)
                        d = c["max_abs_mean_vs_jaxnav"]
                        print(f"  check {pname} {kind} T={T} filterpy: mean {d:.2e}")
                        rows.append(
                            dict(problem=pname, filter=kind, T=T, mode="single", batch=1, what="filter")
                            | dict(library="filterpy", median_s=el, min_s=el, rounds=1, compile_s=None)
                        )
                # timings
                for mode in args.modes:
                    zs = zs1 if mode == "single" else zsB
                    wrap = (lambda g: g) if mode == "single" else (lambda g: jax.vmap(g))
                    wrap_s = (lambda g: g) if mode == "single" else (lambda g: jax.vmap(g, in_axes=(None, 0)))
                    for what in args.what:
                        fns = {}
                        for lib, lf in libs.items():
                            if what in ("filter", "smooth") and what in lf:
                                fns[lib] = wrap(lf[what])
                            elif what == "grad":
                                fns[lib] = wrap_s(jax.grad(lf["nll"]))
                            elif what == "value_and_grad":
                                fns[lib] = wrap_s(jax.value_and_grad(lf["nll"]))
                        if not fns:
                            continue
                        a = (zs,) if what in ("filter", "smooth") else (jnp.asarray(1.0), zs)
                        res = _timed_set(fns, a, args.rounds)
                        base = res["jaxnav"]["median_s"]
                        for lib, r in res.items():
                            row = dict(problem=pname, filter=kind, T=T, mode=mode)
                            row |= dict(batch=B if mode == "vmap" else 1, what=what, library=lib, **r)
                            row |= dict(ratio_vs_jaxnav=r["median_s"] / base)
                            rows.append(row)
                        print(f"  {pname:12s} {kind:11s} T={T:5d} {mode:6s} {what:14s} " + "  ".join(
                            f"{lib} {1e3 * r['median_s']:.2f} ms (x{r['median_s'] / base:.2f})"
                            for lib, r in res.items()), flush=True)  # fmt: skip


# ---------------------------------------------------------------- Markdown
def _key4(r):
    return (r["problem"], r["filter"], r["T"], r.get("mode", "single"))


def _fmt_ms(s):
    return "" if s is None else (f"{1e3 * s:.3g}" if s < 1 else f"{1e3 * s:.0f}")


def markdown(data: dict) -> str:
    rows, checks = data["results"], data["checks"]
    m = data["machine"]
    lines = [
        "# jaxnav against its peers",
        "",
        "Generated by `benchmarks/bench_peers.py` from `benchmarks/results/bench_peers.json`; "
        "do not edit by hand. Regenerate with",
        "",
        "```",
        f"{data['command']}",
        "python benchmarks/bench_peers.py --markdown docs/results/peers.md",
        "```",
        "",
        f"Machine: {m.get('cpu_model')}, {m.get('cpu_count')} logical CPUs, shared with other work "
        f"(load average at the start {data.get('load_start')}, at the end {data.get('load_end')}); "
        f"jax {m.get('jax')}, float64, on CPU. Versions: "
        + ", ".join(f"{k} {v}" for k, v in data.get("versions", {}).items())
        + ". Times are medians of alternating calls in one process "
        f"({data['settings']['rounds']} rounds per row); `x` is the median over jaxnav's median in the "
        "same row (> 1: slower than jaxnav), `min x` the same for the fastest calls (less sensitive "
        "to the other work on the host). Compare the ratios, not the absolute times.",
        "",
        "Peers run through their JAX functions: dynamax's `extended_kalman_filter`, "
        "`unscented_kalman_filter`, `lgssm_filter` and smoothers; kalman-py's JAX-backend "
        "`_ekf_filter`, `_ukf_filter`, `_kalman_filter` and `_rts_smoother`; cuthbert's exact "
        "square-root Kalman filter (linear problem only); FilterPy's NumPy loop (filter, single "
        "run, no gradient). The CKF rows of the peers are their UKF with alpha = 1, beta = 0, "
        "kappa = 0 (the cubature points and weights). `jaxnav-learn` is "
        "`jaxnav.learn.negative_log_likelihood` (checkpointed chunks of 200 steps, the "
        "noise-learning loss).",
        "",
        "## Accuracy",
        "",
        "| problem | filter | T | library | max abs mean diff vs jaxnav | abs log-lik diff vs jaxnav "
        "| vs exact KF (mean, log-lik) |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in checks:
        ex = ""
        if "max_abs_mean_vs_exact" in c:
            ex = f"{c['max_abs_mean_vs_exact']:.1e}, {c['abs_ll_vs_exact']:.1e}"
        lines.append(
            f"| {c['problem']} | {c['filter']} | {c['T']} | {c['library']} | "
            f"{c['max_abs_mean_vs_jaxnav']:.1e} | {c['abs_ll_vs_jaxnav']:.1e} | {ex} |"
        )
    libs = []
    for r in rows:
        if r["library"] not in libs:
            libs.append(r["library"])

    def time_cell(r, sel, k):
        if r["library"] == "jaxnav" or r.get("ratio_vs_jaxnav") is None:
            return _fmt_ms(r["median_s"])
        base = next(b for b in sel if _key4(b) == k and b["library"] == "jaxnav")
        rmin = r["min_s"] / base["min_s"]
        return f"{_fmt_ms(r['median_s'])} (x{r['ratio_vs_jaxnav']:.2f}; min x{rmin:.2f})"

    for what, title in (
        ("filter", "Filter, per call (ms)"),
        ("smooth", "RTS smoother, per call (ms)"),
        ("grad", "`jax.grad` of the negative log-likelihood w.r.t. the noise scale (ms)"),
        ("value_and_grad", "`jax.value_and_grad` of the negative log-likelihood (ms)"),
    ):
        _mode_table(lines, title, [r for r in rows if r["what"] == what], libs, time_cell)
    for what, title in (
        ("grad", "Compile time of the `jax.grad` programs (s, `lower().compile()`)"),
        ("value_and_grad", "Compile time of the `jax.value_and_grad` programs (s, `lower().compile()`)"),
    ):
        sel = [r for r in rows if r["what"] == what and r.get("compile_s") is not None]
        _mode_table(lines, title, sel, libs, lambda r, sel, k: f"{r['compile_s']:.2f}")
    sel = [c for c in checks if c.get("compile_s") is not None]
    if sel:
        present = [lib for lib in libs if any(r["library"] == lib for r in sel)]
        lines += ["", "## Compile time of the filter (s, `lower().compile()`, single run, first compile)", ""]
        lines += ["| problem | filter | T | " + " | ".join(present) + " |", "|---" * (3 + len(present)) + "|"]
        keys = []
        for r in sel:
            if (r["problem"], r["filter"], r["T"]) not in keys:
                keys.append((r["problem"], r["filter"], r["T"]))
        for k in keys:
            cells = []
            for lib in present:
                r = next((r for r in sel if _key4(r)[:3] == k and r["library"] == lib), None)
                cells.append("" if r is None else f"{r['compile_s']:.2f}")
            lines.append(f"| {k[0]} | {k[1]} | {k[2]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _mode_table(lines: list, title: str, sel: list, libs: list, cell) -> None:
    """Append a table of ``sel`` (rows of one quantity): a line per (problem, filter, T, mode), a
    column per library present, ``cell(row, sel, key)`` in each."""
    if not sel:
        return
    present = [lib for lib in libs if any(r["library"] == lib for r in sel)]
    lines += ["", f"## {title}", "", "| problem | filter | T | mode | " + " | ".join(present) + " |"]
    lines.append("|---" * (4 + len(present)) + "|")
    keys = []
    for r in sel:
        if _key4(r) not in keys:
            keys.append(_key4(r))
    for k in keys:
        cells = []
        for lib in present:
            r = next((r for r in sel if _key4(r) == k and r["library"] == lib), None)
            cells.append("" if r is None else cell(r, sel, k))
        batch = max(r.get("batch", 1) for r in sel if _key4(r) == k)
        mode = k[3] if k[3] == "single" else f"vmap {batch}"
        lines.append(f"| {k[0]} | {k[1]} | {k[2]} | {mode} | " + " | ".join(cells) + " |")


def _versions(have):
    import importlib.metadata as md  # noqa: PLC0415

    out = {"jaxnav": jaxnav.__version__}
    for name, ok in have.items():
        if ok:
            out[name] = md.version(name)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--problems", nargs="+", default=["pendulum", "rangebearing", "linear"])
    ap.add_argument("--filters", nargs="+", default=None, help="default: all of each problem")
    ap.add_argument("--libs", nargs="+", default=["jaxnav", "jaxnav-learn", *PEERS])
    ap.add_argument("--T", nargs="+", type=int, default=[1000, 10000])
    ap.add_argument("--modes", nargs="+", default=["single", "vmap"])
    ap.add_argument("--what", nargs="+", default=["filter", "smooth", "grad", "value_and_grad"])
    ap.add_argument("--batch", type=int, default=256, help="vmapped runs at T <= 1000")
    ap.add_argument("--batch-long", type=int, default=16, help="vmapped runs at T > 1000")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--filterpy-T", type=int, default=1000)
    ap.add_argument("--no-learn", dest="learn", action="store_false", help="no jaxnav-learn rows")
    ap.add_argument("--quick", action="store_true", help="T = 100, batch 8, 2 rounds")
    ap.add_argument(
        "--merge",
        action="store_true",
        help="keep the JSON's rows (problem, filter, T, mode, what, library) not measured again",
    )
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--markdown", type=Path, default=None, help="write the table of --out and exit")
    args = ap.parse_args()
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(markdown(json.loads(args.out.read_text())))
        print(f"wrote {args.markdown}")
        return
    if args.quick:
        args.T, args.batch, args.batch_long, args.rounds = [100], 8, 8, 2
    have = _available()
    load0 = os.getloadavg()
    rows, checks = [], []
    t0 = time.perf_counter()
    bench(args, have, rows, checks)
    # a row is (problem, filter, T, mode, what, library): --merge replaces only what was measured
    row_key = lambda r: (*_key4(r), r["what"], r["library"])  # noqa: E731
    new_rows = {row_key(r) for r in rows}
    new_checks = {(c["problem"], c["filter"], c["T"], c["library"]) for c in checks}
    if args.merge and args.out.exists():
        old = json.loads(args.out.read_text())
        rows = [r for r in old["results"] if row_key(r) not in new_rows] + rows
        checks = [
            c for c in old["checks"] if (c["problem"], c["filter"], c["T"], c["library"]) not in new_checks
        ] + checks
    out = dict(
        benchmark="bench_peers",
        date=datetime.datetime.now().isoformat(timespec="seconds"),
        command="python " + " ".join(["benchmarks/bench_peers.py", *sys.argv[1:]]),
        machine=dict(
            cpu_model=cpu_model(),
            cpu_count=os.cpu_count(),
            platform=platform.platform(),
            python=platform.python_version(),
            jax=jax.__version__,
            devices=[str(d) for d in jax.devices()],
        ),
        versions=_versions(have),
        load_start=[round(x, 2) for x in load0],
        load_end=[round(x, 2) for x in os.getloadavg()],
        settings=dict(
            rounds=args.rounds, batch=args.batch, batch_long=args.batch_long, filterpy_T=args.filterpy_T
        ),
        elapsed_s=time.perf_counter() - t0,
        results=rows,
        checks=checks,
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out} ({out['elapsed_s']:.0f} s)")


if __name__ == "__main__":
    main()
