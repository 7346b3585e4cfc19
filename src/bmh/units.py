"""Units: SI and radians inside bmh; the conversions at the edges live here only.

The loader converts every parameter once, at load time, from the unit written in the
file to the SI unit of its dimension. Nothing in the dynamics core converts units.
"""

from __future__ import annotations

import math

G0 = 9.80665
"""Standard gravity [m/s^2] (used for g <-> m/s^2 at the edges and as the gravity field)."""

DEG = math.pi / 180.0
KMH = 1.0 / 3.6

#: dimension -> {unit spelling: factor to SI}
UNITS: dict[str, dict[str, float]] = {
    "1": {"1": 1.0, "": 1.0},
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "angle": {"rad": 1.0, "deg": DEG},
    "mass": {"kg": 1.0, "g": 1e-3},
    "inertia": {"kg*m^2": 1.0, "kg*mm^2": 1e-6, "kg*cm^2": 1e-4},
    "time": {"s": 1.0, "ms": 1e-3},
    "velocity": {"m/s": 1.0, "km/h": KMH},
    "acceleration": {"m/s^2": 1.0, "g": G0},
    "force": {"N": 1.0, "kN": 1e3},
    "torque": {"N*m": 1.0},
    "nic": {"m^2/s^2": 1.0},  # unit of the Neck Injury Criterion (an acceleration x length)
    "rot_stiffness": {"N*m/rad": 1.0, "N*m/deg": 1.0 / DEG},
    "rot_stiffness2": {"N*m/rad^2": 1.0},
    "rot_damping": {"N*m*s/rad": 1.0},
    "inv_angle": {"1/rad": 1.0, "1/deg": 1.0 / DEG},  # an exponential rate per angle
    "pressure": {"Pa": 1.0, "kPa": 1e3},
    "pressure_per_length": {"Pa/m": 1.0, "kPa/mm": 1e6, "kPa/m": 1e3},
    "pressure_per_length2": {"Pa/m^2": 1.0, "kPa/mm^2": 1e9},
    "pressure_damping": {"Pa*s/m": 1.0},
    "area": {"m^2": 1.0, "cm^2": 1e-4, "mm^2": 1e-6},
    "angular_velocity": {"rad/s": 1.0, "deg/s": DEG},
    "lin_damping": {"N*s/m": 1.0, "kN*s/m": 1e3},
}

SI_UNIT: dict[str, str] = {
    "1": "1",
    "length": "m",
    "angle": "rad",
    "mass": "kg",
    "inertia": "kg*m^2",
    "time": "s",
    "velocity": "m/s",
    "acceleration": "m/s^2",
    "force": "N",
    "torque": "N*m",
    "nic": "m^2/s^2",
    "rot_stiffness": "N*m/rad",
    "rot_stiffness2": "N*m/rad^2",
    "rot_damping": "N*m*s/rad",
    "inv_angle": "1/rad",
    "pressure": "Pa",
    "pressure_per_length": "Pa/m",
    "pressure_per_length2": "Pa/m^2",
    "pressure_damping": "Pa*s/m",
    "area": "m^2",
    "angular_velocity": "rad/s",
    "lin_damping": "N*s/m",
}


def to_si(value: float, unit: str, dimension: str) -> float:
    """Convert ``value`` given in ``unit`` to the SI unit of ``dimension``.

    Raises KeyError if the unit does not belong to the dimension (the loader turns that
    into a :class:`~bmh.errors.ModelDefinitionError` naming the key).
    """
    return value * UNITS[dimension][unit]


def dimensions_of(unit: str) -> list[str]:
    """The dimensions of the unit table that spell ``unit`` (empty: not a known unit;
    "g" is both a mass and an acceleration)."""
    return [dim for dim, spellings in UNITS.items() if unit in spellings]


#: the units reports and console tables show (the convention at the edges: ms, mm, g, deg,
#: N, N m): SI unit -> (factor, shown unit). Files (summary.json, responses.nc, CSV) stay SI.
SHOWN_UNITS: dict[str, tuple[float, str]] = {
    "s": (1e3, "ms"), "m": (1e3, "mm"), "m/s^2": (1.0 / G0, "g"), "rad": (1.0 / DEG, "deg"),
}


def shown_unit(unit: str) -> tuple[float, str]:
    """``(factor, unit)`` a report or a console table shows a value of SI ``unit`` in (s -> ms,
    m -> mm, m/s^2 -> g, rad -> deg; ``N*m`` written ``N m``); "" (a count or a ratio) ->
    ``(1, "1")``."""
    factor, shown = SHOWN_UNITS.get(unit, (1.0, unit))
    return factor, (shown.replace("*", " ") if shown else "1")
