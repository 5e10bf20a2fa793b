"""The MuJoCo car built to a vehicle preset (carsim.physics.preset_car) and the body keys."""

from __future__ import annotations

import pytest

from carsim.errors import ConfigurationError
from carsim.physics import MujocoPlant, PhysicsConfig
from carsim.physics.model import build_model
from carsim.physics.preset_car import _composite, preset_car
from carsim.scenario_file import scenario_from_toml
from carsim.vehicle.presets import preset

#: Mass properties of the built car against the preset: rounding of the compiled model.
MASS_TOL = 1e-9


@pytest.mark.parametrize("name", ["bmw_320i", "f1tenth", "paper"])
@pytest.mark.slow
def test_mass_properties_are_the_presets(name: str) -> None:
    p = preset(name)
    params, config = preset_car(p)
    mass, com_x, iz = _composite(build_model(config, params))
    assert (mass, com_x, iz) == pytest.approx((p.m, p.l_r, p.I_z), rel=MASS_TOL)
    plant = MujocoPlant(config, params)
    g = plant.geometry()
    assert g["track"]["value"] == pytest.approx(p.track, rel=1e-12)
    assert g["wheel_radius"]["value"] == pytest.approx(p.R_w, rel=1e-12)
    assert pytest.approx(p.L, rel=1e-12) == plant.params.L
    assert plant.tyres is not None and plant.tyres.params == p.tyre


def test_body_keys() -> None:
    with pytest.raises(ConfigurationError, match="physics.wheel_spin_inertia"):
        PhysicsConfig(wheel_spin_inertia=0.0)
    sc = scenario_from_toml('base = "circle"\n[physics]\nchassis_com_x = 0.6\n'
                            'drive_speed_limit = 4\n')
    assert sc.physics.chassis_com_x == 0.6 and sc.physics.drive_speed_limit == 4.0
    m = build_model(sc.physics)
    assert float(m.body_ipos[m.body("chassis").id][0]) == 0.6
    assert float(m.actuator_ctrlrange[m.actuator("drive").id][1]) == pytest.approx(4.0 / 0.15)
