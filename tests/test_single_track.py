"""CommonRoad's ST and STD models in carsim: agreement with ``vehiclemodels``, the deliberate
differences (low speed, reversing, the kinematic sideslip rate), and the plant.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
import pytest

from carsim.errors import ConfigurationError
from carsim.kinematic_plant import KinematicPlant
from carsim.kinematics import CarParams, CarState
from carsim.plant import Command
from carsim.vehicle import PRESETS, VehicleParams, preset, single_track, tyres
from carsim.vehicle.params import TyreParams
from carsim.vehicle.plant import DIAGNOSTICS, SingleTrackPlant
from carsim.vehicle.single_track import (
    G,
    acceleration_constraints,
    st_rhs,
    std_rhs,
    steering_constraints,
)

vehiclemodels = pytest.importorskip("vehiclemodels")
from vehiclemodels.utils import tire_model  # noqa: E402
from vehiclemodels.utils.longitudinal_parameters import LongitudinalParameters  # noqa: E402
from vehiclemodels.utils.steering_parameters import SteeringParameters  # noqa: E402
from vehiclemodels.utils.tireParameters import TireParameters  # noqa: E402
from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st  # noqa: E402
from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std  # noqa: E402
from vehiclemodels.vehicle_parameters import VehicleParameters, setup_vehicle_parameters  # noqa: E402

#: Agreement asked of the right-hand sides (relative, per component) and of trajectories
#: (absolute, every state) with CommonRoad's implementation: the issue's figures.
RHS_RTOL = 1e-12
TRAJECTORY_ATOL = 1e-9
#: Random samples per model and parameter set (the issue asks for at least 10 000).
SAMPLES = 10_000

COMMONROAD_IDS = {"ford_escort": 1, "bmw_320i": 2, "vw_vanagon": 3}


def commonroad_params(p: VehicleParams, model: str) -> VehicleParameters:
    """CommonRoad's parameter object for ``p`` (their own file for their cars).

    Their ST takes its stiffness and friction from the tyre (``-p_ky1 / p_dy1``, ``p_dy1``):
    for ``model = "st"`` the tyre carries ``p``'s ``C_Sf = C_Sr`` and ``mu``.
    """
    if p.name in COMMONROAD_IDS and p == preset(p.name):
        return setup_vehicle_parameters(vehicle_id=COMMONROAD_IDS[p.name])
    if model == "st" and (p.C_Sf != p.C_Sr or p.mu != p.tyre.p_dy1):
        raise ValueError("CommonRoad's ST takes one cornering stiffness, -p_ky1 / p_dy1")
    cr = VehicleParameters()
    cr.m, cr.I_z, cr.a, cr.b, cr.h_s = p.m, p.I_z, p.l_f, p.l_r, p.h_cg
    cr.R_w, cr.I_y_w, cr.T_sb, cr.T_se = p.R_w, p.I_y_w, p.T_sb, p.T_se
    cr.steering = SteeringParameters(min=p.delta_min, max=p.delta_max, v_min=p.delta_rate_min,
                                     v_max=p.delta_rate_max)
    cr.longitudinal = LongitudinalParameters(v_min=p.v_min, v_max=p.v_max,
                                             v_switch=p.v_switch, a_max=p.a_max)
    tyre = dataclasses.asdict(p.tyre)
    if model == "st" and p.C_Sf != -p.tyre.p_ky1 / p.tyre.p_dy1:
        tyre["p_ky1"] = -p.C_Sf * p.tyre.p_dy1
    cr.tire = TireParameters(**tyre)
    return cr


def st_comparable(p: VehicleParams, axle: str) -> VehicleParams:
    """``p`` with both ST stiffnesses set to one axle's and ``mu = p_dy1`` (CommonRoad's form)."""
    cs = p.C_Sf if axle == "front" else p.C_Sr
    return dataclasses.replace(p, C_Sf=cs, C_Sr=cs, mu=p.tyre.p_dy1)


#: (label, parameters) of every ST comparison: the CommonRoad cars and the paper car as
#: shipped; f1tenth's unequal axles twice, each axle's stiffness on both (CommonRoad's ST
#: has one) — the unequal pair itself is checked by the understeer gradient below.
ST_CASES = [(n, preset(n)) for n in ("paper", "ford_escort", "bmw_320i", "vw_vanagon")] + [
    (f"f1tenth_{axle}", st_comparable(preset("f1tenth"), axle)) for axle in ("front", "rear")]
STD_CASES = [(n, preset(n)) for n in PRESETS]


def random_states(p: VehicleParams, n: int, wheels: bool, seed: int) -> np.ndarray:
    """``n`` random states over the car's range, a third of them at low speed."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(1.1 * p.v_min, 1.1 * p.v_max, n)
    low = rng.random(n) < 1 / 3
    v[low] = rng.uniform(-0.4, 0.4, low.sum())
    cols = [rng.uniform(-100, 100, n), rng.uniform(-100, 100, n),
            rng.uniform(1.1 * p.delta_min, 1.1 * p.delta_max, n), v,
            rng.uniform(-10, 10, n), rng.uniform(-2, 2, n), rng.uniform(-0.6, 0.6, n)]
    if wheels:
        roll = np.abs(v) / p.R_w
        cols += [roll * rng.uniform(0.5, 1.5, n) * rng.choice([1, 1, 1, -1], n),
                 roll * rng.uniform(0.5, 1.5, n) * rng.choice([1, 1, 1, -1], n)]
    return np.column_stack(cols)


