"""The closed loop: one controller, a plant, a time grid.

Two forms:

* :func:`run_continuous` — the ideal model (11) with the compensator and the law (27)
  evaluated continuously, integrated by scipy's DOP853 at tight tolerances; the paper's
  setting (the reference form: :mod:`carsim.fast.continuous` is its compiled form, through
  :func:`integrate_continuous` with its own segment solver and log).
* :func:`run_sampled` — a sampled-data loop: the controller reads a measurement every
  control period and its command profile is applied until the next one (see
  :mod:`carsim.plant`). The same function drives the kinematic plant and the MuJoCo car, so
  that sampling effects are told apart from physics effects.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from carsim.console import ProgressFn
from carsim.controller import DFLController, coast_inputs, tracking_inputs
from carsim.errors import ConfigurationError, SimulationError
from carsim.events import PolicyEvent
from carsim.flatness import extended_rhs
from carsim.kinematic_plant import KinematicPlant
from carsim.kinematics import CarParams, CarState, steering_from_w, w_from_steering
from carsim.plant import Command, Measurement, Plant, QposPlant
from carsim.references import Reference
from carsim.roster import KINEMATIC
from carsim.timing import time_grid
from carsim.trajectory import Trajectory

#: Relative / absolute tolerance of the continuous-time integration. The paper's checks
#: (error within 1e-6 of the closed form of (28)) need the integrator far below that.
CONTINUOUS_RTOL = 1e-11
CONTINUOUS_ATOL = 1e-12


#: Attribute of an exception raised by a closed loop that holds the log up to the failure.
PARTIAL_ATTRIBUTE = "partial_trajectory"


#: One piece of the continuous-time solution: (t_start, t_end, dense output callable
#: t -> states of shape (6, n), or the constant state of a parked car, shape (6,)).
Segment = tuple[float, float, "Callable[[np.ndarray], np.ndarray] | np.ndarray"]

class LoopController(Protocol):
    """A controller as the sampled loop drives it: :class:`DFLController`, or any
    :class:`carsim.controllers.Controller` through :class:`carsim.controllers.PythonController`
    (which may also log ``signals()``: CSV columns ``ctrl_{name}``)."""

    @property
    def params(self) -> CarParams: ...

    @property
    def reference(self) -> Reference: ...

    @property
    def events(self) -> Sequence[PolicyEvent]: ...

    def reset(self, measurement: Measurement, u1: float, p1: float = 0.0) -> None: ...

    def update(self, measurement: Measurement, period: float) -> Command: ...


#: Prefix of the CSV columns of a controller's own signals.
SIGNAL_PREFIX = "ctrl_"


def attach_partial(exc: BaseException, build: Callable[[], Trajectory]) -> None:
    """Attach the log up to the failure (``build()``) to ``exc``, if it can be built.

    Building the log must never hide the original error, so any failure to build it just
    leaves no log.
    """
    try:
        traj = build()
        if len(traj.t) > 0:
            setattr(exc, PARTIAL_ATTRIBUTE, traj)
    except Exception:
        pass


def take_partial(exc: BaseException) -> Trajectory | None:
    """Remove and return the log a closed loop attached to ``exc`` (None if it has none)."""
    return exc.__dict__.pop(PARTIAL_ATTRIBUTE, None) if hasattr(exc, "__dict__") else None


def check_initial(controller: LoopController, initial: CarState, u1: float) -> None:
    """Refuse an initial state the closed loops cannot start from (steering, speed)."""
    w_from_steering(initial.psi, controller.params.M)  # raises outside (-M, M)
    if not math.isfinite(u1):
        raise ConfigurationError(f"initial speed u1(0) = {u1!r} is not finite")


def run_sampled(controller: LoopController, plant: Plant, initial: CarState, u1: float,
                p1: float, horizon: float, period: float, label: str,
                progress: ProgressFn | None = None) -> Trajectory:
    """Run the sampled-data closed loop.

    Parameters
    ----------
    controller : LoopController
        The tracking controller; reset here. If it has ``signals()`` (a
        :class:`~carsim.controllers.PythonController`), the signals are logged after each
        update as ``ctrl_{name}``.
    plant : Plant
        Kinematic or physics plant; reset here at ``initial`` moving at ``u1``.
    initial : CarState
        Initial configuration.
    u1, p1 : float
        Initial compensator state: drive speed [m/s], acceleration [m/s^2].
    horizon, period : float
        Length of the run and control period [s]; ``horizon / period`` an integer.
    label : str
        Name of the run in its :class:`Trajectory`.
    progress : callable(t, horizon), optional
        Called now and then with the simulated time.

    Returns
    -------
    Trajectory
        Logged at every control instant, ``N + 1`` samples.

    Raises
    ------
    ControllerSingularityError, SimulationError
        As raised by the controller's policy or the plant's checks. Any exception raised
        during the loop carries the log up to the failure (see :func:`take_partial`): its
        last sample is the failing instant, with ``nan`` commands if the controller
        raised there.
    """
    check_initial(controller, initial, u1)
    t = time_grid(horizon, period)
    n = len(t)
    meas = plant.reset(initial, u1)
    controller.reset(meas, u1, p1)
    # Logged as Python tuples and converted once at the end: cheaper per period than
    # writing rows into numpy arrays.
    state_log: list[tuple[float, float, float, float]] = []
    meas_log: list[tuple[float, float, float, float]] = []
    cmd_log: list[tuple[float, float, float, float, float]] = []
    diag_log: list[tuple[float, ...]] = []
    diag_names = tuple(plant.diagnostics())
    signals_of = getattr(controller, "signals", None)
    ctrl_log: list[dict[str, float]] | None = [] if callable(signals_of) else None
    # A physics plant exposes its generalized positions for rendering; the ideal one does not.
    qpos_of = plant.qpos if isinstance(plant, QposPlant) else None
    qpos_log: list[np.ndarray] | None = [] if qpos_of is not None else None
    times = t.tolist()
    report_every = max(1, n // 100)

    def log(m: int) -> Trajectory:
        """The first ``m`` samples as a Trajectory (``m = n`` for a complete run)."""
        if m == n:
            tm, states, meass, cmdl, diagl, qposl = (t, state_log, meas_log, cmd_log,
                                                     diag_log, qpos_log)
        else:  # a failed run: the controller may not have answered the last instant
            tm, states, meass, diagl = t[:m], state_log[:m], meas_log[:m], diag_log[:m]
            cmdl = cmd_log[:m] + [(math.nan,) * 5] * (m - len(cmd_log[:m]))
            qposl = qpos_log[:m] if qpos_log is not None else None
        state = np.array(states)
        measured = np.array(meass)
        cmds = np.array(cmdl)
        comp, inputs = cmds[:, :3], cmds[:, 3:]
        diag_arr = np.array(diagl, dtype=float).reshape(m, len(diag_names))
        signals = {name: diag_arr[:, i].copy() for i, name in enumerate(diag_names)}
        if ctrl_log:
            names = list(ctrl_log[0])
            rows = [[row.get(k, math.nan) for k in names] for row in ctrl_log[:m]]
            rows += [[math.nan] * len(names)] * (m - len(rows))
            arr = np.array(rows, dtype=float).reshape(m, len(names))
            signals.update({SIGNAL_PREFIX + k: arr[:, i].copy() for i, k in enumerate(names)})
        qpos = np.array(qposl) if qposl is not None else None
        ref = controller.reference.sample_array(tm)
        return Trajectory(label, tm, state, measured, comp, inputs, ref, controller.params.M,
                          period, signals, tuple(controller.events), qpos)

    try:
        for k in range(n):
            truth = plant.true_state()
            state_log.append((truth.x, truth.y, truth.theta, truth.psi))
            meas_log.append((meas.x, meas.y, meas.theta, meas.psi))
            if qpos_of is not None:
                qpos_log.append(qpos_of())  # type: ignore[union-attr]
            diag = plant.diagnostics()
            diag_log.append(tuple(diag[name] for name in diag_names))
            cmd = controller.update(meas, period)
            cmd_log.append((cmd.u1, cmd.p1, cmd.w, cmd.mu1, cmd.mu2))
            if ctrl_log is not None:
                ctrl_log.append(signals_of())  # type: ignore[misc]
            if k + 1 < n:
                m = plant.advance(cmd, period)
                # The controller's clock is the grid: a delayed measurement is still used at
                # the current instant, as a real controller would.
                meas = Measurement(times[k + 1], m.x, m.y, m.theta, m.psi)
            if progress is not None and k % report_every == 0:
                progress(times[k], horizon)
    except Exception as exc:
        lengths = [len(state_log), len(meas_log), len(diag_log)]
        if qpos_log is not None:
            lengths.append(len(qpos_log))
        attach_partial(exc, lambda: log(min(lengths)))
        raise
    return log(n)


#: What a segment solver returns: ``(status, message, t_end, y_end, steering, dense)``:
#: ``status`` as ``solve_ivp``'s (0 reached the end, 1 stopped at a terminal event, < 0
#: failed, with ``message``), the time [s] and state (6,) it stopped at, whether the
#: steering event stopped it, and its dense output (callable: times (n,) -> states (6, n)).
SegmentResult = tuple[int, str, float, np.ndarray, bool, "Callable[[np.ndarray], np.ndarray]"]
#: ``solve(coast, t0, s0, t_bound)``: integrate the closed loop from ``(t0, s0)`` towards
#: ``t_bound`` with the tracking law (or the coasting law if ``coast``), stopping at the
#: speed event (``|u1|`` through ``min_speed``, downwards when tracking, upwards when
#: coasting) or the steering event (``|tanh w|`` up to ``1 - steering_margin``).
SegmentSolver = Callable[[bool, float, np.ndarray, float], SegmentResult]
#: ``log(controller, segments, t_grid, horizon, label, check_finite)``: the run's log.
ContinuousLog = Callable[[DFLController, list[Segment], np.ndarray, float, str, bool],
                         Trajectory]


def scipy_segment_solver(controller: DFLController) -> SegmentSolver:
    """The segment solver of the reference run: scipy's DOP853 calling the Python law."""
    from scipy.integrate import solve_ivp  # only here: scipy dominates carsim's import time

    params = controller.params
    min_speed = controller.policy.min_speed

    def rhs_track(t: float, s: np.ndarray) -> tuple[float, ...]:
        b1, b2 = controller.demanded(t, s[0], s[1], s[2], s[3], s[4], s[5])
        mu1, mu2 = tracking_inputs(s[2], s[3], s[4], b1, b2, params)
        return extended_rhs(s, mu1, mu2, params)

    def rhs_coast(t: float, s: np.ndarray) -> tuple[float, ...]:
        b1, b2 = controller.demanded(t, s[0], s[1], s[2], s[3], s[4], s[5])
        return extended_rhs(s, *coast_inputs(s[2], b1, b2), params)

    def speed_event(t: float, s: np.ndarray) -> float:
        return abs(s[4]) - min_speed

    speed_event.terminal = True  # type: ignore[attr-defined]
    steering_bound = 1.0 - controller.policy.steering_margin

    def steering_event(t: float, s: np.ndarray) -> float:
        return steering_bound - abs(math.tanh(s[3]))

    steering_event.terminal = True  # type: ignore[attr-defined]
    steering_event.direction = -1.0  # type: ignore[attr-defined]

    def solve(coast: bool, t0: float, s0: np.ndarray, t_bound: float) -> SegmentResult:
        speed_event.direction = 1.0 if coast else -1.0  # type: ignore[attr-defined]
        sol = solve_ivp(rhs_coast if coast else rhs_track, (t0, t_bound), s0,
                        method="DOP853", rtol=CONTINUOUS_RTOL, atol=CONTINUOUS_ATOL,
                        dense_output=True, events=(speed_event, steering_event))
        return (sol.status, sol.message, float(sol.t[-1]), sol.y[:, -1].copy(),
                bool(len(sol.t_events[1])), sol.sol)

    return solve


