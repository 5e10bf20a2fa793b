"""Plain-float mathematics of the closed loop, compiled with numba and callable from Python.

Every function here is an ``@njit`` function of floats (and a few arrays of constants):
the law's arithmetic (the functions of :mod:`carsim.law`, the Python controller's own,
compiled), the built-in references' ``sample`` and the CPython-compatible :func:`hypot`.
The compiled controller (:mod:`carsim.fast.control`) calls them; Python can call the
jitted function itself or its ``py_func`` (the same source, run by the interpreter).

:func:`ref_sample` repeats the floating-point operations of each reference's scalar
``sample`` (:mod:`carsim.references`) in the same order, so the two agree bit for bit, as
the compiled law agrees with the interpreted one. That holds
because numba lowers ``math.sin``, ``cos``, ``tan``, ``tanh``, ``atan``, ``atan2``,
``atanh``, ``exp``, ``cosh``, ``acos`` and float ``%`` to the same libm calls CPython makes
(measured: 0 differences in 4e5 arguments each), does not contract ``a * b + c`` into an
FMA without ``fastmath``, and keeps the written association. The one exception is
``math.hypot``: numba calls libm's ``hypot``, CPython 3.11 has its own (correctly rounded in
practice) algorithm; 0.3 % of random pairs differ by one ulp, so :func:`hypot` here
reimplements CPython's.
"""

from __future__ import annotations

import math

import numpy as np

from carsim import law
from carsim.fast.jit import jit as _jit
from carsim.fast.jit import jit_inline as _jit_inline
from carsim.fast.jit import jit_with as _jit_with

#: Reference kinds of :func:`ref_sample` (index into ``REF_KINDS``).
REF_KINDS = ("parking", "circle", "figure_eight", "lane_change", "waypoints", "shuttle")
REF_PARKING, REF_CIRCLE, REF_FIGURE_EIGHT, REF_LANE_CHANGE, REF_WAYPOINTS, REF_SHUTTLE = range(6)


# --------------------------------------------------------------------------- scalars


@_jit
def _split(x: float) -> tuple[float, float]:
    """Veltkamp-Dekker split ``x = hi + lo`` with 26-bit halves (exact products)."""
    c = 134217729.0 * x  # 2**27 + 1
    hi = c - (c - x)
    return hi, x - hi


@_jit
def _mul_exact(x: float, y: float) -> tuple[float, float]:
    """``x * y = hi + lo`` exactly (Dekker)."""
    z = x * y
    xh, xl = _split(x)
    yh, yl = _split(y)
    zz = ((xh * yh - z) + xh * yl + xl * yh) + xl * yl
    return z, zz


@_jit
def hypot(x: float, y: float) -> float:
    """``sqrt(x^2 + y^2)`` as CPython's ``math.hypot`` computes it (``vector_norm``).

    Scaling by a power of two, exact squares, compensated summation, a differential
    correction of the square root: the result is CPython's bit for bit (tests compare).
    """
    ax, ay = abs(x), abs(y)
    if math.isinf(ax) or math.isinf(ay):
        return math.inf
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    mx = ax if ax > ay else ay
    if mx == 0.0:
        return mx
    _, e = math.frexp(mx)
    if e < -1023:  # subnormal maximum: rescale through DBL_MIN as CPython does
        tiny = 2.2250738585072014e-308
        return tiny * hypot(ax / tiny, ay / tiny)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (ax, ay):
        v *= scale
        phi, plo = _mul_exact(v, v)
        s = csum + phi
        frac2 += (csum - s) + phi
        csum = s
        frac1 += plo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    phi, plo = _mul_exact(-h, h)
    s = csum + phi
    frac2 += (csum - s) + phi
    csum = s
    frac1 += plo
    v = csum - 1.0 + (frac1 + frac2)
    h += v / (2.0 * h)
    return h / scale


# The law's arithmetic: carsim.law's functions themselves, compiled (one source with the
# Python controller).
eta1_t = _jit(law.eta1_t)
beta_t = _jit(law.beta_t)
z_coordinates_cs = _jit(law.z_coordinates_cs)
drift_terms_cs = _jit(law.drift_terms_cs)
tracking_inputs_cs = _jit(law.tracking_inputs_cs)
coast_inputs_cs = _jit(law.coast_inputs_cs)
demanded_terms = _jit(law.demanded_terms)


# --------------------------------------------------------------------------- references


@_jit
def _smoothstep7(u: float) -> tuple[float, float, float, float]:
    if u <= 0.0:
        u = 0.0
    elif u >= 1.0:
        u = 1.0
    v = 1.0 - u
    uv = u * v
    return (u * u * u * u * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u))),
            140.0 * uv * uv * uv,
            420.0 * uv * uv * (1.0 - 2.0 * u),
            840.0 * uv * (5.0 * u * u - 5.0 * u + 1.0))