def random_inputs(p: VehicleParams, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    rate = 1.5 * p.delta_rate_max if math.isfinite(p.delta_rate_max) else 3.0
    return np.column_stack([rng.uniform(-rate, rate, n),
                            rng.uniform(-1.5 * p.a_max, 1.5 * p.a_max, n)])


def max_relative_error(ours: Callable[[list[float], list[float]], list[float]],
                       theirs: Callable[[list[float], list[float]], list[float]],
                       states: np.ndarray, inputs: np.ndarray) -> float:
    worst = 0.0
    for x, u in zip(states.tolist(), inputs.tolist(), strict=True):
        a = np.array(ours(list(x), u))
        b = np.array(theirs(list(x), u))  # a copy: CommonRoad's STD clamps x in place
        err = np.abs(a - b)
        nz = err > 0
        if nz.any():
            worst = max(worst, float(np.max(err[nz] / np.abs(b[nz]))))
    return worst


# -- agreement with CommonRoad ---------------------------------------------------------

@pytest.mark.parametrize(("label", "p"), ST_CASES, ids=[c[0] for c in ST_CASES])
def test_st_rhs_agrees_with_commonroad(label: str, p: VehicleParams) -> None:
    cr = commonroad_params(p, "st")
    err = max_relative_error(lambda x, u: st_rhs(x, u, p, "commonroad"),
                             lambda x, u: vehicle_dynamics_st(x, u, cr),
                             random_states(p, SAMPLES, False, 1), random_inputs(p, SAMPLES, 2))
    assert err <= RHS_RTOL


@pytest.mark.slow
@pytest.mark.parametrize(("label", "p"), STD_CASES, ids=[c[0] for c in STD_CASES])
def test_std_rhs_agrees_with_commonroad(label: str, p: VehicleParams) -> None:
    cr = commonroad_params(p, "std")
    err = max_relative_error(lambda x, u: std_rhs(x, u, p, "commonroad"),
                             lambda x, u: vehicle_dynamics_std(x, u, cr),
                             random_states(p, SAMPLES, True, 3), random_inputs(p, SAMPLES, 4))
    assert err <= RHS_RTOL


def test_tyre_forces_agree_with_commonroad() -> None:
    p = preset("ford_escort").tyre
    rng = np.random.default_rng(5)
    for _ in range(SAMPLES // 10):
        kappa, alpha = rng.uniform(-1.5, 1.5), rng.uniform(-0.8, 0.8)
        gamma, F_z = rng.uniform(-0.1, 0.1), rng.uniform(0.0, 8000.0)
        assert tyres.longitudinal(kappa, gamma, F_z, p) == tire_model.formula_longitudinal(
            kappa, gamma, F_z, p)
        F0_y, mu_y = tyres.lateral(alpha, gamma, F_z, p)
        assert [F0_y, mu_y] == tire_model.formula_lateral(alpha, gamma, F_z, p)
        F0_x = tyres.longitudinal(kappa, 0.0, F_z, p)
        assert tyres.longitudinal_combined(kappa, alpha, F0_x, p) == \
            tire_model.formula_longitudinal_comb(kappa, alpha, F0_x, p)
        assert tyres.lateral_combined(kappa, alpha, gamma, mu_y, F_z, F0_y, p) == \
            tire_model.formula_lateral_comb(kappa, alpha, gamma, mu_y, F_z, F0_y, p)


def rk4(rhs: Callable[[list[float], list[float]], Sequence[float]], x0: Sequence[float],
        inputs: np.ndarray, h: float, substeps: int) -> np.ndarray:
    """Classical RK4, inputs held over each of their intervals; the states after each."""
    x = np.array(x0, dtype=float)
    out = []
    dt = h / substeps
    for u in inputs.tolist():
        for _ in range(substeps):
            k1 = np.array(rhs(x.tolist(), u))
            k2 = np.array(rhs((x + 0.5 * dt * k1).tolist(), u))
            k3 = np.array(rhs((x + 0.5 * dt * k2).tolist(), u))
            k4 = np.array(rhs((x + dt * k3).tolist(), u))
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x.copy())
    return np.array(out)


def input_sequence(p: VehicleParams, n: int, seed: int, creep: bool = False) -> np.ndarray:
    """Piecewise-constant steering rate and acceleration that drive through the limits;
    ``creep``: a steady -0.12 then +0.12 m/s^2 instead (0.3 -> 0.06 -> 0.3 m/s in 4 s)."""
    rng = np.random.default_rng(seed)
    rate = min(p.delta_rate_max, 1.0)
    acc = (np.where(np.arange(n) < n // 2, -0.12, 0.12) if creep
           else rng.uniform(-0.3 * p.a_max, 0.3 * p.a_max, n))
    return np.column_stack([rng.uniform(-1.5 * rate, 1.5 * rate, n), acc])


#: (preset, model, initial speed [m/s]); 0.3 m/s starts take the "creep" inputs through
#: CommonRoad's low-speed switch (ST: 0.1 m/s) and blend (STD).
TRAJECTORY_CASES = [("ford_escort", "st", 8.0), ("ford_escort", "std", 8.0),
                    ("f1tenth", "std", 2.0), ("paper", "st", 1.0), ("paper", "std", 1.0),
                    ("bmw_320i", "std", 0.15), ("ford_escort", "st", 0.3),
                    ("paper", "st", 0.3), ("paper", "std", 0.3), ("f1tenth", "st", 0.3)]
#: The creeping cases take 0.2 ms steps: several seconds each.
TRAJECTORY_PARAMS = [pytest.param(*c, id="{}-{}-{}".format(*c),
                                  marks=[pytest.mark.slow] if c[2] == 0.3 else [])
                     for c in TRAJECTORY_CASES]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "model", "v0"), TRAJECTORY_PARAMS)