def run_continuous(controller: LoopController, initial: CarState, u1: float, p1: float,
                   horizon: float, period: float,
                   label: str = KINEMATIC.runs[0].label) -> Trajectory:
    """Integrate the ideal closed loop (11)+(17)+(27) in continuous time.

    A controller other than :class:`DFLController` has no continuous-time law: its
    "continuous" run is the sampled loop through the ideal plant (the same as its sampled
    kinematic run, so its ``sampling_*`` metrics are zero by construction).

    The law is evaluated at every integrator stage; the result is sampled (dense output) at
    the grid ``0, period, ..., horizon``. The singularity policy acts at the instant
    ``|u1|`` reaches ``min_speed`` (an integration event): parked runs stay put afterwards,
    coasting runs integrate the coasting law until ``|u1|`` is back above ``min_speed``.

    This is the reference form (scipy's DOP853 calling the Python law);
    :func:`carsim.fast.continuous.run_continuous_fast` is its compiled form.

    Parameters and returns as :func:`run_sampled` (``period`` only sets the output grid).
    An exception raised during the integration carries the log of the segments integrated
    until then, sampled on the grid (see :func:`take_partial`).
    """
    if not isinstance(controller, DFLController):
        return run_sampled(controller, KinematicPlant(controller.params), initial, u1, p1,
                           horizon, period, label)
    return integrate_continuous(controller, initial, u1, p1, horizon, period, label,
                                scipy_segment_solver(controller), continuous_log)


