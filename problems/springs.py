"""Spring constants and damping from the paper's rules (Eq. 36-38), for any robot size."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SpringRules:
    """Spring constants and damping scaled by a robot's characteristic length L.

    Attributes:
        kf: Tension spring constant K_f, energy per squared length unit.
        km: Torsion spring constant K_m = K_f L^2 / pi (Eq. 36), energy per squared rad.
        delta: Damping constant delta = 1e-3 L sqrt(K_f K_m) (Eq. 38), energy unit.
        reach: The L used, in the robot's length unit.
    """

    kf: float
    km: float
    delta: float
    reach: float


def spring_rules(reach: float, kf: float = 1.0) -> SpringRules:
    """Eq. 36 and 38 for a robot of characteristic length ``reach``.

    With ``reach = 2000`` mm this gives the paper's K1f = 1, K1m = L^2/pi and
    delta = 1e-3 L^2 / sqrt(pi). Every quantity scales with L^2, so a robot in metres gets
    the same dimensionless behaviour as the paper's robot in millimetres.

    Args:
        reach: L, in the robot's length unit; must be positive.
        kf: K_f, energy per squared length unit; must be positive.
    """
    if not (math.isfinite(reach) and reach > 0):
        raise ValueError(f"reach must be a positive length, got {reach}")
    if not (math.isfinite(kf) and kf > 0):
        raise ValueError(f"kf must be positive, got {kf}")
    km = kf * reach**2 / math.pi
    return SpringRules(kf=kf, km=km, delta=1e-3 * reach * math.sqrt(kf * km), reach=reach)