def test_trajectories_agree_with_commonroad(name: str, model: str, v0: float) -> None:
    """4 s of random inputs (through the limits, and across the low-speed switch for the
    slow starts), the same RK4 on both right-hand sides."""
    p = preset(name)
    if model == "st" and name == "f1tenth":
        p = st_comparable(p, "front")
    cr = commonroad_params(p, model)
    beta0 = 0.0
    x0 = [0.0, 0.0, 0.05, v0, 0.3, 0.0, beta0]
    if model == "st":
        ours, theirs = (lambda x, u: st_rhs(x, u, p, "commonroad"),
                        lambda x, u: vehicle_dynamics_st(x, u, cr))
    else:
        x0 += [v0 / p.R_w, v0 / p.R_w]
        ours, theirs = (lambda x, u: std_rhs(x, u, p, "commonroad"),
                        lambda x, u: vehicle_dynamics_std(x, u, cr))
    creep = v0 == 0.3
    inputs = input_sequence(p, 40, 6, creep=creep)
    # creeping, the tyres' time constants shrink with v (~0.3 ms at 0.1 m/s on the paper
    # car): RK4 needs 0.2 ms steps to stay stable there
    substeps = 500 if creep else 50
    a = rk4(ours, x0, inputs, 0.1, substeps)
    b = rk4(theirs, x0, inputs, 0.1, substeps)
    assert np.all(np.isfinite(b))
    assert np.max(np.abs(a - b)) <= TRAJECTORY_ATOL