def integrate_continuous(controller: DFLController, initial: CarState, u1: float, p1: float,
                         horizon: float, period: float, label: str, solve: SegmentSolver,
                         log: ContinuousLog) -> Trajectory:
    """:func:`run_continuous` of a :class:`DFLController` through the segment solver
    ``solve`` and the logger ``log``: the policy between segments is applied here."""
    check_initial(controller, initial, u1)
    t_grid = time_grid(horizon, period)
    params = controller.params
    w0 = w_from_steering(initial.psi, params.M)
    controller.reset(Measurement(0.0, initial.x, initial.y, initial.theta, initial.psi), u1, p1)

    segments: list[Segment] = []
    s0 = np.array([initial.x, initial.y, initial.theta, w0, u1, p1])
    t0, mode = 0.0, "track"
    try:
        while t0 < horizon:
            if mode == "stopped":
                segments.append((t0, horizon, s0.copy()))
                break
            status, message, t_end, y_end, steering, dense = solve(mode == "coast", t0, s0,
                                                                   horizon)
            if status < 0:
                raise SimulationError(t_end, f"continuous integration failed: {message}")
            segments.append((t0, t_end, dense))
            if status == 0:
                break
            t0, s0 = t_end, y_end
            if steering:  # the same policy as the sampled loop: park or raise
                controller.steering_limit(t0, *s0)
                s0[4] = s0[5] = 0.0
                mode = "stopped"
                continue
            if mode == "coast":
                mode = "track"
                controller.law(t0, *s0)  # records the coast_end event
                continue
            controller.law(t0, *s0)  # applies the policy: parks, raises, or starts coasting
            if controller.stopped:
                s0[4] = s0[5] = 0.0
                mode = "stopped"
            else:
                mode = "coast"
    except Exception as exc:
        done_segments = segments or [(0.0, 0.0, s0.copy())]
        reached = done_segments[-1][1]
        attach_partial(exc, lambda: log(
            controller, done_segments, t_grid[t_grid <= reached + 1e-12], horizon, label,
            False))
        raise
    return log(controller, segments, t_grid, horizon, label, True)


