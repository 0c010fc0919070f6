"""Bad input: a ValueError (or, under a transformation, an EquinoxRuntimeError) that names the
argument and what was expected."""

import re

import equinox as eqx
import jax
import jax.numpy as jnp
import jaxtyping
import numpy as np
import pytest

import jaxnav
from tests.helpers import (
    NONADD_M0,
    NONADD_P0,
    NONADD_Q,
    NONADD_R,
    nonadditive_data,
    nonadditive_f,
    range_bearing,
)

ZS, HAS_Z = nonadditive_data(T=10)
MODEL = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R)


def _run(filt=None, model=MODEL, m0=NONADD_M0, P0=NONADD_P0, zs=ZS, us=None, has_z=HAS_Z):
    return jaxnav.run_filter(filt or jaxnav.CKF(augmented=True), model, m0, P0, zs, us, has_z)


def _msg(s):
    return re.escape(s)


# Under eqx.filter_jit a failed check is an EquinoxRuntimeError; under plain jax.jit, XLA wraps
# the same message in a JaxRuntimeError.
RUNTIME_ERRORS = (eqx.EquinoxRuntimeError, jax.errors.JaxRuntimeError)


STRUCTURE_CASES = [
    (dict(m0=np.zeros((4, 1))), "`jaxnav.run_filter(..., m0=...)` must have shape (n,); got (4, 1)."),
    (
        dict(P0=np.eye(3)),
        "`jaxnav.run_filter(..., P0=...)` must have shape (4, 4) for a state of size 4; got (3, 3).",
    ),
    (
        dict(zs=ZS[:, :1]),
        "`jaxnav.run_filter(..., zs=...)` must have shape (T, 2) with T >= 1 (m from Model.R); got (10, 1).",
    ),
    (dict(has_z=HAS_Z[:-1]), "`jaxnav.run_filter(..., has_z=...)` must have shape (10,) like zs; got (9,)."),
    (dict(has_z=HAS_Z.astype(int)), "`jaxnav.run_filter(..., has_z=...)` must be booleans; got int64."),
    (
        dict(us=np.zeros((9, 1))),
        "every leaf of `jaxnav.run_filter(..., us=...)` needs a leading time axis of length 10; got a leaf of shape (9, 1).",
    ),
    (
        dict(model=jaxnav.Model(lambda x, w, u: x[:3], range_bearing, NONADD_Q, NONADD_R)),
        "`jaxnav.Model.f(x, w, u)` must return shape (4,) for x (4,), w (2,); got (3,).",
    ),
    (
        dict(model=jaxnav.Model(nonadditive_f, lambda x: x, NONADD_Q, NONADD_R)),
        "`jaxnav.Model.h(x)` must return shape (2,) like Model.R; got (4,).",
    ),
]

VALUE_CASES = [
    (
        dict(P0=NONADD_P0 + np.diag([0, 0, 0, -1.0])),
        "`jaxnav.run_filter(..., P0=...)` must be positive definite.",
    ),
    (
        dict(P0=NONADD_P0 + np.triu(np.ones((4, 4)), 1) * 0.01),
        "`jaxnav.run_filter(..., P0=...)` must be symmetric.",
    ),
    (dict(m0=NONADD_M0 * np.nan), "`jaxnav.run_filter(..., m0=...)` must be finite."),
    (
        dict(model=jaxnav.Model(nonadditive_f, range_bearing, [[1.0, 0.5], [0.0, 1.0]], NONADD_R)),
        "`jaxnav.Model(Q=...)` must be symmetric.",
    ),
    (
        dict(model=jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, -np.eye(2))),
        "`jaxnav.Model(R=...)` must be positive definite.",
    ),
    (
        dict(model=jaxnav.Model(nonadditive_f, range_bearing, np.diag([1.0, 0.0]), NONADD_R)),
        "`jaxnav.Model(Q=...)` must be positive definite for an augmented filter, which draws sigma points from it.",
    ),
    (
        dict(zs=np.where(np.arange(10)[:, None] == 0, np.nan, ZS), has_z=np.ones(10, bool)),
        "`jaxnav.run_filter(..., zs=...)` has non-finite entries on steps where `has_z` is True; mark those steps has_z=False.",
    ),
]


@pytest.mark.parametrize("kwargs, message", STRUCTURE_CASES + VALUE_CASES)
def test_bad_input_raises_value_error(kwargs, message):
    with pytest.raises(ValueError, match=_msg(message)):
        _run(**kwargs)


