"""The result type every model's period shares: forces over one period, with Ct and Cz."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from npam_ros.core.conventions import ForceCoefficients


@dataclass(frozen=True)
class PeriodForces(ForceCoefficients):
    """Nondimensional forces ``F̂x, F̂z`` (model frame) at times ``t`` [c/U∞] of one period.

    ``ct`` and ``cz`` follow from :class:`~npam_ros.core.conventions.ForceCoefficients`.
    """

    t: np.ndarray
    fx: np.ndarray
    fz: np.ndarray