def continuous_log(controller: DFLController, segments: list[Segment],
                    t_grid: np.ndarray, horizon: float, label: str,
                    check_finite: bool = True) -> Trajectory:
    """Sample the integrated segments on ``t_grid`` and evaluate the law there."""
    params = controller.params
    min_speed = controller.policy.min_speed
    states = np.empty((len(t_grid), 6))
    done = np.zeros(len(t_grid), dtype=bool)
    for _, end, seg in segments:
        idx = np.flatnonzero(~done & (t_grid <= end + 1e-12))
        if seg is segments[-1][2]:
            idx = np.flatnonzero(~done)
        if len(idx):
            states[idx] = seg if isinstance(seg, np.ndarray) else seg(
                np.minimum(t_grid[idx], end)).T
            done[idx] = True
    if check_finite and not np.all(np.isfinite(states)):
        raise SimulationError(horizon, "continuous closed loop produced non-finite states")

    inputs = np.empty((len(t_grid), 2))
    stopped_from = next((s for s, _, seg in segments if isinstance(seg, np.ndarray)), math.inf)
    # Plain floats (tolist): the law is written for them and runs ~2x slower on numpy scalars.
    for i, (ti, s) in enumerate(zip(t_grid.tolist(), states.tolist(), strict=True)):
        if ti >= stopped_from:
            inputs[i] = (0.0, 0.0)
            continue
        b1, b2 = controller.demanded(ti, *s)
        if abs(s[4]) < min_speed:
            inputs[i] = coast_inputs(s[2], b1, b2)
        else:
            inputs[i] = tracking_inputs(s[2], s[3], s[4], b1, b2, params)
    psi = np.array([steering_from_w(w, params.M) for w in states[:, 3]])
    state = np.column_stack([states[:, :3], psi])
    ref = controller.reference.sample_array(t_grid)
    return Trajectory(label, t_grid, state, state.copy(), states[:, 3:6][:, [1, 2, 0]],
                      inputs, ref, params.M, None, {}, tuple(controller.events))


__all__ = ["PARTIAL_ATTRIBUTE", "SIGNAL_PREFIX", "ContinuousLog", "LoopController",
           "SegmentResult", "SegmentSolver", "attach_partial", "check_initial",
           "continuous_log", "integrate_continuous", "run_continuous", "run_sampled",
           "scipy_segment_solver",
           "take_partial", "time_grid"]