def test_carsim_mode_is_commonroad_forward_above_the_low_speed_band() -> None:
    for name in ("paper", "f1tenth", "ford_escort"):
        p = preset(name)
        states = random_states(p, 3000, True, 7)
        states = states[states[:, 3] >= single_track.ST_BLEND[1]]
        states[:, 7:] = np.abs(states[:, 7:])
        inputs = random_inputs(p, len(states), 8)
        compared = 0
        for x, u in zip(states.tolist(), inputs.tolist(), strict=True):
            assert st_rhs(x[:7], u, p) == st_rhs(x[:7], u, p, "commonroad")
            u_wf = (x[3] * math.cos(x[6]) * math.cos(x[2])
                    + (x[3] * math.sin(x[6]) + p.l_f * x[5]) * math.sin(x[2]))
            if (x[3] > STD_EXACT_SPEED
                    and min(u_wf, x[3] * math.cos(x[6])) >= single_track.STD_V_MIN):
                assert std_rhs(x, u, p) == std_rhs(x, u, p, "commonroad")
                compared += 1
        assert compared > 300


#: Speed above which CommonRoad's STD weight tanh((v - v_s) / v_b) is 1 in floating point
#: (tanh(x) == 1.0 from x = 19.1) [m/s].
STD_EXACT_SPEED = single_track.STD_V_S + 19.1 * single_track.STD_V_B


# -- physics checks beyond CommonRoad --------------------------------------------------

#: The equilibrium is a 2x2 solve of the affine RHS: rounding only.
UNDERSTEER_RTOL = 1e-9


def test_st_understeer_gradient_with_unequal_axles() -> None:
    """Steady turning of the linear ST: delta - L psi_dot / v = K |v| psi_dot / g with
    K = (1 / C_Sf - 1 / C_Sr) / mu (the textbook linear bicycle), f1tenth's own axles."""
    p = preset("f1tenth")
    K = (1 / p.C_Sf - 1 / p.C_Sr) / p.mu
    for v, delta in ((2.0, 0.05), (5.0, 0.1), (-1.0, 0.08)):
        def yaw_beta_rates(r: float, b: float, v: float = v, delta: float = delta) -> np.ndarray:
            f = st_rhs([0.0, 0.0, delta, v, 0.0, r, b], [0.0, 0.0], p)
            return np.array([f[5], f[6]])
        # the ST is affine in (psi_dot, beta): solve for the equilibrium
        f0 = yaw_beta_rates(0.0, 0.0)
        A = np.column_stack([yaw_beta_rates(1.0, 0.0) - f0, yaw_beta_rates(0.0, 1.0) - f0])
        r, _ = np.linalg.solve(A, -f0)
        # backing up, the tyres turned half a turn: the same relation in |v|
        assert delta - p.L * r / v == pytest.approx(K * abs(v) * r / G, rel=UNDERSTEER_RTOL,
                                                         abs=1e-15)


#: Largest change of carsim's ST right-hand side across 2e-9 m/s of speed at the band's
#: edges and CommonRoad's switch: continuous, so Lipschitz (~1e3 here) times 2e-9.
BLEND_JUMP_TOLERANCE = 1e-5


def test_st_low_speed_blend_is_continuous_where_commonroad_jumps() -> None:
    p = preset("paper")
    delta = 0.4
    beta = math.atan(math.tan(delta) * p.l_r / p.L)

    def rhs_at(v: float, mode: single_track.Mode) -> np.ndarray:
        r = v * math.cos(beta) * math.tan(delta) / p.L
        return np.array(st_rhs([0.0, 0.0, delta, v, 0.0, r, beta], [0.1, 0.2], p, mode))

    eps = 1e-9
    jump_cr = np.max(np.abs(rhs_at(0.1 + eps, "commonroad") - rhs_at(0.1 - eps, "commonroad")))
    assert jump_cr > 0.1  # CommonRoad's switch: O(1) jump of the yaw and sideslip rates
    lo, hi = single_track.ST_BLEND
    for v in (lo, single_track.ST_SWITCH, hi, -lo, -hi):
        assert np.max(np.abs(rhs_at(v + eps, "carsim") - rhs_at(v - eps, "carsim"))
                      ) < BLEND_JUMP_TOLERANCE
    assert single_track.st_weight(lo) == 0.0 and single_track.st_weight(-lo) == 0.0
    assert single_track.st_weight(hi) == 1.0 and single_track.st_weight(-hi) == 1.0
    assert np.array_equal(rhs_at(hi, "carsim"), rhs_at(hi, "commonroad"))


