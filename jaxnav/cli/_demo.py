"""`jaxnav demo`: a generic nonlinear-filter Monte-Carlo study (no INS).

A vehicle in a coordinated turn whose speed and turn rate are driven by noise that enters
non-additively (the turn-rate noise is scaled by the speed), observed by range and bearing to
a beacon at 10 Hz, with every third observation missing. ``N`` seeds are simulated and filtered
at once with ``jax.vmap``; the table gives each filter's position RMSE (mean over seeds, after
a burn-in), its median over seeds, the average normalised estimation error squared (NEES / n: 1 for a
consistent filter), the mean innovation log-likelihood per update, and how many runs stayed
healthy (no non-finite value or failed factorisation).
This is a demonstration of the generic layer.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np

from .._model import Model
from ..filters import CKF, CKF5, EKF, UKF, run_filter

DT = 0.1
BEACON = jnp.array([40.0, -20.0])


def turn_f(x, w, u):
    """``x = [p_N, p_E, speed, heading]``; ``w = [accel, turn-rate]`` noise; ``u`` unused."""
    del u
    pn, pe, s, th = x
    return jnp.stack(
        [
            pn + DT * s * jnp.cos(th),
            pe + DT * s * jnp.sin(th),
            s + DT * w[0],
            th + DT * (0.2 + w[1] * (1.0 + 0.2 * s)),
        ]
    )


def range_bearing(x):
    d = x[:2] - BEACON
    return jnp.stack([jnp.hypot(d[0], d[1]), jnp.arctan2(d[1], d[0])])


Q = jnp.diag(jnp.array([0.5, 0.05]) ** 2)
R = jnp.diag(jnp.array([0.5, 0.02]) ** 2)
M0 = jnp.array([0.0, 0.0, 8.0, 0.0])
P0 = jnp.diag(jnp.array([2.0, 2.0, 1.0, 0.3]) ** 2)


def simulate(key, T):
    """One ground-truth run and its measurements; has_z drops every third step."""
    k0, kw, kv = jr.split(key, 3)
    x0 = M0 + jnp.sqrt(jnp.diag(P0)) * jr.normal(k0, (4,))
    ws = jr.normal(kw, (T, 2)) * jnp.sqrt(jnp.diag(Q))[None, :]

    def step(x, w):
        x = turn_f(x, w, None)
        return x, x

    _, xs = jax.lax.scan(step, x0, ws)
    zs = jax.vmap(range_bearing)(xs) + jr.normal(kv, (T, 2)) * jnp.sqrt(jnp.diag(R))[None, :]
    has_z = jnp.arange(T) % 3 != 2
    return xs, zs, has_z


FILTERS = {
    "EKF": EKF(),
    "CKF": CKF(),
    "ACKF": CKF(augmented=True),
    "UKF": UKF(),
    "AUKF": UKF(augmented=True),
    "CKF5": CKF5(),
}


def main(runs: int = 64, steps: int = 600, seed: int = 0) -> dict:
    """Run the study and print its table; returns the numbers printed."""
    model = Model(turn_f, range_bearing, Q, R)
    keys = jr.split(jr.key(seed), runs)
    xs, zs, has_z = jax.vmap(lambda k: simulate(k, steps))(keys)
    burn = steps // 5
    print(
        f"jaxnav demo: coordinated turn, non-additive noise, range/bearing at {1 / DT:.0f} Hz "
        f"(1/3 missing), {runs} Monte-Carlo runs x {steps} steps, seed {seed}"
    )
    print(
        f"{'filter':<6} {'pos RMSE [m]':>13} {'median':>7} {'NEES/n':>8} {'loglik/update':>14} "
        f"{'healthy':>8} {'time [s]':>9}"
    )
    out = {}
    for name, filt in FILTERS.items():
        run = jax.jit(
            jax.vmap(lambda z, hz, filt=filt: run_filter(filt, model, M0, P0, z, has_z=hz, throw=False))
        )
        t0 = time.perf_counter()
        res = jax.block_until_ready(run(zs, has_z))
        elapsed = time.perf_counter() - t0
        err = np.asarray(res.mean[:, burn:, :2] - xs[:, burn:, :2])
        rmse = np.sqrt(np.mean(np.sum(err**2, axis=-1), axis=1))
        healthy = np.asarray(jnp.all(res.health == 0, axis=1))
        e = np.asarray(res.mean - xs)[healthy, burn:]
        nees = np.einsum(
            "rti,rti->rt", e, np.linalg.solve(np.asarray(res.cov)[healthy, burn:], e[..., None])[..., 0]
        )
        ll = float(jnp.mean(res.log_likelihood[healthy])) / float(jnp.sum(has_z[0]))
        out[name] = dict(
            rmse=float(np.mean(rmse[healthy])),
            median=float(np.median(rmse[healthy])),
            nees=float(np.mean(nees)) / 4,
            loglik=ll,
            healthy=int(healthy.sum()),
            seconds=elapsed,
        )
        r = out[name]
        print(
            f"{name:<6} {r['rmse']:>13.3f} {r['median']:>7.3f} {r['nees']:>8.2f} {ll:>14.3f} "
            f"{r['healthy']:>5}/{runs:<2} {elapsed:>9.2f}"
        )
    print("RMSE and NEES after the first 20% of each run, over the healthy runs; time includes compilation.")
    return out


def command(args) -> int:
    main(runs=args.runs, steps=args.steps, seed=args.seed)
    return 0
