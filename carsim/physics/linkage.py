"""The ``"linkage"`` steering variant of the MuJoCo plant, kept for comparison.

One position servo drives a steering-column joint ``steer`` (the bicycle angle); quartic
joint equalities tie the two knuckles to it (built by :func:`carsim.physics.build_model`).
The steering measurement is the column's ``jointpos`` sensor ``steer_pos``: it replaces
the left-knuckle entry (offset 6) of every measurement block.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from carsim import ackermann
from carsim.errors import ConfigurationError
from carsim.kinematics import CarParams
from carsim.mujoco_gl import mujoco
from carsim.physics.config import PhysicsConfig
from carsim.physics.model import find
from carsim.physics.plant import MujocoPlant
from carsim.plant import Command


class LinkagePlant(MujocoPlant):
    """:class:`MujocoPlant` with a steering column and quartic knuckle equalities.

    Parameters
    ----------
    config : PhysicsConfig, optional
        Must have ``steering="linkage"`` (the default here).
    params : CarParams, optional
        Wheelbase and steering limit to build the car to; None keeps the file's.
    """

    def __init__(self, config: PhysicsConfig | None = None,
                 params: CarParams | None = None) -> None:
        config = config if config is not None else PhysicsConfig(steering="linkage")
        if config.steering != "linkage":
            raise ConfigurationError(
                f"LinkagePlant needs PhysicsConfig(steering='linkage'), got steering"
                f" {config.steering!r}; use MujocoPlant for the servo steering")
        super().__init__(config, params)

    # ------------------------------------------------------------------ steering hooks

    def _bind_steering(self, L: float) -> tuple[float, tuple[int, ...]]:
        m = self.model
        js = find(m, "joint", "steer")
        self._qsteer = int(js.qposadr[0])
        self._s_steer = int(find(m, "sensor", "steer_pos").adr[0])
        M = float(js.range[1])
        # The knuckle targets of a reset follow the model's equalities, not exact Ackermann.
        coef, _ = ackermann.fit_linkage_polycoef(M, L, self.track)
        self._left_poly = coef[::-1]
        self._right_poly = ackermann.polycoef_mirror(coef)[::-1]
        return M, (int(find(m, "actuator", "steer").id),)

    def _place_steering(self, psi: float) -> None:
        d = self.data
        d.qpos[self._qk[0]] = float(np.polyval(self._left_poly, psi))
        d.qpos[self._qk[1]] = float(np.polyval(self._right_poly, psi))
        d.qpos[self._qsteer] = psi
        d.ctrl[self._steer_acts[0]] = psi

    def _reference_steer(self, psi: float, rate: float) -> None:
        self.data.ctrl[self._steer_acts[0]] = psi + self._ff * rate

    def _read_block(self) -> list[float]:
        blk = self._sd[self._blk[0]:self._blk[1]].tolist()
        blk[6] = self._sd[self._s_steer].item()
        return blk

    def _psi_of(self, blk: Sequence[float]) -> float:
        return blk[6]

    def _sensor_psi(self, sd: Sequence[float]) -> float:
        return sd[self._s_steer]

    def _true_psi(self, q: np.ndarray) -> float:
        return q[self._qsteer].item()

    # ------------------------------------------------------------------ per-step loop

    def _run_linkage(self, command: Command, n: int) -> None:
        """Per-step loop of the steering column (plain floats, cached views)."""
        m, d, ctrl, inv_r, _, ff, tff, ia, isteer, _, pmax, nw = self._fast
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        tanh = math.tanh
        u1, p1, hj = self._drive_target(command, tff)
        w, mu2, M = command.w, command.mu2, command.M
        Mmu2 = M * mu2
        Minv_mu2 = mu2 / M if M != 0.0 else 0.0
        ring = self._ring if self._latency_steps else None
        air = self._airborne
        for k, tau in enumerate(self._taus(n)):
            ctrl[ia] = (u1 + tau * (p1 + hj * tau)) * inv_r
            psi = M * tanh(w + mu2 * tau)
            rate = (Mmu2 - psi * psi * Minv_mu2) * ff
            if psi > pmax or psi < -pmax:
                psi = pmax if psi > 0.0 else -pmax
                rate = 0.0
            ctrl[isteer] = psi + rate
            step2(m, d)
            step1(m, d)
            if d.ncon != nw or air:
                air = self._check_contacts(k)
            if ring is not None:
                row = self._sd[self._blk[0]:self._blk[1]].tolist()
                row[6] = self._sd[self._s_steer].item()
                ring[(self._nstep + k + 1) % len(ring)] = row
        self._airborne = air

    _run = _run_linkage
