"""scipy's DOP853 with its dense output and terminal events, compiled (numba, ``nogil``).

:func:`integrate_segment` is one ``scipy.integrate.solve_ivp(rhs, (t0, t_bound), y0,
method="DOP853", dense_output=True, events=(speed, steering))`` of the ideal closed loop
(:func:`carsim.simulate.run_continuous`), with the right-hand side and the two terminal
events of that function compiled: scipy 1.17's algorithm step for step -- the tableau
(``scipy.integrate._ivp.dop853_coefficients`` itself), its initial step, error norm and
step-size control, its 7th-order interpolant, its event detection (sign change between
steps) and location (Brent's method on the interpolant at ``xtol = rtol = 4 eps``, as
``scipy.optimize.brentq``).

One addition: the root of the speed event is moved by at most a few ulps to the first time
on the side the event crossed to (``|u1| < min_speed`` where the speed fell through it),
as the policy applied at the event reads that side; scipy leaves it to rounding.

Not bit for bit: scipy forms the stage sums, error estimates and norms with ``np.dot`` (BLAS,
whose summation order is the library's own); here they are summed in index order. Each
such sum differs by rounding only, but the error estimate is a sum of nearly cancelling
terms, so the step sizes differ (relatively ~1e-5) and the two solutions differ by the
order of the integration's own error (tests/test_fast_continuous.py: never more than
scipy's own distance from a 100x tighter solution).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dop

from carsim.fast import kernels
from carsim.fast.jit import jit

#: Status of :func:`integrate_segment`: reached ``t_bound``, stopped at a terminal event,
#: step size below scipy's minimum, reference outside its range, event not bracketed.
(REACHED, EVENT, ERR_STEP, ERR_REFERENCE, ERR_EVENT) = range(5)
STATUS_TEXT = ("reached the end", "terminal event",
               "required step size is less than spacing between numbers",
               "reference sampled outside its time range", "event root not bracketed")

N_STAGES = _dop.N_STAGES
N_EXTENDED = _dop.N_STAGES_EXTENDED
N_POWER = _dop.INTERPOLATOR_POWER
_A = np.ascontiguousarray(_dop.A, dtype=np.float64)
_B = np.ascontiguousarray(_dop.B, dtype=np.float64)
_C = np.ascontiguousarray(_dop.C, dtype=np.float64)
_E3 = np.ascontiguousarray(_dop.E3, dtype=np.float64)
_E5 = np.ascontiguousarray(_dop.E5, dtype=np.float64)
_D = np.ascontiguousarray(_dop.D, dtype=np.float64)
# scipy.integrate._ivp.rk's step-size constants.
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_EXPONENT = -1 / (7 + 1)  # error_estimator_order = 7
_EPS = float(np.finfo(float).eps)
_BRENT_TOL = 4 * _EPS  # scipy.integrate._ivp.ivp.solve_event_equation's xtol and rtol
_BRENT_MAXITER = 100  # scipy.optimize.brentq's default
#: Most ulps a speed event's root moves to the crossed side (a few suffice: Brent's
#: bracket is narrower than 4 eps t).
_NUDGE_ULPS = 64
NY = 6  # the state (x, y, theta, w, u1, p1)
_RUNNING = -1
#: The law's constants: ``(kind, params, breaks, coef, wrap)`` of the reference
#: (:func:`carsim.fast.reference.reference_arrays`), the gains ``(kx2, kx1, kx0, ky2, ky1,
#: ky0)``, the wheelbase ``L`` [m] and the steering limit ``M`` [rad].
Law = tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float]


@jit
def rhs(coast: bool, law: Law, t: float, y: np.ndarray, out: np.ndarray) -> bool:
    """The closed loop's ``dy/dt`` at ``(t, y)`` into ``out`` (6,); ``False`` if the waypoint
    reference was sampled outside its range.

    ``run_continuous``'s ``rhs_track`` (``coast`` false) or ``rhs_coast``: the law through
    :mod:`carsim.fast.kernels` (the operations of :meth:`DFLController.demanded`,
    :func:`~carsim.controller.tracking_inputs` and :func:`~carsim.flatness.extended_rhs`).
    """
    kind, rp, breaks, coef, wrap, gains, L, M = law
    x, yy, th, w, u1, p1 = y[0], y[1], y[2], y[3], y[4], y[5]
    c, s = math.cos(th), math.sin(th)
    tw = math.tanh(w)
    e = kernels.eta1_t(tw, L, M)
    b1, b2 = kernels.demanded_cs(kind, rp, breaks, coef, wrap, gains, t, x, yy, c, s, e, u1,
                                 p1)
    if math.isnan(b1) and kind == kernels.REF_WAYPOINTS:
        return False
    if coast:
        mu1, mu2 = kernels.coast_inputs_cs(c, s, b1, b2)
    else:
        mu1, mu2 = kernels.tracking_inputs_cs(c, s, kernels.beta_t(w, tw, L, M), u1, b1, b2)
    out[0], out[1], out[2] = c * u1, s * u1, e * u1
    out[3], out[4], out[5] = mu2, p1, mu1
    return True


@jit
def _rms(v: np.ndarray) -> float:
    """scipy's ``norm``: ``linalg.norm(v) / sqrt(v.size)``."""
    acc = 0.0
    for i in range(v.shape[0]):
        acc += v[i] * v[i]
    return math.sqrt(acc) / v.shape[0] ** 0.5


