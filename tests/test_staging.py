"""``jaxnav._staging.stage``: the value of ``fn``, under every transformation, as a computation
that XLA keeps separate (its shared work is not duplicated into the consumers)."""

import re

import jax
import jax.numpy as jnp
import numpy as np

import jaxnav  # noqa: F401  (float64)
from jaxnav._staging import stage, staging


def _shared(a):
    return jnp.sin(a) * 3.0 + a * a


def _outputs(b):
    return b + 1.0, b * 2.0, b - 3.0, b / 4.0


def _f(x):
    return _outputs(stage(_shared, x * x + 0.5))


def _inline(x):
    return _outputs(_shared(x * x + 0.5))


def test_value_and_derivatives_equal_the_function():
    # the same arithmetic, compiled in other fusions: equal to round-off (an ulp)
    x = jnp.linspace(-1.0, 2.0, 7)
    for got, ref in zip(_f(x), _inline(x)):
        np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=1e-15, atol=0)
    X = jnp.stack([x, 2 * x])
    for got, ref in zip(jax.vmap(_f)(X), jax.vmap(_inline)(X)):
        np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=1e-15, atol=0)

    def loss(f):
        return lambda x: sum(jnp.sum(o**2) for o in f(x))

    np.testing.assert_allclose(
        np.asarray(jax.grad(loss(_f))(x)), np.asarray(jax.grad(loss(_inline))(x)), rtol=1e-15
    )
    np.testing.assert_allclose(
        np.asarray(jax.vmap(jax.grad(loss(_f)))(X)),
        np.asarray(jax.vmap(jax.grad(loss(_inline)))(X)),
        rtol=1e-15,
    )
    np.testing.assert_allclose(
        np.asarray(jax.jacfwd(lambda x: _f(x)[3])(x)),
        np.asarray(jax.jacfwd(lambda x: _inline(x)[3])(x)),
        rtol=1e-15,
    )
    # NaN in, NaN out (the predicate is true for NaN too: the stage is never skipped)
    assert np.isnan(np.asarray(_f(jnp.array([np.nan, 1.0]))[0])[0])


def test_the_staged_function_is_traced_once():
    """The stage's output shapes and its branch come from one trace of ``fn``: tracing a
    strapdown step of eleven stages twice each was a third of the Monte-Carlo engine's tracing."""
    for batched in (False, True):
        calls = []

        def fn(a, calls=calls):  # a new function per case: jit's cache would serve the second
            calls.append(1)  # Python runs only while JAX traces
            return _shared(a)

        f = lambda x, fn=fn: stage(fn, x)  # noqa: E731
        jax.jit(jax.vmap(f) if batched else f).lower(jnp.ones((3, 5) if batched else 5))
        assert len(calls) == 1


def test_shared_work_is_compiled_once_and_the_boundary_survives_vmap():
    """Inlined, XLA:CPU evaluates the shared sine once per output (four times); with the shared
    part as a stage, once;
    under (nested) vmap the conditional stays a conditional, not a select of both branches."""
    x = jnp.ones(50)
    inlined = jax.jit(_inline).lower(x).compile().as_text()
    assert inlined.count(" sine(") == 4  # the duplication that stage exists for
    for fn, arg in (
        (_f, x),
        (jax.vmap(_f), jnp.ones((3, 50))),
        (jax.vmap(jax.vmap(_f)), jnp.ones((2, 3, 50))),
    ):
        txt = jax.jit(fn).lower(arg).compile().as_text()
        assert txt.count(" sine(") == 1
        assert re.search(r" conditional\(", txt)
    with staging(False):  # (a new function: the flag is read when it is traced)
        txt = jax.jit(lambda x: _f(x)).lower(x).compile().as_text()
    assert txt.count(" sine(") == 4 and not re.search(r" conditional\(", txt)
