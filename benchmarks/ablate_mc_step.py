"""Where the time of one Monte-Carlo step goes, by removal: ``run_mc``'s chunk function with one
part of the sigma-point predict replaced by a stand-in of the same shapes, A/B in one process.

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``; the circle study, no
    burn-in) for ``--filters`` (sigma-point filters), traced once as jaxnav runs it and once per
    part of ``--parts`` with that part replaced by a cheap stand-in that keeps its shapes and
    its data dependence (so XLA cannot drop what feeds it), and once with all of them replaced:

    * ``points``: ``InsSpace.retract_columns`` (the points ``m [+] L xi``) -> ``x + dX``;
    * ``strapdown``: ``InsProcess._step`` (compensation, mechanization, Gauss-Markov states at
      the points) -> a scaled copy of the state;
    * ``mean``: the mean of ``InsSpace.mean_difference_columns`` (chart position, Newton
      quaternion mean) -> the first point (the deviations then from ``difference_columns``);
    * ``difference``: its deviations (the attitude from the mean's logarithms) -> ``Y - m`` in
      the first 21 components;
    * ``covariance``: ``jaxnav.filters._filters._weighted_gram`` -> its diagonal only;
    * ``cholesky``: the filters' Cholesky factorisations -> a scaled copy of the matrix;
    * ``update``: the sigma-point update (1 Hz) -> the prior unchanged.

    With ``--stages``, the variants are instead the step with one group of its stages
    (``jaxnav._staging.stage``) inlined, named by a part of the staged function's qualified name
    (:data:`STAGES`): whether a stage's boundary pays for itself (these variants compute the
    right numbers; their metrics differ from jaxnav's by round-off).

    The variants' calls are interleaved (``_ab.interleaved``); per variant the median and minimum
    us per run-step and the time the part takes, full minus variant. THE NUMERICS OF THE
    VARIANTS ARE WRONG ON PURPOSE (a timing decomposition only; their metrics are not compared).
    Removals interact (a part's inputs may still be computed for another), so the parts need
    not add up to the whole; ``all`` gives what remains without every part.

How to run
    python benchmarks/ablate_mc_step.py                     # ACKF, 32 runs on 4 devices, 10 s
    python benchmarks/ablate_mc_step.py --parts strapdown,mean --repeats 9
    python benchmarks/ablate_mc_step.py --stages --repeats 7 --out benchmarks/results/ablate_stages.json
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import _ab

RESULTS = Path(__file__).resolve().parent / "results" / "ablate_mc_step.json"
PARTS = ("points", "strapdown", "mean", "difference", "covariance", "cholesky", "update")
# The stages of the step by (a part of) their functions' qualified names: the strapdown's (two of
# its three Earth-term stages share one name, the first is e_start), the retraction's two, the
# mean's two (the predict's deviations call no stage of their own).
STAGES = (
    "strapdown_rows.<locals>.<lambda>",
    "e_start",
    "half_step",
    "mid_rates",
    "velocity",
    "lat_predictor",
    "lat_lon",
    "rotations",
    "nav_rotation",
    "body_rotation",
    "_rrotvec_to_quat",
    "retract_columns",
    "_newton_quaternion_mean.<locals>",
    "_log_and_jacobian_coeff",
)


@contextlib.contextmanager
def _inlined(names=()):
    """Inside the block, the stages whose function's qualified name contains one of ``names``
    are inlined (``fn(*args)`` instead of :func:`jaxnav._staging.stage`)."""
    from jaxnav.ins import _space, _strapdown

    staged = _strapdown.stage

    def stage(fn, *args):
        if any(n in getattr(fn, "__qualname__", "") for n in names):
            return fn(*args)
        return staged(fn, *args)

    _strapdown.stage = _space.stage = stage
    try:
        yield
    finally:
        _strapdown.stage = _space.stage = staged


@contextlib.contextmanager
def _without(parts=()):
    """Inside the block, the parts of ``parts`` are replaced by their stand-ins (module
    docstring); read when the chunk function is traced."""
    import jax.numpy as jnp

    from jaxnav.filters import _filters
    from jaxnav.ins import _model, _space

    saved = [
        (_space.InsSpace, "retract_columns"),
        (_model.InsProcess, "_step"),
        (_space.InsSpace, "mean_difference_columns"),
        (_filters, "_weighted_gram"),
        (_filters, "cholesky"),
        (_filters.SigmaPointFilter, "update"),
    ]
    saved = [(obj, name, getattr(obj, name)) for obj, name in saved]

    def step(self, x, w, u, earth):
        pad = ((0, x.shape[0] - w.shape[0]),) + ((0, 0),) * (w.ndim - 1)
        return x * (1.0 + 1e-9) + 1e-12 * jnp.pad(w, pad)

    def update(self, model, obs, m, P, cache, z, R):
        return m, P, z * 0.0, R, jnp.sum(z) * 0.0, jnp.sum(z) * 0.0, jnp.array(True)

    # The predict takes the mean and the deviations from one call (mean_difference_columns);
    # the stand-ins replace one of the two, or both.
    def cheap_mean(X, w):
        return X[:, 0] + 1e-12 * w[0]

    def cheap_difference(X, m):
        return X[:21] - m[:21, None]

    def mean_only(self, X, w):  # the mean replaced, the deviations exact from it
        m = cheap_mean(X, w)
        return m, self.difference_columns(X, m)

    def difference_only(self, X, w):  # the deviations replaced, the mean exact
        if "mean" in parts:
            m = cheap_mean(X, w)
        else:
            m = self.mean_columns(X, w)
        return m, cheap_difference(X, m)

    stand_ins = dict(
        points=(
            _space.InsSpace,
            "retract_columns",
            lambda self, x, dX: x[:, None] + jnp.pad(dX, ((0, x.shape[0] - dX.shape[0]), (0, 0))),
        ),
        strapdown=(_model.InsProcess, "_step", step),
        mean=(_space.InsSpace, "mean_difference_columns", mean_only),
        difference=(_space.InsSpace, "mean_difference_columns", difference_only),
        covariance=(_filters, "_weighted_gram", lambda dY, wc: jnp.diag((dY * dY) @ wc)),
        cholesky=(_filters, "cholesky", lambda P: (P * 0.1, jnp.array(True))),
        update=(_filters.SigmaPointFilter, "update", update),
    )
    try:
        for p in sorted(parts, key=lambda p: p == "difference"):  # difference last: it reads "mean"
            obj, name, fn = stand_ins[p]
            setattr(obj, name, fn)
        yield
    finally:
        for obj, name, fn in saved:
            setattr(obj, name, fn)


def main() -> None:
    def extra(ap):
        ap.add_argument("--parts", default=",".join(PARTS), help="parts to remove one at a time (and all)")
        ap.add_argument("--stages", action="store_true", help="inline each group of stages instead")

    args = _ab.cli(__doc__.split("\n")[0], "ackf", RESULTS, extra=extra)

    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    bad = sorted(set(parts) - set(PARTS))
    if bad:
        raise SystemExit(f"--parts: unknown {bad}; choose from {', '.join(PARTS)}")
    if args.stages:
        variants = {"full": _inlined} | {f"inlined_{n}": (lambda n=n: _inlined((n,))) for n in STAGES}
    else:
        variants = {"full": _without} | {f"without_{p}": (lambda p=p: _without((p,))) for p in parts}
        variants["without_all"] = lambda: _without(tuple(parts))

    def on_row(row, line):
        del line
        if not args.stages:
            row.pop("max_abs_metric_difference")  # the variants' numerics are wrong on purpose
        full = row["full"]["median_us_per_run_step"]
        low = row["full"]["min_us_per_run_step"]
        print(f"  {row['filter']}: full {full:.2f} us/run-step (min {low:.2f})")
        for v in list(variants)[1:]:
            r = row[v]
            r["part_us_per_run_step"] = full - r["median_us_per_run_step"]
            r["part_share"] = r["part_us_per_run_step"] / full
            print(
                f"    {v:40s} {r['median_us_per_run_step']:6.2f} (min {r['min_us_per_run_step']:.2f}): "
                f"full minus this {r['part_us_per_run_step']:5.2f} us/run-step, "
                f"{100 * r['part_share']:4.0f}%",
                flush=True,
            )

    _ab.write(args, "ablate_mc_step", *_ab.rows_for_filters(args, variants, on_row))


if __name__ == "__main__":
    main()