@jit
def dense_at(t: float, t_old: float, h: float, y_old: np.ndarray, F: np.ndarray,
             out: np.ndarray) -> None:
    """scipy's ``Dop853DenseOutput`` of one step at ``t`` into ``out`` (6,).

    ``F`` (7, 6) the interpolant's coefficients, ``h`` the step (``t_new - t_old``).
    """
    x = (t - t_old) / h
    x1 = 1 - x
    for j in range(out.shape[0]):
        v = 0.0
        for i in range(N_POWER):
            v += F[N_POWER - 1 - i, j]
            if i % 2 == 0:
                v *= x
            else:
                v *= x1
        out[j] = v + y_old[j]


@jit
def _event(which: int, min_speed: float, steer_bound: float, y: np.ndarray) -> float:
    """``run_continuous``'s ``speed_event`` (0) or ``steering_event`` (1) at state ``y``."""
    if which == 0:
        return abs(y[4]) - min_speed
    return steer_bound - abs(math.tanh(y[3]))


@jit
def _event_on_dense(which: int, min_speed: float, steer_bound: float, t: float,
                    t_old: float, h: float, y_old: np.ndarray, F: np.ndarray,
                    tmp: np.ndarray) -> float:
    dense_at(t, t_old, h, y_old, F, tmp)
    return _event(which, min_speed, steer_bound, tmp)


@jit
def _brentq(which: int, min_speed: float, steer_bound: float, xa: float, xb: float,
            t_old: float, h: float, y_old: np.ndarray, F: np.ndarray,
            tmp: np.ndarray) -> tuple[bool, float, float, float, float]:
    """``scipy.optimize.brentq`` (its C code) of the event on the interpolant over
    ``[xa, xb]``: ``(found, root, f(root), other end of the final bracket, f there)``; not
    found where brentq raises (no sign change, or no convergence in its default 100
    iterations)."""
    xtol = rtol = _BRENT_TOL
    xpre, xcur = xa, xb
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    fpre = _event_on_dense(which, min_speed, steer_bound, xpre, t_old, h, y_old, F, tmp)
    fcur = _event_on_dense(which, min_speed, steer_bound, xcur, t_old, h, y_old, F, tmp)
    if fpre == 0:
        return True, xpre, fpre, xcur, fcur
    if fcur == 0:
        return True, xcur, fcur, xpre, fpre
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):  # signbit(a) == signbit(b)
        return False, xcur, fcur, xpre, fpre
    for _ in range(_BRENT_MAXITER):
        if fpre != 0 and fcur != 0 and (math.copysign(1.0, fpre) != math.copysign(1.0, fcur)):
            xblk = xpre
            fblk = fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre = xcur
            xcur = xblk
            xblk = xpre
            fpre = fcur
            fcur = fblk
            fblk = fpre
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return True, xcur, fcur, xblk, fblk
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = _event_on_dense(which, min_speed, steer_bound, xcur, t_old, h, y_old, F, tmp)
    return False, xcur, fcur, xblk, fblk  # not converged: brentq raises


@jit
def next_up(t: float) -> float:
    """The next float above the finite ``t`` (``np.nextafter(t, inf)``)."""
    if t == 0.0:
        return 5e-324
    m, e = math.frexp(t)
    if t < 0 and m == -0.5:  # -2**k: the floats below a power of two are twice as dense
        return t + math.ldexp(1.0, e - 54)
    return t + math.ldexp(1.0, e - 53)


