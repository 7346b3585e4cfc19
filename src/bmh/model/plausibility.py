"""Plausibility of an occupant's masses and inertias relative to human anthropometry.

The loader checks that every value is positive and has a unit of the right dimension; it
cannot see that a pelvis written in ``g`` or an inertia of 1e30 kg*m^2 is not a person.
:func:`check_masses` does, before a run: each body's mass (against the same body of the
shipped model, scaled to the occupant's size), its radius of gyration sqrt(I/m) and the
total mass are compared with the ranges below. A refusal names the
key; ``force=True`` (``--force``) turns it into a warning.

Ranges (estimate: a 5th-percentile female is ~0.65x and a 95th-percentile male ~1.35x the
50th-percentile male's mass (Schneider et al. 1983, UMTRI-83-53-1); the segment shares of
the mass scale within about +-30 % between them (de Leva 1996, J. Biomech. 29:1223) -- a
factor 3 on the share and on the radius of gyration of the shipped 50th male's body of the
same name leaves room for any adult model and still catches a unit off by 1000 or 100).
"""

from __future__ import annotations

import math
from functools import lru_cache

from bmh.errors import InputError
from bmh.model.spec import ModelSpec

#: total occupant mass [kg] (estimate: a small child dummy is ~15 kg, the heaviest adult
#: models ~150 kg; 250 kg leaves room)
TOTAL_MASS_KG = (15.0, 250.0)
#: factor on the reference body's (size-scaled) mass and on its radius of gyration
FACTOR = 3.0
#: bodies with no reference of the same name: share of the total mass, radius of gyration [m]
OTHER_SHARE = (0.0005, 0.5)
OTHER_GYRATION_M = (0.005, 0.5)


@lru_cache(maxsize=1)
def _reference() -> dict[str, tuple[float, float]]:
    """body name -> (mass [kg], radius of gyration [m]) of the shipped 50th male."""
    from bmh.model.load import load_model

    ref = load_model("bmh50m")
    return {b.name: (b.mass, math.sqrt(b.inertia / b.mass)) for b in ref.bodies}


def mass_problems(model: ModelSpec, *, whole_occupant: bool = True) -> list[str]:
    """The implausible masses and inertias of ``model``, one message each (empty: none).

    ``whole_occupant=False`` (a component case such as the head-neck on a fixed T1, whose
    model is a part of an occupant): the total mass is not checked, every body still is.

    A body's mass is compared with the body of the same name in the shipped bmh50m, scaled
    by the median mass ratio of all such bodies (the size of this occupant; one wrong body
    does not move the median): within 1/FACTOR .. FACTOR of it.
    """
    out: list[str] = []
    ref = _reference()
    total = model.total_mass
    ratios = sorted(b.mass / ref[b.name][0] for b in model.bodies if b.name in ref)
    size = ratios[len(ratios) // 2] if ratios else 1.0
    for b in model.bodies:
        k = math.sqrt(b.inertia / b.mass) if b.mass > 0 else math.inf
        if b.name in ref:
            rm, rk = ref[b.name]
            mlo, mhi = rm * size / FACTOR, rm * size * FACTOR
            klo, khi = rk / FACTOR, rk * FACTOR
            why = f" (the shipped bmh50m: {rm:.4g} kg, this occupant x{size:.3g} its size)"
            whyk = f" (the shipped bmh50m: {rk * 1e3:.3g} mm)"
        else:
            mlo, mhi = OTHER_SHARE[0] * total, OTHER_SHARE[1] * total
            (klo, khi) = OTHER_GYRATION_M
            why = f" ({OTHER_SHARE[0] * 100:g}-{OTHER_SHARE[1] * 100:g} % of the occupant)"
            whyk = ""
        if not mlo <= b.mass <= mhi:
            out.append(f"bodies.{b.name}.mass: {b.mass:.4g} kg, expected {mlo:.3g}-{mhi:.3g} kg for "
                       f"{b.name}{why}; check the value and its unit")
        if not klo <= k <= khi:
            out.append(f"bodies.{b.name}.inertia: {b.inertia:.4g} kg*m^2 with mass {b.mass:.4g} kg gives a "
                       f"radius of gyration of {k * 1e3:.4g} mm, expected {klo * 1e3:.3g}-{khi * 1e3:.3g} mm "
                       f"for {b.name}{whyk}; check the value and its unit")
    lo, hi = TOTAL_MASS_KG
    if whole_occupant and not lo <= total <= hi:
        out.append(f"total mass {total:.4g} kg, expected {lo:g}-{hi:g} kg for a human occupant")
    return out


def check_masses(model: ModelSpec, *, force: bool = False, whole_occupant: bool = True) -> list[str]:
    """Raise :class:`InputError` on the first implausible mass or inertia of ``model``
    (naming the key and the range), unless ``force``; return the problems found."""
    problems = mass_problems(model, whole_occupant=whole_occupant)
    if problems and not force:
        more = f" ({len(problems) - 1} more)" if len(problems) > 1 else ""
        raise InputError(f"model {model.name}: {problems[0]}{more}; pass --force to run anyway")
    return problems