def test_std_weight_vanishes_at_standstill() -> None:
    assert single_track.std_weight(0.0) == 0.0
    assert single_track.std_weight(0.0, "commonroad") > 0.0
    for v in (0.1, 0.2, 0.7):
        assert single_track.std_weight(v) == single_track.std_weight(v, "commonroad")
        assert single_track.std_weight(-v) == single_track.std_weight(v)


#: Kinematic-regime integration: beta must stay on atan(l_r tan(delta) / L) to the
#: integrator's accuracy (RK4, 1 ms steps, smooth inputs).
KINEMATIC_BETA_TOLERANCE = 1e-9


def test_kinematic_sideslip_rate_is_exact_in_carsim_mode() -> None:
    """CommonRoad's kinematic d beta/dt squares tan^2(delta): beta drifts off the kinematic
    sideslip while the steering moves; carsim's stays on it."""
    p = preset("ford_escort")
    x0 = [0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0]
    inputs = np.array([[0.4, 0.0]] * 20)  # steer from 0 to 0.8 rad at 0.4 rad/s, creeping
    for mode, drifts in (("carsim", False), ("commonroad", True)):
        xs = rk4(lambda x, u, m=mode: st_rhs(x, u, p, m), x0, inputs, 0.1, 100)
        beta_ks = np.arctan(np.tan(xs[:, 2]) * p.l_r / p.L)
        off = np.max(np.abs(xs[:, 6] - beta_ks))
        if drifts:
            assert off > 1e-3
        else:
            assert off < KINEMATIC_BETA_TOLERANCE
            r_ks = xs[:, 3] * np.cos(beta_ks) * np.tan(xs[:, 2]) / p.L
            assert np.max(np.abs(xs[:, 5] - r_ks)) < KINEMATIC_BETA_TOLERANCE


def test_st_backing_up_is_stable_in_carsim_mode() -> None:
    """Backing up at 1 m/s with a disturbed yaw rate: carsim's tyres damp it back to the
    steady turn; CommonRoad's ST (yaw damping ~ 1/v of the wrong sign) diverges."""
    p = preset("paper")
    x0 = [0.0, 0.0, 0.1, -1.0, 0.0, 0.3, 0.0]
    inputs = np.zeros((20, 2))
    ours = rk4(lambda x, u: st_rhs(x, u, p), x0, inputs, 0.1, 100)
    theirs = rk4(lambda x, u: st_rhs(x, u, p, "commonroad"), x0, inputs, 0.1, 100)
    r_kin = -1.0 * 0.1 / p.L
    assert abs(ours[-1, 5] - r_kin) < 0.01 * abs(r_kin)
    assert not np.all(np.isfinite(theirs[-1])) or abs(theirs[-1, 5]) > 100 * abs(r_kin)


def test_std_rolls_backwards_as_it_rolls_forwards_in_carsim_mode() -> None:
    """Rolling straight at the wheels' speed, no torque, backwards is the mirror image of
    forwards in carsim's STD (the tyre's drag of its shifts p_hx1, p_vx1 resists the motion
    both ways); CommonRoad's STD is purely kinematic backing up (its weight
    tanh((v - v_s) / v_b) vanishes for v < 0): no tyre at all."""
    p = preset("ford_escort")
    for v in (2.0, 0.5):
        fwd = [0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v / p.R_w, v / p.R_w]
        back = [0.0, 0.0, 0.0, -v, 0.0, 0.0, 0.0, -v / p.R_w, -v / p.R_w]
        f, b = std_rhs(fwd, [0.0, 0.0], p), std_rhs(back, [0.0, 0.0], p)
        assert f[3] < 0  # the tyre's rolling drag
        assert [b[0], b[3], b[7], b[8]] == [-f[0], -f[3], -f[7], -f[8]]
        assert single_track.std_weight(-v, "commonroad") < 1e-12
        assert abs(std_rhs(back, [0.0, 0.0], p, "commonroad")[3]) < 1e-9