@jit
def _stage_sum(K: np.ndarray, a: np.ndarray, s: int, j: int) -> float:
    """``dot(K[:s].T, a[:s])[j]``, summed in index order."""
    acc = 0.0
    for i in range(s):
        acc += K[i, j] * a[i]
    return acc


@jit
def _initial_step(coast: bool, law: Law, t0: float, y: np.ndarray, f: np.ndarray,
                  t_bound: float, rtol: float, atol: float, ytmp: np.ndarray,
                  tmp: np.ndarray) -> tuple[bool, float]:
    """scipy's ``select_initial_step`` (order 7, no maximum step): ``(ok, |h|)``."""
    n = y.shape[0]
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return True, 0.0
    scale = np.empty(n)
    for i in range(n):
        scale[i] = atol + abs(y[i]) * rtol
    for i in range(n):
        tmp[i] = y[i] / scale[i]
    d0 = _rms(tmp)
    for i in range(n):
        tmp[i] = f[i] / scale[i]
    d1 = _rms(tmp)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(n):
        ytmp[i] = y[i] + h0 * f[i]
    f1 = np.empty(n)
    if not rhs(coast, law, t0 + h0, ytmp, f1):
        return False, 0.0
    for i in range(n):
        tmp[i] = (f1[i] - f[i]) / scale[i]
    d2 = _rms(tmp) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1 / (7 + 1))
    return True, min(100 * h0, h1, interval)


@jit
def _rk_step(coast: bool, law: Law, t: float, y: np.ndarray, f: np.ndarray, h: float,
             K: np.ndarray, y_new: np.ndarray, f_new: np.ndarray, ytmp: np.ndarray,
             tmp: np.ndarray) -> bool:
    """scipy's ``rk_step``: the stages into ``K[:13]``, the new state and its derivative."""
    A, B, C = _A, _B, _C
    n = y.shape[0]
    for j in range(n):
        K[0, j] = f[j]
    for s in range(1, N_STAGES):
        for j in range(n):
            ytmp[j] = y[j] + _stage_sum(K, A[s], s, j) * h
        if not rhs(coast, law, t + C[s] * h, ytmp, tmp):
            return False
        for j in range(n):
            K[s, j] = tmp[j]
    for j in range(n):
        y_new[j] = y[j] + h * _stage_sum(K, B, N_STAGES, j)
    if not rhs(coast, law, t + h, y_new, f_new):
        return False
    for j in range(n):
        K[N_STAGES, j] = f_new[j]
    return True


@jit
def _error_norm(K: np.ndarray, y: np.ndarray, y_new: np.ndarray, h: float, rtol: float,
                atol: float) -> float:
    """``DOP853._estimate_error_norm`` of the step just taken."""
    E3, E5 = _E3, _E5
    n = y.shape[0]
    e5, e3 = 0.0, 0.0
    for j in range(n):
        sc = atol + max(abs(y[j]), abs(y_new[j])) * rtol
        r5 = _stage_sum(K, E5, N_STAGES + 1, j) / sc
        r3 = _stage_sum(K, E3, N_STAGES + 1, j) / sc
        e5 += r5 * r5
        e3 += r3 * r3
    n5, n3 = math.sqrt(e5), math.sqrt(e3)
    e5, e3 = n5 * n5, n3 * n3
    if e5 == 0 and e3 == 0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


@jit
def _dense_coefficients(coast: bool, law: Law, t_old: float, y: np.ndarray,
                        y_new: np.ndarray, f_new: np.ndarray, h: float, K: np.ndarray,
                        F: np.ndarray, ytmp: np.ndarray, tmp: np.ndarray) -> bool:
    """``DOP853._dense_output_impl``: the three extra stages, then ``F`` (7, 6)."""
    A, C, D = _A, _C, _D
    n = y.shape[0]
    for s in range(N_STAGES + 1, N_EXTENDED):
        for j in range(n):
            ytmp[j] = y[j] + _stage_sum(K, A[s], s, j) * h
        if not rhs(coast, law, t_old + C[s] * h, ytmp, tmp):
            return False
        for j in range(n):
            K[s, j] = tmp[j]
    for j in range(n):
        dy = y_new[j] - y[j]
        F[0, j] = dy
        F[1, j] = h * K[0, j] - dy
        F[2, j] = 2 * dy - h * (f_new[j] + K[0, j])
        for r in range(N_POWER - 3):
            acc = 0.0
            for i in range(N_EXTENDED):
                acc += D[r, i] * K[i, j]
            F[3 + r, j] = h * acc
    return True


