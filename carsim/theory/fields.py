"""Shared types of the numerical checks: vector fields, scalar fields, state indices."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
VectorField = Callable[[FloatArray], FloatArray]
ScalarField = Callable[[FloatArray], float]

# Indices in the extended state (x, y, theta, w, u1, p1).
I_X, I_Y, I_TH, I_W, I_U1, I_P1 = range(6)
