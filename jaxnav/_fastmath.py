"""Sine, cosine and arctangent as polynomials in plain arithmetic, for the per-point rotations.

Why: XLA:CPU evaluates ``sin``, ``cos`` and ``atan2`` by calling the C library once per element
(no vector form), several nanoseconds each, while a polynomial of the same accuracy is a few
multiply-adds that the compiler vectorises and fuses with its neighbours. The filters take one
rotation-vector exponential and one or two logarithms per sigma point per step, so on CPU these
calls are a visible part of a Monte-Carlo step (``benchmarks/probes/bench_fastmath.py`` measures it). They
are traced when JAX's default backend is the CPU; elsewhere the native functions are kept
(``jax.lax.platform_dependent`` would leave a conditional in the program, a fusion boundary).

The approximations are Cephes' (Moshier 1989, *Methods and Programs for Mathematical Functions*,
``sin.c`` and ``atan.c``): the argument reduced by ``pi/2`` in three parts (Cody & Waite 1980),
then ``sin r = r + r^3 P(r^2)`` and ``cos r = 1 - r^2/2 + r^4 Q(r^2)`` on ``|r| <= pi/4``;
``atan t = t + t^3 P(t^2)/Q(t^2)`` on ``0 <= t <= 0.66`` after ``t -> (t - 1)/(t + 1)`` above
(and the octant of ``atan2`` from the signs and the larger of ``|y|``, ``|x|``). Both are within
a couple of units in the last place of the correctly rounded values over the range the filters
use (``tests/test_fastmath.py`` checks against NumPy). Derivatives are the closed forms
(``custom_jvp``), evaluated with the same functions.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["sincos", "sin", "cos", "atan2"]

# pi/4 = DP1 + DP2 + DP3 (Cephes sin.c); DP1 and DP2 have few enough bits that k * DP is exact
# for the quadrant counts k of any argument below about 1e9.
_DP1, _DP2, _DP3 = 7.85398125648498535156e-1, 3.77489470793079817668e-8, 2.69515142907905952645e-15
_SIN = (
    1.58962301576546568060e-10,
    -2.50507477628578072866e-8,
    2.75573136213857245213e-6,
    -1.98412698295895385996e-4,
    8.33333333332211858878e-3,
    -1.66666666666666307295e-1,
)
_COS = (
    -1.13585365213876817300e-11,
    2.08757008419747316778e-9,
    -2.75573141792967388112e-7,
    2.48015872888517045348e-5,
    -1.38888888888730564116e-3,
    4.16666666666665929218e-2,
)
_ATAN_P = (
    -8.750608600031904122785e-1,
    -1.615753718733365076637e1,
    -7.500855792314704667340e1,
    -1.228866684490136173410e2,
    -6.485021904942025371773e1,
)
_ATAN_Q = (
    2.485846490142306297962e1,
    1.650270098316988542046e2,
    4.328810604912902668951e2,
    4.853903996359136964868e2,
    1.945506571482613964425e2,
)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - fl(pi/2)


def _horner(z, coeffs, leading_one=False):
    acc = z + coeffs[0] if leading_one else jnp.full_like(z, coeffs[0])
    for c in coeffs[1:]:
        acc = acc * z + c
    return acc


def _poly_sincos(x):
    k = jnp.round(x * (2.0 / np.pi))  # quadrant: x = k pi/2 + r, |r| <= pi/4
    y = 2.0 * k
    r = ((x - y * _DP1) - y * _DP2) - y * _DP3
    z = r * r
    s = r + r * z * _horner(z, _SIN)
    c = 1.0 - 0.5 * z + z * z * _horner(z, _COS)
    n = k - 4.0 * jnp.floor(k * 0.25)  # k mod 4 in {0, 1, 2, 3}
    swap = (n == 1.0) | (n == 3.0)
    sin_x = jnp.where(swap, c, s)
    cos_x = jnp.where(swap, s, c)
    sin_x = jnp.where(n >= 2.0, -sin_x, sin_x)
    cos_x = jnp.where((n == 1.0) | (n == 2.0), -cos_x, cos_x)
    return sin_x, cos_x


def _poly_atan2(y, x):
    # atan(small / big) = off + a0 with off = pi/4 if reduced, a0 the series; then by the octant
    # the angle is m pi/4 + sign a0 with m in 0..4, and pi/4's rounding error m MOREBITS / 2 is
    # added to the small part.
    ay, ax = jnp.abs(y), jnp.abs(x)
    big, small = jnp.maximum(ay, ax), jnp.minimum(ay, ax)
    t = small / jnp.where(big == 0.0, 1.0, big)  # in [0, 1]
    hi = t > 0.66
    t = jnp.where(hi, (t - 1.0) / (t + 1.0), t)
    z = t * t
    a0 = t + t * (z * _horner(z, _ATAN_P) / _horner(z, _ATAN_Q, leading_one=True))
    steep, west = ay > ax, jnp.signbit(x)  # |y| > |x|; x < 0 (or -0: atan2(0, -0) = pi)
    h = hi.astype(a0.dtype)
    m = jnp.where(west, jnp.where(steep, 2.0 + h, 4.0 - h), jnp.where(steep, 2.0 - h, h))
    a = m * (np.pi / 4) + (m * (0.5 * _MOREBITS) + jnp.where(steep != west, -a0, a0))
    return jnp.where(jnp.signbit(y), -a, a)


def _native_sincos(x):
    return jnp.sin(x), jnp.cos(x)


@jax.custom_jvp
def sincos(x):
    """``(sin x, cos x)`` elementwise (polynomial on CPU, native elsewhere)."""
    return _poly_sincos(x) if _polynomials() else _native_sincos(x)


@sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = sincos(x)
    return (s, c), (c * dx, -s * dx)


def sin(x):
    """``sin x`` (see :func:`sincos`)."""
    return sincos(x)[0]


def cos(x):
    """``cos x`` (see :func:`sincos`)."""
    return sincos(x)[1]


@jax.custom_jvp
def atan2(y, x):
    """``atan2(y, x)`` elementwise, in ``[-pi, pi]`` (polynomial on CPU, native elsewhere)."""
    return _poly_atan2(y, x) if _polynomials() else jnp.arctan2(y, x)


@atan2.defjvp
def _atan2_jvp(primals, tangents):
    (y, x), (dy, dx) = primals, tangents
    r2 = x * x + y * y
    return atan2(y, x), (x * dy - y * dx) / r2


def _polynomials() -> bool:
    """Whether to trace the polynomials: on when JAX's default backend is the CPU (a function
    traced there is compiled for it, unless placed elsewhere explicitly) and not switched off."""
    return _USE_POLYNOMIALS and jax.default_backend() == "cpu"


# Whether the polynomials are used on CPU (benchmarks/probes/bench_fastmath.py switches them off for its
# A/B; read when a function is traced).
_USE_POLYNOMIALS = True