def test_acceleration_limit_in_the_direction_of_travel() -> None:
    p = preset("ford_escort")
    v = 2 * p.v_switch
    assert acceleration_constraints(v, 20.0, p) == acceleration_constraints(
        v, 20.0, p, "commonroad") == p.a_max / 2
    assert acceleration_constraints(-v, -20.0, p) == -p.a_max / 2  # power-limited backing up
    assert acceleration_constraints(-v, -20.0, p, "commonroad") == -p.a_max
    assert acceleration_constraints(-v, 20.0, p) == p.a_max  # braking: not power-limited
    assert acceleration_constraints(p.v_max, 1.0, p) == 0.0
    assert acceleration_constraints(p.v_min, -1.0, p) == 0.0


def test_steering_constraints() -> None:
    p = preset("ford_escort")
    assert steering_constraints(0.0, 1.0, p) == 0.4
    assert steering_constraints(0.0, -1.0, p) == -0.4
    assert steering_constraints(0.0, 0.1, p) == 0.1
    assert steering_constraints(p.delta_max, 0.1, p) == 0.0
    assert steering_constraints(p.delta_max, -0.1, p) == -0.1
    assert steering_constraints(p.delta_min, -0.1, p) == 0.0


def test_unknown_mode_is_a_configuration_error() -> None:
    with pytest.raises(ConfigurationError, match="single-track mode 'exact' unknown"):
        SingleTrackPlant(CarParams(), preset("paper"), mode="exact")  # type: ignore[arg-type]


# -- the plant -------------------------------------------------------------------------

def hold(t: float, u1: float, psi: float, M: float, p1: float = 0.0) -> Command:
    """A command holding steering ``psi`` and speed ``u1 + p1 tau``."""
    return Command(t, u1, p1, 0.0, math.atanh(psi / M), 0.0, M)


def test_plant_measures_the_rear_axle() -> None:
    p = preset("ford_escort")
    cp = CarParams(L=p.L, M=0.8)
    plant = SingleTrackPlant(cp, p)
    m = plant.reset(CarState(1.0, 2.0, 0.5, 0.2), 3.0)
    x = plant.state()
    assert (m.x, m.y, m.theta, m.psi) == pytest.approx(
        (x[0] - p.l_r * math.cos(x[4]), x[1] - p.l_r * math.sin(x[4]), x[4], x[2]), abs=1e-15)
    assert (m.x, m.y, m.theta, m.psi) == pytest.approx((1.0, 2.0, 0.5, 0.2), abs=1e-15)
    assert x[3] * math.cos(x[6]) == pytest.approx(3.0, rel=1e-15)  # rear-axle speed u1
    assert tuple(plant.diagnostics()) == DIAGNOSTICS


#: Integrator tolerance on the plant's steering angle at a limit or on the command [rad]:
#: the adaptive steps overshoot the kink of the limit by at most this.
STEERING_ATOL = 1e-6


#: Open loop at walking pace, steering within 0.15 rad: the single-track car is the
#: kinematic car up to its tyre slip (a_y < 0.1 m/s^2 here) and, for ST, its linearised
#: steering (0.7 % less turning at 0.15 rad); either moves it by under this in 3 s [m].
WALKING_OPEN_LOOP_TOLERANCE = 2e-3


def ramp_steering(plant: SingleTrackPlant | KinematicPlant, M: float, psi_end: float,
                  periods: int) -> None:
    """Steer from 0 to ``psi_end`` over the first third, speed 0.5 -> 0.5 + 0.001 periods."""
    third = periods // 3
    for k in range(periods):
        w = math.atanh(min(psi_end, psi_end * k / third) / M)
        w_next = math.atanh(min(psi_end, psi_end * (k + 1) / third) / M)
        plant.advance(Command(0.01 * k, 0.5 + 0.001 * k, 0.1, 0.0, w, (w_next - w) / 0.01, M),
                      0.01)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["st", "std"])
def test_plant_is_the_kinematic_car_at_walking_pace(model: str) -> None:
    p = preset("paper")
    cp = CarParams(L=p.L, M=p.delta_max)
    car = SingleTrackPlant(cp, p, model=model)  # type: ignore[arg-type]
    kin = KinematicPlant(cp)
    for plant in (car, kin):
        plant.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.5)
        ramp_steering(plant, cp.M, 0.15, 300)
    a, b = car.true_state(), kin.true_state()
    assert math.hypot(a.x - b.x, a.y - b.y) < WALKING_OPEN_LOOP_TOLERANCE
    assert a.theta == pytest.approx(b.theta, abs=WALKING_OPEN_LOOP_TOLERANCE)
    assert a.psi == pytest.approx(b.psi, abs=STEERING_ATOL)
    assert car.diagnostics()["speed"] == pytest.approx(0.8, abs=2e-3)


