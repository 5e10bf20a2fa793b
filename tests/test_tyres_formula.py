"""The MuJoCo car's zero-camber tyre formula (carsim.vehicle.tyres.forces_c) against
CommonRoad's four functions (vehiclemodels), and its two rearrangements on their own."""

from __future__ import annotations

import math
import sys
from decimal import Decimal, localcontext

import numpy as np
import pytest

from carsim.vehicle import tyres
from carsim.vehicle.presets import PRESETS, preset

pytest.importorskip("vehiclemodels")
from vehiclemodels.utils import tire_model  # noqa: E402

#: Samples per preset and slip scale: a few hundred microseconds of Python each.
SAMPLES = 300
#: ``1 / sqrt(1 + x^2)`` against the exact value: its four roundings, in ulp.
COS_ATAN_ULP = 2.0


def _commonroad(kappa: float, alpha: float, F_z: float,
                p: tyres.TyreParams) -> tuple[float, float]:
    F0_x = tire_model.formula_longitudinal(kappa, 0, F_z, p)
    F0_y, mu_y = tire_model.formula_lateral(alpha, 0, F_z, p)
    return (tire_model.formula_longitudinal_comb(kappa, alpha, F0_x, p),
            tire_model.formula_lateral_comb(kappa, alpha, 0, mu_y, F_z, F0_y, p))


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_forces_within_a_few_ulp_of_commonroad(name: str) -> None:
    p = preset(name).tyre
    rng = np.random.default_rng(11)
    eps = sys.float_info.epsilon
    worst = 0.0
    for scale in (1.5, 0.1, 1e-3):
        for _ in range(SAMPLES):
            kappa, alpha = float(rng.uniform(-scale, scale)), float(rng.uniform(-scale, scale))
            F_z = float(rng.uniform(1.0, 8000.0))
            ours = tyres.forces(kappa, alpha, F_z, p)
            theirs = _commonroad(kappa, alpha, F_z, p)
            for got, want, mu in zip(ours, theirs, (p.p_dx1, p.p_dy1), strict=True):
                worst = max(worst, abs(got - want) / (eps * abs(mu) * F_z))
    assert worst <= tyres.FORCES_ULP


def test_no_load_no_force() -> None:
    assert tyres.forces(0.3, -0.1, 0.0, preset("paper").tyre) == (0.0, 0.0)


def test_zero_camber_constants_are_the_formulas_slope_factors() -> None:
    p = preset("f1tenth").tyre
    z = tyres.forces_constants(p)
    assert z[:tyres.B_X0] == tyres.coefficients(p)
    F_z = 1000.0
    assert z[tyres.B_X0] == pytest.approx(F_z * p.p_kx1 / (p.p_cx1 * p.p_dx1 * F_z), rel=1e-15)
    assert z[tyres.B_Y0] == pytest.approx(F_z * p.p_ky1 / (p.p_cy1 * p.p_dy1 * F_z), rel=1e-15)
    with pytest.raises(ValueError, match="coefficients"):
        tyres.zero_camber(z)


@pytest.mark.parametrize("x", [0.0, 1e-9, -0.37, 1.0, 13.778, -120.5, 3e7, 1e151, math.inf])
def test_cos_atan_is_correct_to_two_ulp(x: float) -> None:
    got = tyres._cos_atan(x)
    if math.isinf(x):
        assert got == 0.0
        return
    with localcontext() as ctx:
        ctx.prec = 60
        exact = Decimal(1) / (1 + Decimal(x) ** 2).sqrt()
    assert abs(Decimal(got) - exact) <= Decimal(COS_ATAN_ULP * math.ulp(float(exact)))