@pytest.mark.parametrize("kwargs, message", VALUE_CASES)
def test_bad_values_under_jit(kwargs, message):
    ((name, value),) = [(k, v) for k, v in kwargs.items() if k != "has_z"]
    rest = {k: v for k, v in kwargs.items() if k == "has_z"}
    if name == "model":  # trace the model's arrays
        value = (value.Q, value.R)

        def build(v):
            return dict(model=jaxnav.Model(nonadditive_f, range_bearing, *v))
    else:

        def build(v):
            return {name: v}

    for jit in (jax.jit, eqx.filter_jit):
        fn = jit(lambda v: _run(**build(v), **rest).mean)
        with pytest.raises(RUNTIME_ERRORS, match=_msg(message)):
            jax.block_until_ready(fn(value))


def test_bad_values_under_vmap():
    P0s = np.stack([NONADD_P0, NONADD_P0 + np.diag([0, 0, 0, -1.0])])
    with pytest.raises(RUNTIME_ERRORS, match=_msg("must be positive definite")):
        jax.block_until_ready(jax.vmap(lambda P: _run(P0=P).mean)(P0s))


def test_singular_Q_is_fine_for_plain_filters_and_missing_fixes_may_be_nan():
    model = jaxnav.Model(nonadditive_f, range_bearing, np.diag([0.1, 0.0]), NONADD_R)
    zs = np.where(~HAS_Z[:, None], np.nan, ZS)
    res = _run(jaxnav.CKF(), model=model, zs=zs)
    assert bool(res.ok) and np.all(np.isfinite(res.mean))
    g = jax.grad(
        lambda r: (
            _run(
                jaxnav.EKF(),
                model=jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, r * jnp.eye(2)),
                zs=zs,
            ).log_likelihood
        )
    )(0.01)
    assert np.isfinite(g)


# A wrong *type* is caught by jaxnav's own ValueError; under the test suite's jaxtyping/beartype
# import hook (pyproject addopts) the annotation check fires first, with a TypeCheckError.
TYPE_ERRORS = (ValueError, jaxtyping.TypeCheckError)


def test_wrong_filter_type():
    with pytest.raises(TYPE_ERRORS, match="filt"):
        _run(filt="ckf")


def test_model_errors():
    with pytest.raises(
        ValueError, match=_msg("`jaxnav.Model(Q=...)` must be a non-empty square matrix; got shape (2, 3).")
    ):
        jaxnav.Model(nonadditive_f, range_bearing, np.zeros((2, 3)), NONADD_R)
    with pytest.raises(TYPE_ERRORS, match="h"):
        jaxnav.Model(nonadditive_f, None, NONADD_Q, NONADD_R)
    for scope in (((0, 3, 0, 1),), ((1, 1, 0, 1),), ((0, 1, 2, 1),), (0, 1, 2, 3), ((0.0, 1, 2, 3),)):
        with pytest.raises(ValueError, match=r"noise_scope=\.\.\.\)` must be a tuple of \(a, b, c, e\)"):
            jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R, noise_scope=scope)


def test_divergence_is_flagged_not_silent():
    """A filter that blows up reports it: health flags with throw=False, an error otherwise."""

    def f(x, w, u):
        return 1e200 * x + w  # overflows within a few steps

    model = jaxnav.Model(lambda x, w, u: f(x, w, u)[:2], lambda x: x, np.eye(2), np.eye(2))
    zs = np.ones((8, 2))
    res = jaxnav.run_filter(jaxnav.CKF(), model, np.ones(2), np.eye(2), zs, throw=False)
    assert not bool(res.ok)
    assert jaxnav.describe_health(int(res.health[-1])) != "ok"
    with pytest.raises(eqx.EquinoxRuntimeError, match="became unhealthy") as info:
        jax.block_until_ready(jaxnav.run_filter(jaxnav.CKF(), model, np.ones(2), np.eye(2), zs).mean)
    first = str(info.value).splitlines()[0]  # jaxnav's message first, with the step
    k = int(np.flatnonzero(np.asarray(res.health) != 0)[0])
    assert first.startswith("`jaxnav.run_filter`: the filter became unhealthy at step ")
    assert f"at step {k} of 8" in first
    with pytest.raises(jax.errors.JaxRuntimeError, match="became unhealthy"):  # under jax.jit
        jax.block_until_ready(
            jax.jit(lambda z: jaxnav.run_filter(jaxnav.CKF(), model, np.ones(2), np.eye(2), z).mean)(zs)
        )