#: Yaw rate per speed after 2 s at 0.3 m/s: the tyres' slip (a_y ~ 0.1 m/s^2) and the STD's
#: 2 % kinematic share at that speed keep it within this of the limit formula [-].
CURVATURE_RTOL = 0.01

@pytest.mark.slow

def test_st_turns_less_than_the_kinematic_car_at_large_steering() -> None:
    """The known small-angle limitation of CommonRoad's ST (module docstring): at 0.8 rad
    and 0.3 m/s its yaw rate is v delta / L (v at the CoM); STD's is the kinematic
    u1 tan(delta) / L (u1 the rear axle's speed)."""
    p = preset("paper")
    cp = CarParams(L=p.L, M=p.delta_max)
    delta = 0.8
    for model, rear_axle in (("st", False), ("std", True)):
        car = SingleTrackPlant(cp, p, model=model)  # type: ignore[arg-type]
        car.reset(CarState(0.0, 0.0, 0.0, delta), 0.3)
        for k in range(200):
            car.advance(hold(0.01 * k, 0.3, delta, cp.M), 0.01)
        x = car.state()
        if rear_axle:
            assert x[5] / (x[3] * math.cos(x[6])) == pytest.approx(math.tan(delta) / p.L,
                                                                   rel=CURVATURE_RTOL)
        else:
            assert x[5] / x[3] == pytest.approx(delta / p.L, rel=CURVATURE_RTOL)


def test_plant_reports_the_steering_rate_limit() -> None:
    p = preset("ford_escort")  # 0.4 rad/s
    cp = CarParams(L=p.L, M=0.8)
    plant = SingleTrackPlant(cp, p)
    plant.reset(CarState(0.0, 0.0, 0.0, 0.0), 5.0)
    slow = Command(0.0, 5.0, 0.0, 0.0, 0.0, 0.2, cp.M)  # 0.16 rad/s at tau = 0
    plant.advance(slow, 0.1)
    d = plant.diagnostics()
    assert d["steering_rate_limited"] == 0.0 and d["steering_rate_excess"] == 0.0
    fast = Command(0.1, 5.0, 0.0, 0.0, math.atanh(plant.state()[2] / cp.M), 2.0, cp.M)
    plant.advance(fast, 0.1)  # 1.6 rad/s wanted
    d = plant.diagnostics()
    assert d["steering_rate_limited"] == 1.0
    assert d["steering_rate_excess"] > 1.0
    assert d["steering_error"] > 0.1  # the steering lags the command
    assert d["steering_angle_limited"] == 0.0


def test_plant_reports_the_steering_angle_limit() -> None:
    p = preset("f1tenth")  # +-0.4189 rad
    cp = CarParams(L=p.L, M=0.4)
    plant = SingleTrackPlant(cp, p)
    plant.reset(CarState(0.0, 0.0, 0.0, 0.39), 2.0)
    plant.advance(hold(0.0, 2.0, 0.6, 1.0), 0.2)  # a command beyond the car's steering
    d = plant.diagnostics()
    assert d["steering_angle_limited"] == 1.0
    assert plant.state()[2] == pytest.approx(p.delta_max, abs=STEERING_ATOL)
    assert d["steering_error"] == pytest.approx(0.6 - p.delta_max, abs=STEERING_ATOL)


def test_plant_reports_the_acceleration_limit() -> None:
    p = preset("f1tenth")
    cp = CarParams(L=p.L, M=0.4)
    plant = SingleTrackPlant(cp, p)
    plant.reset(CarState(0.0, 0.0, 0.0, 0.0), 1.0)
    plant.advance(hold(0.0, 1.0, 0.0, cp.M, p1=20.0), 0.1)  # 20 m/s^2 > a_max = 9.51
    d = plant.diagnostics()
    assert d["acceleration_limited"] == 1.0
    assert d["acceleration_excess"] > 10.0
    assert plant.state()[3] == pytest.approx(1.0 + 0.951, rel=1e-3)


