"""Parameters with bounds on the unit interval (shared by calibration, screening, studies).

A :class:`ParamDef` is one parameter of the model or environment files (or several paths
sharing one value) with its physiological bounds; ``value(u)`` maps ``u`` in [0, 1] onto
the bounds (log scale when ``log``), ``u(value)`` back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ParamDef"]


@dataclass(frozen=True)
class ParamDef:
    paths: tuple[str, ...]
    lower: float
    upper: float
    log: bool
    initial: float
    unit: str
    bounds_source: str

    def value(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            v = math.exp(math.log(self.lower) + u * (math.log(self.upper) - math.log(self.lower)))
        else:
            v = self.lower + u * (self.upper - self.lower)
        return float(min(max(v, self.lower), self.upper))  # exp/log round-off at the bounds

    def u(self, value: float) -> float:
        v = min(max(value, self.lower), self.upper)
        if self.log:
            return (math.log(v) - math.log(self.lower)) / (math.log(self.upper) - math.log(self.lower))
        return (v - self.lower) / (self.upper - self.lower)