@_jit
def _bisect_right(a: np.ndarray, x: float) -> int:
    lo, hi = 0, a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if x < a[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@_jit_inline  # into ref_sample: one call per sample, not two (each passes its arrays)
def _base_sample(kind: int, p: np.ndarray, breaks: np.ndarray, coef: np.ndarray,
                 t: float) -> tuple[float, float, float, float, float, float, float, float]:
    """``(x, y, vx, vy, ax, ay, jx, jy)`` of an unwrapped built-in reference at ``t`` [s].

    ``p`` holds the reference's parameters in the order of
    :func:`carsim.fast.reference.reference_arrays`; ``breaks``/``coef`` are the waypoint
    spline's (empty otherwise). Same operations as each class's ``sample``. A waypoint time
    outside the spline returns NaN (the caller checks).
    """
    if kind == REF_PARKING:
        x0, y0, xg, yg, r1, r2 = p[0], p[1], p[2], p[3], p[4], p[5]
        ex = math.exp(-r1 * t)
        ey = math.exp(-r2 * t)
        kx = (x0 - xg) * ex
        ky = (y0 - yg) * ey
        return (x0 * ex + xg * (1.0 - ex), y0 * ey + yg * (1.0 - ey),
                -r1 * kx, -r2 * ky, r1 * r1 * kx, r2 * r2 * ky,
                -r1 * r1 * r1 * kx, -r2 * r2 * r2 * ky)
    if kind == REF_CIRCLE:
        R, w, cx, cy, phase = p[0], p[1], p[2], p[3], p[4]
        th = w * t + phase
        c = math.cos(th)
        s = math.sin(th)
        Rw = R * w
        Rw2 = Rw * w
        Rw3 = Rw2 * w
        return (cx + R * c, cy + R * s, -Rw * s, Rw * c, -Rw2 * c, -Rw2 * s,
                Rw3 * s, -Rw3 * c)
    if kind == REF_FIGURE_EIGHT:
        a, w, cx, cy = p[0], p[1], p[2], p[3]
        phi = w * t
        s1 = math.sin(phi)
        c1 = math.cos(phi)
        s2 = math.sin(2.0 * phi)
        c2 = math.cos(2.0 * phi)
        aw = a * w
        aw2 = aw * w
        aw3 = aw2 * w
        return (cx + a * s1, cy + 0.5 * a * s2, aw * c1, aw * c2, -aw2 * s1,
                -2.0 * aw2 * s2, -aw3 * c1, -4.0 * aw3 * c2)
    if kind == REF_LANE_CHANGE:
        speed, offset, tc, D, x0, y0 = p[0], p[1], p[2], p[3], p[4], p[5]
        s0, s1, s2, s3 = _smoothstep7((t - tc) / D + 0.5)
        k1 = offset / D
        k2 = k1 / D
        k3 = k2 / D
        return (x0 + speed * t, y0 + offset * s0, speed, k1 * s1, 0.0, k2 * s2, 0.0, k3 * s3)
    if kind == REF_WAYPOINTS:
        nb = breaks.shape[0]
        if not breaks[0] <= t <= breaks[nb - 1]:
            nan = math.nan
            return (nan, nan, nan, nan, nan, nan, nan, nan)
        i = _bisect_right(breaks, t) - 1
        if i == nb - 1:
            i -= 1
        s = t - breaks[i]
        k = coef[i]
        return (
            ((((k[0] * s + k[1]) * s + k[2]) * s + k[3]) * s + k[4]) * s + k[5],
            ((((k[18] * s + k[19]) * s + k[20]) * s + k[21]) * s + k[22]) * s + k[23],
            (((k[6] * s + k[7]) * s + k[8]) * s + k[9]) * s + k[10],
            (((k[24] * s + k[25]) * s + k[26]) * s + k[27]) * s + k[28],
            ((k[11] * s + k[12]) * s + k[13]) * s + k[14],
            ((k[29] * s + k[30]) * s + k[31]) * s + k[32],
            (k[15] * s + k[16]) * s + k[17],
            (k[33] * s + k[34]) * s + k[35],
        )
    # REF_SHUTTLE
    amp, w, x0, y0, ux, uy = p[0], p[1], p[2], p[3], p[4], p[5]
    Aw = amp * w
    Aw2 = Aw * w
    Aw3 = Aw2 * w
    s = math.sin(w * t)
    c = math.cos(w * t)
    q0 = amp * s
    q1 = Aw * c
    q2 = -Aw2 * s
    q3 = -Aw3 * c
    return (x0 + q0 * ux, y0 + q0 * uy, q1 * ux, q1 * uy, q2 * ux, q2 * uy, q3 * ux, q3 * uy)


@_jit
def ref_sample(kind: int, p: np.ndarray, breaks: np.ndarray, coef: np.ndarray,
               wrap: np.ndarray,
               t: float) -> tuple[float, float, float, float, float, float, float, float]:
    """``(x, y, vx, vy, ax, ay, jx, jy)`` of a built-in reference at ``t`` [s], rescaled.

    ``kind``, ``p``, ``breaks``, ``coef`` as for the unwrapped reference (see
    :func:`carsim.fast.reference.reference_arrays`); ``wrap`` (n, 5) the rescaling layers
    around it, outermost first: row ``(clock, f0, f1, f2, f3)``. As the layers' ``sample``
    nest: the clock is multiplied outermost layer first, the sample's position and
    derivatives by ``f0``..``f3`` innermost layer first.
    """
    n = wrap.shape[0]
    for i in range(n):
        t = wrap[i, 0] * t
    x, y, vx, vy, ax, ay, jx, jy = _base_sample(kind, p, breaks, coef, t)
    for i in range(n - 1, -1, -1):
        f0, f1, f2, f3 = wrap[i, 1], wrap[i, 2], wrap[i, 3], wrap[i, 4]
        x, y, vx, vy = f0 * x, f0 * y, f1 * vx, f1 * vy
        ax, ay, jx, jy = f2 * ax, f2 * ay, f3 * jx, f3 * jy
    return x, y, vx, vy, ax, ay, jx, jy


@_jit
def ref_log(kind: int, p: np.ndarray, breaks: np.ndarray, coef: np.ndarray,
            wrap: np.ndarray, t: np.ndarray, out: np.ndarray) -> bool:
    """:func:`ref_sample` at every time of ``t`` (N,) into ``out`` (N, 4, 2).

    The layout of ``Reference.sample_array``. ``False`` if a time is outside a waypoint
    spline (``out`` is then incomplete; the caller lets ``sample_array`` raise).
    """
    for i in range(t.shape[0]):
        x, y, vx, vy, ax, ay, jx, jy = ref_sample(kind, p, breaks, coef, wrap, t[i])
        if math.isnan(x) and kind == REF_WAYPOINTS:
            return False
        o = out[i]
        o[0, 0], o[0, 1], o[1, 0], o[1, 1] = x, y, vx, vy
        o[2, 0], o[2, 1], o[3, 0], o[3, 1] = ax, ay, jx, jy
    return True


@_jit
def demanded_cs(kind: int, rp: np.ndarray, breaks: np.ndarray, coef: np.ndarray,
                wrap: np.ndarray, gains: np.ndarray, t: float, x: float, y: float, c: float,
                s: float, e: float, u1: float, p1: float) -> tuple[float, float]:
    """``v - a(x)`` of eqs. (23), (26) [m/s^3] (:meth:`DFLController.demanded`).

    The built-in reference's sample at ``t`` (:func:`ref_sample`), then the law's
    arithmetic as the Python controller composes it; ``gains`` = ``(kx2, kx1, kx0, ky2, ky1, ky0)``.
    """
    rx, ry, vx, vy, ax, ay, jx, jy = ref_sample(kind, rp, breaks, coef, wrap, t)
    xd1, xd2, yd1, yd2 = z_coordinates_cs(c, s, e, u1, p1)
    a1, a2 = drift_terms_cs(c, s, e, u1, p1)
    return demanded_terms(xd1, xd2, yd1, yd2, a1, a2, x, y, rx, ry, vx, vy, ax, ay, jx, jy,
                          gains[0], gains[1], gains[2], gains[3], gains[4], gains[5])


# The loops' per-period copy of demanded_cs: the same source, inlined in numba IR into the
# loop. A call of a compiled function passes every array as seven scalars on the stack
# (demanded_cs takes five arrays): inlined, the period pays none of that. The reference's
# sample below it stays one compiled function (inlining all six kinds into the loop costs
# more compile time than its call costs in a run).
#: :func:`demanded_cs`, inlined into the caller (the compiled loops' law).
demanded_inline = _jit_with(demanded_cs.py_func, inline=True, name="demanded_inline")


__all__ = ["REF_KINDS", "beta_t", "coast_inputs_cs", "demanded_cs", "demanded_inline",
           "demanded_terms",
           "drift_terms_cs", "eta1_t", "hypot", "ref_log", "ref_sample", "tracking_inputs_cs",
           "z_coordinates_cs"]