@jit
def _locate_events(g0: float, g1: float, gn0: float, gn1: float, min_speed: float,
                   steer_bound: float, speed_direction: float, t_old: float, t: float,
                   h: float, y_old: np.ndarray, F: np.ndarray, y_end: np.ndarray,
                   tmp: np.ndarray) -> tuple[int, bool, float]:
    """``find_active_events`` + ``handle_events`` (both events terminal) over one step:
    ``(0 none | 1 stop | -1 root not found, steering event first, t_end)``; at a stop the
    state there (the interpolant's) is written into ``y_end``."""
    hit0 = ((g0 <= 0 and gn0 >= 0 and speed_direction > 0)
            or (g0 >= 0 and gn0 <= 0 and speed_direction < 0))
    hit1 = g1 >= 0 and gn1 <= 0
    if not (hit0 or hit1):
        return 0, False, t
    root0, root1 = math.inf, math.inf
    if hit0:
        ok, root0, f0, _, _ = _brentq(0, min_speed, steer_bound, t_old, t, t_old, h, y_old, F,
                                      tmp)
        if not ok:
            return -1, False, t
        # The policy at the event compares |u1| with min_speed: move the root by ulps to
        # the first time on the side the event crossed to (scipy leaves the side to
        # rounding; Brent's tolerance is 4 eps t).
        for _ in range(_NUDGE_ULPS):
            if (f0 < 0) if speed_direction < 0 else (f0 >= 0):
                break
            root0 = next_up(root0)
            if root0 > t:
                root0 = t
                break
            f0 = _event_on_dense(0, min_speed, steer_bound, root0, t_old, h, y_old, F, tmp)
    if hit1:
        ok, root1, _, _, _ = _brentq(1, min_speed, steer_bound, t_old, t, t_old, h, y_old, F,
                                     tmp)
        if not ok:
            return -1, False, t
    steering = hit1 and not (hit0 and root0 <= root1)
    t_end = root1 if steering else root0
    dense_at(t_end, t_old, h, y_old, F, y_end)
    return 1, steering, t_end


#: Columns of a step's row in :func:`integrate_segment`'s log: ``t_old``, ``h``, ``y_old``
#: (6), ``F`` (7 x 6, row-major).
STEP_COLUMNS = 2 + NY + N_POWER * NY


@jit
def _grown(a: np.ndarray, m: int) -> np.ndarray:
    """``a`` (rows, columns) with twice its rows, the first ``m`` copied."""
    b = np.empty((2 * a.shape[0], a.shape[1]))
    for i in range(m):
        for j in range(a.shape[1]):
            b[i, j] = a[i, j]
    return b