def test_plant_rejects_a_mismatched_car() -> None:
    with pytest.raises(ConfigurationError, match="wheelbase L = 1.0 m of the controller"):
        SingleTrackPlant(CarParams(L=1.0, M=0.4), preset("f1tenth"))
    with pytest.raises(ConfigurationError, match="steering limit M"):
        SingleTrackPlant(CarParams(L=preset("f1tenth").L, M=1.0), preset("f1tenth"))


def test_tyre_parameters_reach_the_std() -> None:
    p = preset("paper")
    slick = dataclasses.replace(p, tyre=dataclasses.replace(p.tyre, p_dy1=0.3))
    x = [0.0, 0.0, 0.3, 3.0, 0.0, 0.0, 0.0, 20.0, 20.0]
    assert std_rhs(x, [0.0, 0.0], p) != std_rhs(x, [0.0, 0.0], slick)
    assert isinstance(slick.tyre, TyreParams)


# -- closed loop: the paper's controller driving the single-track car ------------------

def closed_loop(name: str, plant: SingleTrackPlant | KinematicPlant, horizon: float | None = None):
    from carsim.scenario import get_scenario
    from carsim.simulate import run_sampled

    sc = get_scenario(name)
    return run_sampled(sc.controller(), plant, sc.initial, sc.u1, sc.p1,
                       sc.horizon if horizon is None else horizon, sc.control_period, name)


def max_distance(a, b) -> float:  # type: ignore[no-untyped-def]
    return float(np.max(np.hypot(a.state[:, 0] - b.state[:, 0], a.state[:, 1] - b.state[:, 1])))


def tracking_error(run) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.hypot(run.state[:, 0] - run.reference[:, 0, 0],
                    run.state[:, 1] - run.reference[:, 0, 1])


def paper_plant(model: str = "st", mode: single_track.Mode = "carsim") -> SingleTrackPlant:
    return SingleTrackPlant(CarParams(), preset("paper"), model=model,  # type: ignore[arg-type]
                            mode=mode)


#: The scenarios' own bounds for the MuJoCo car: steady tracking error on the circle and
#: final distance to the parking goal [m] (carsim.scenario).
CIRCLE_STEADY_ERROR = 0.01
#: Half the circle's 400 s: the start transient (13 m off the path) has settled by 150 s,
#: where the last quarter begins.
CIRCLE_HORIZON = 200.0
PARKING_GOAL_DISTANCE = 0.01
#: Low-speed treatment vs CommonRoad's switch on the paper's parking: the creep through
#: 0.1 m/s moves the car by ~0.5 mm (measured 4.8e-4 m); bound with margin [m].
LOW_SPEED_EFFECT = 2e-3
#: The shuttle (steering under 0.26 rad, reversing through zero at 0.25 m/s): how close
#: each model stays to the kinematic car [m]; measured 5.1e-4 (ST) and 2.3e-3 (STD: slip
#: of the magic-formula tyre, including its slip-induced side force r_vy1).
SHUTTLE_DISTANCE = {"st": 2e-3, "std": 5e-3}


@pytest.mark.slow
def test_circle_tracked_at_walking_pace() -> None:
    run = closed_loop("circle", paper_plant(), horizon=CIRCLE_HORIZON)
    steady = tracking_error(run)[3 * len(run.t) // 4:]
    assert steady.max() < CIRCLE_STEADY_ERROR
    assert run.signals["steering_rate_limited"].max() == 0.0


@pytest.mark.slow
def test_parking_low_speed_treatment_does_not_disturb_the_loop() -> None:
    ours = closed_loop("parking", paper_plant())
    theirs = closed_loop("parking", paper_plant(mode="commonroad"))
    assert np.abs(ours.signals["speed"]).min() < 1e-3  # it does creep through the band
    assert max_distance(ours, theirs) < LOW_SPEED_EFFECT
    for run in (ours, theirs):
        assert tracking_error(run)[-1] < PARKING_GOAL_DISTANCE


@pytest.mark.slow
@pytest.mark.parametrize("model", ["st", "std"])
def test_shuttle_reverses_through_zero(model: str) -> None:
    ours = closed_loop("shuttle", paper_plant(model))
    kin = closed_loop("shuttle", KinematicPlant(CarParams()))
    speed = ours.signals["speed"]
    assert speed.min() < -0.1 and speed.max() > 0.1
    assert max_distance(ours, kin) < SHUTTLE_DISTANCE[model]
