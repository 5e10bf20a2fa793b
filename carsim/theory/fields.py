"""Shared types of the numerical checks: vector fields, scalar fields, state indices."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
VectorField = Callable[[FloatArray], FloatArray]
ScalarField = Callable[[FloatArray], float]

# Indices in the extended state (x, y, theta, w, u1, p1).
_X, _Y, _TH, _W, _U1, _P1 = range(6)