@jit
def integrate_segment(coast: bool, law: Law, min_speed: float, steer_bound: float,
                      speed_direction: float, t0: float, y0: np.ndarray, t_bound: float,
                      rtol: float, atol: float,
                      ) -> tuple[int, float, np.ndarray, bool, np.ndarray, np.ndarray]:
    """``solve_ivp`` of the closed loop (law constants ``law``) from ``(t0, y0)`` to
    ``t_bound`` (> ``t0``) [s].

    ``coast`` chooses the coasting law; the events are ``|u1| - min_speed`` (crossing in
    ``speed_direction``: -1 down, +1 up) and ``steer_bound - |tanh w|`` (crossing down),
    both terminal. Returns ``(status, t_end, y_end (6,), steering event fired, ts (m+1,),
    steps (m, STEP_COLUMNS))``: the dense output of the ``m`` steps, as scipy's
    ``OdeSolution`` holds it: ``ts`` its breakpoints, and per step a row of the
    interpolant's ``t_old``, step ``h``, ``y_old`` (6) and ``F`` (7 x 6).
    """
    n = NY
    ts = np.empty((65, 1))  # the breakpoints, a column (grown as the steps)
    steps = np.empty((64, STEP_COLUMNS))
    F = np.empty((N_POWER, n))
    m = 0
    ts[0, 0] = t0
    y = y0.copy()
    y_end = y0.copy()
    y_new, f, f_new = np.empty(n), np.empty(n), np.empty(n)
    ytmp, tmp = np.empty(n), np.empty(n)
    K = np.empty((N_EXTENDED, n))
    t = t_end = t0
    steering = False
    status = _RUNNING
    h_abs = 0.0
    if not rhs(coast, law, t, y, f):
        status = ERR_REFERENCE
    else:
        ok, h_abs = _initial_step(coast, law, t0, y, f, t_bound, rtol, atol, ytmp, tmp)
        if not ok:
            status = ERR_REFERENCE
    g0 = _event(0, min_speed, steer_bound, y)
    g1 = _event(1, min_speed, steer_bound, y)
    while status == _RUNNING:
        # one step: RungeKutta._step_impl
        min_step = 10 * abs(next_up(t) - t)
        if h_abs < min_step:
            h_abs = min_step
        rejected = False
        h, t_new = 0.0, t
        while True:
            if h_abs < min_step:
                status = ERR_STEP
                break
            t_new = t + h_abs
            if t_new - t_bound > 0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            if not _rk_step(coast, law, t, y, f, h, K, y_new, f_new, ytmp, tmp):
                status = ERR_REFERENCE
                break
            error_norm = _error_norm(K, y, y_new, h, rtol, atol)
            if error_norm < 1:
                if error_norm == 0:
                    factor = _MAX_FACTOR
                else:
                    v = _SAFETY * error_norm ** _EXPONENT
                    factor = v if v < _MAX_FACTOR else _MAX_FACTOR
                if rejected:
                    factor = factor if factor < 1 else 1.0
                h_abs *= factor
                break
            v = _SAFETY * error_norm ** _EXPONENT
            h_abs *= v if v > _MIN_FACTOR else _MIN_FACTOR
            rejected = True
        if status != _RUNNING:
            break
        t_old = t
        t = t_new
        finished = t - t_bound >= 0
        # the step's dense output
        if m == steps.shape[0]:
            ts, steps = _grown(ts, m + 1), _grown(steps, m)
        if not _dense_coefficients(coast, law, t_old, y, y_new, f_new, h, K, F, ytmp, tmp):
            status = ERR_REFERENCE
            break
        row = steps[m]
        row[0], row[1] = t_old, h
        for j in range(n):
            row[2 + j] = y[j]
        for i in range(N_POWER):
            for j in range(n):
                row[2 + n + i * n + j] = F[i, j]
        # the events over the step
        gn0 = _event(0, min_speed, steer_bound, y_new)
        gn1 = _event(1, min_speed, steer_bound, y_new)
        found, steering, t_end = _locate_events(g0, g1, gn0, gn1, min_speed, steer_bound,
                                                speed_direction, t_old, t, h, y, F, y_end,
                                                tmp)
        if found < 0:
            status = ERR_EVENT
            break
        if found == 0:
            y_end[:] = y_new
        g0, g1 = gn0, gn1
        # solve_ivp's donot_append: an event at the previous breakpoint adds no step
        if not (m >= 1 and ts[m, 0] == t_end):
            m += 1
            ts[m, 0] = t_end
        if found == 1:
            status = EVENT
        elif finished:
            status = REACHED
        else:
            y[:] = y_new
            f[:] = f_new
    return status, t_end, y_end, steering, ts[:m + 1, 0].copy(), steps[:m].copy()


@jit
def dense_log(ts: np.ndarray, t_olds: np.ndarray, hs: np.ndarray, y_olds: np.ndarray,
              Fs: np.ndarray, tq: np.ndarray, out: np.ndarray) -> None:
    """scipy's ``OdeSolution(ts, interpolants)(tq)`` into ``out`` (len(tq), 6).

    The interpolant of each time is the one scipy's ``OdeSolution`` picks (searchsorted
    ``left`` on ``ts``, clipped to the first and last step).
    """
    nseg = t_olds.shape[0]
    for k in range(tq.shape[0]):
        t = tq[k]
        lo, hi = 0, ts.shape[0]
        while lo < hi:  # first index with ts[i] >= t
            mid = (lo + hi) // 2
            if ts[mid] < t:
                lo = mid + 1
            else:
                hi = mid
        seg = min(max(lo - 1, 0), nseg - 1)
        dense_at(t, t_olds[seg], hs[seg], y_olds[seg], Fs[seg], out[k])


__all__ = ["EVENT", "N_POWER", "REACHED", "STATUS_TEXT", "dense_at", "dense_log",
           "integrate_segment", "next_up", "rhs"]
