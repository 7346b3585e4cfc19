"""Scaled occupants: a family (5th female, 50th female, 95th male) from the bmh50m model.

Every scaling law is one function below; :func:`scale_occupant` applies them to an occupant
TOML document (tomlkit, structure and comments preserved) and writes into every scaled
parameter how it was scaled::

    source = "DERIVED: scaled from bmh50m by <law> (<ratios>); original: <original source>"

The laws (docs/scaling.md gives the reasoning and the sources):

=============================  ==========================================================
quantity                       law (ratios target / source)
=============================  ==========================================================
lengths (joint centres, CGs,   :func:`scale_length`: x lambda_L about the seat bight of
points, surface edges)         the reference seat (:func:`scaling_centre`), lambda_L from
                               the stature (:func:`solve_length_scales`); the neck with its
                               own scale lambda_N (:func:`neck_length_scale`), the head
                               carried by the neck and scaled by lambda_L about the OC;
                               the lower legs re-fitted about the knee to reach the same
                               floor (:func:`leg_refit_angle`)
segment masses                 :func:`segment_masses`: target body mass x segment mass
                               fractions (Hybrid III 5th-female fractions for head, neck
                               and arms of a female; the rest in the source's proportions)
sagittal inertias              :func:`scale_inertia`: x lambda_m lambda_l^2 (I ~ m l^2)
contact-surface breadths       :func:`scale_breadth`: x sqrt(lambda_m / lambda_l) (cross
                               section of a segment of mass m and length l, equal density)
joint stiffness, end stops     :func:`scale_joint_stiffness`: x lambda^3 (moment ~ E l^3,
                               lambda_E = 1); the neck joints with lambda_N
joint damping                  :func:`scale_joint_damping`: x lambda^3 lambda_t,
                               lambda_t = lambda (length-time scaling, equal density)
contact pressure laws          :func:`scale_contact_law_parameter`: same tissue
                               stress-strain law (lambda_E = 1): pressure at a given
                               *strain* unchanged, so Pa/m x 1/lambda, Pa/m^2 x
                               1/lambda^2, offsets and stick lengths x lambda, friction,
                               ratios, velocities and Pa s/m unchanged
angles, ROMs, posture, damping not scaled (see :data:`UNSCALED_KEYS`)
schedule times
=============================  ==========================================================

The same document can instead be scaled by exact dynamic similarity
(:func:`similarity_scale_document`, every quantity by its dimensions with one length,
mass and time ratio) -- what the dimensional-analysis tests use.

Criteria thresholds per occupant: :func:`occupant_thresholds` (50th-male limits, and for a
female occupant the ADSEAT reductions, marked as proposals).
"""

from __future__ import annotations

import itertools
import math
import os
import re
import tempfile
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomlkit
from scipy.optimize import brentq

from bmh.errors import InputError, ModelDefinitionError
from bmh.model.spec import ModelSpec

__all__ = [
    "FAMILY",
    "Target",
    "anybody_percentile",
    "dimensional_factor",
    "model_stature",
    "neck_length_scale",
    "occupant_sex",
    "occupant_thresholds",
    "scale_breadth",
    "scale_contact_law_parameter",
    "scale_inertia",
    "scale_joint_damping",
    "scale_joint_stiffness",
    "scale_length",
    "scale_occupant",
    "segment_mass_fractions",
    "segment_masses",
    "similarity_scale_document",
    "sitting_height",
    "solve_length_scales",
    "target_from_name",
    "write_scaled_occupant",
]

REFERENCE_MODEL = "bmh50m"

#: Nominal stature of bmh50m [m]: the seed model is a 50th-percentile male (SEED Table 1);
#: the Hybrid III 50th male is 69.0 in = 1.753 m (NHTSA), VIVA+ 50M 1.753 m, AnyBody 50th
#: male 1.75 m (NHTSA Hybrid III 50th male; AMMR AnyManExtPercentile.any).
REFERENCE_STATURE_M = 1.753

#: Stature range in which the size-scaling laws were checked: Nie, Forman, Joodaki, Wu, Kent,
#: Traffic Inj. Prev. 2016 17(S1):93-100 (mass- vs stature-based scaling, 9 PMHS 147-189 cm,
#: 27-151 kg). Outside it a scaled occupant is an extrapolation and is refused.
STATURE_RANGE_M = (1.47, 1.89)
MASS_RANGE_KG = (27.0, 151.0)


# ----------------------------------------------------------------------------- targets
def anybody_percentile(sex: str, percentile: float) -> tuple[float, float]:
    """Body mass [kg] and stature [m] of a percentile by the AnyBody (AMMR) laws.

    Male: 74 + 11.5 Z kg, 1.75 + 0.068 Z m; female: 58 + 7 Z kg, 1.61 + 0.063 Z m, with the
    AMMR approximation of the standard normal quantile Z = 0.064 P - 1.96 (P 5-15),
    0.0279 P - 1.3971 (16-84), 0.064 P - 4.44 (85-95) [SRC-CODE: AnyBody/ammr
    ``Body/AAUHuman/Scaling/AnyFamily/AnyManExtPercentile.any``, ``AnyWomanExtPercentile.any``].
    The 50th percentile is taken as Z = 0 (the median of the normal law; the piecewise
    approximation gives -0.002 there).
    """
    if sex not in ("male", "female"):
        raise InputError(f"sex: {sex!r}, expected 'male' or 'female'")
    p = float(percentile)
    if not 5 <= p <= 95:
        raise InputError(f"percentile: {percentile!r}, expected 5 <= percentile <= 95 (AnyBody laws)")
    if p == 50:
        z = 0.0
    elif p <= 15:
        z = 0.064 * p - 1.96
    elif p <= 84:
        z = 0.0279 * p - 1.3971
    else:
        z = 0.064 * p - 4.44
    if sex == "male":
        return 74.0 + 11.5 * z, 1.75 + 0.068 * z
    return 58.0 + 7.0 * z, 1.61 + 0.063 * z


@dataclass(frozen=True)
class Target:
    """A target occupant: body mass, stature, sex and where the numbers come from."""

    name: str
    sex: str
    mass_kg: float
    stature_m: float
    source: str


def _family() -> dict[str, Target]:
    m50f, s50f = anybody_percentile("female", 50)
    m95m, s95m = anybody_percentile("male", 95)
    return {
        "05f": Target("05f", "female", 49.0, 1.501,
                      "SRC: Hybrid III 5th percentile female, 108.0 lb / 59.1 in (NHTSA, "
                      "'Hybrid III 5th Percentile Female'); DERIVED unit conversion"),
        "50f": Target("50f", "female", m50f, s50f,
                      "SRC-CODE: AnyBody AMMR female percentile law 58 + 7 Z kg, 1.61 + 0.063 Z m at Z = 0"),
        "50m": Target("50m", "male", 74.175, REFERENCE_STATURE_M,
                      "SEED: Table 1 total mass of bmh50m (74.175 kg); stature: nominal 1.753 m "
                      "(Hybrid III 50th male, NHTSA) -- the family's 50m is bmh50m itself"),
        "95m": Target("95m", "male", m95m, s95m,
                      "SRC-CODE: AnyBody AMMR male percentile law 74 + 11.5 Z kg, 1.75 + 0.068 Z m "
                      "at Z = 0.064*95 - 4.44 = 1.64"),
    }


#: The built-in family: name -> target.
FAMILY: dict[str, Target] = _family()


def target_from_name(name: str) -> Target:
    """The family member ``name`` (``05f``, ``50f``, ``50m``, ``95m``)."""
    key = str(name).lower().removeprefix("bmh")
    if key not in FAMILY:
        raise InputError(f"--to {name!r}: unknown family member, expected one of {sorted(FAMILY)}")
    return FAMILY[key]


def custom_target(mass_kg: float, stature_m: float, sex: str = "male", name: str = "custom") -> Target:
    """A target from a body mass and stature; checked against the range of the laws."""
    if sex not in ("male", "female"):
        raise InputError(f"--sex {sex!r}: expected 'male' or 'female'")
    for what, v in (("--mass-kg", mass_kg), ("--stature-m", stature_m)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise InputError(f"{what} {v!r}: expected a positive number")
    lo, hi = STATURE_RANGE_M
    if not lo <= stature_m <= hi:
        raise InputError(f"--stature-m {stature_m!r}: outside the range of the scaling laws, "
                         f"expected {lo} <= stature <= {hi} m (Nie et al. 2016, 147-189 cm)")
    lo, hi = MASS_RANGE_KG
    if not lo <= mass_kg <= hi:
        raise InputError(f"--mass-kg {mass_kg!r}: outside the range of the scaling laws, "
                         f"expected {lo} <= mass <= {hi} kg (Nie et al. 2016, 27-151 kg)")
    return Target(name, sex, float(mass_kg), float(stature_m),
                  f"user: --mass-kg {mass_kg} --stature-m {stature_m} --sex {sex}")


# ----------------------------------------------------------------------------- segments
#: bmh bodies grouped into the segments whose mass fractions the mass law sets.
SEGMENT_GROUPS: dict[str, tuple[str, ...]] = {
    "head": ("head",),
    "neck": ("c1", "c2", "c3", "c4", "c5", "c6", "c7"),
    "upper_arms": ("upper_arm",),
    "forearms_hands": ("forearm_hand",),
    "torso": ("ts1", "ts2", "ts3", "ts4", "ts5"),
    "legs": ("thigh", "shank_foot"),
}
NECK_BODIES = SEGMENT_GROUPS["neck"]

#: Hybrid III 5th-female segment weights [lb] (NHTSA page above; total 108.03 lb = 49.0 kg).
HIII_05F_SEGMENT_LB = {
    "head": 8.23, "neck": 2.0, "upper_torso": 26.5, "lower_torso": 29.2,
    "upper_arms": 5.2, "lower_arms_hands": 5.2, "upper_legs": 13.8, "lower_legs_feet": 17.9,
}
#: Which Hybrid III segments give a bmh group its female mass fraction. Only segments that
#: end at the same joints as the bmh segments are used: the dummy's lower torso carries
#: the pelvis flesh of the upper thighs (its upper legs are 6.3 kg of 49 kg, 13 %, against
#: 20 % in bmh50m), so torso and legs keep the source's proportions and share the rest.
HIII_GROUPS = {"head": ("head",), "neck": ("neck",), "upper_arms": ("upper_arms",),
               "forearms_hands": ("lower_arms_hands",)}


#: body -> its segment group
SEGMENT_OF: dict[str, str] = {b: g for g, members in SEGMENT_GROUPS.items() for b in members}


def segment_mass_fractions(sex: str, reference_group_masses: dict[str, float]) -> dict[str, float]:
    """Mass fraction of body mass of each segment group for ``sex``.

    Male: the fractions of the reference model (bmh50m, SEED Table 1 masses), i.e. a male
    is scaled with one mass ratio. Female: head, neck, upper arms and forearms+hands take
    the Hybrid III 5th-female fractions (:data:`HIII_05F_SEGMENT_LB`); torso and legs
    share the remainder in the reference proportions (:data:`HIII_GROUPS` says why).
    """
    total = sum(reference_group_masses.values())
    ref = {g: m / total for g, m in reference_group_masses.items()}
    if sex == "male":
        return ref
    if sex != "female":
        raise InputError(f"sex: {sex!r}, expected 'male' or 'female'")
    lb_total = sum(HIII_05F_SEGMENT_LB.values())
    out = {g: sum(HIII_05F_SEGMENT_LB[s] for s in segs) / lb_total for g, segs in HIII_GROUPS.items()}
    rest = 1.0 - sum(out.values())
    free = [g for g in ref if g not in out]
    ref_free = sum(ref[g] for g in free)
    for g in free:
        out[g] = rest * ref[g] / ref_free
    return out


def segment_masses(total_mass_kg: float, fractions: dict[str, float],
                   source_body_masses: dict[str, float]) -> dict[str, float]:
    """Mass law: the mass ratio lambda_m of every body (target / source).

    Group mass = target body mass x the group's fraction (:func:`segment_mass_fractions`);
    inside a group the bodies keep the source's proportions. Returns ``{body: lambda_m}``.
    """
    out = {}
    for g, members in SEGMENT_GROUPS.items():
        src = sum(source_body_masses[b] for b in members)
        lam = total_mass_kg * fractions[g] / src
        for b in members:
            out[b] = lam
    return out


# ----------------------------------------------------------------------------- laws
def scale_length(x: float, lam_l: float) -> float:
    """Length law: a length, or a coordinate measured from the scaling centre
    (:func:`scaling_centre`; C7/T1 for the neck, the OC for the head), x lambda_L."""
    return x * lam_l


def scale_inertia(inertia: float, lam_m: float, lam_l: float) -> float:
    """Sagittal moment of inertia about the CG: I ~ m l^2, so x lambda_m lambda_l^2.

    Exact for a segment whose in-plane dimensions (length and depth, both seen in the
    sagittal plane) scale with lambda_l; the out-of-plane breadth does not enter I_yy.
    """
    return inertia * lam_m * lam_l**2


def scale_breadth(breadth: float, lam_m: float, lam_l: float) -> float:
    """Cross-section rule (AnyBody ScalingLengthMass, Rasmussen & de Zee 2004):
    the two cross-section directions of a segment x sqrt(lambda_m / lambda_l), so that
    mass = density x length x cross-section holds at equal density."""
    return breadth * math.sqrt(lam_m / lam_l)


def scale_joint_stiffness(k: float, lam: float) -> float:
    """Joint stiffness, end-stop stiffness and hardening (N m/rad, N m/rad^2): x lambda^3.

    Mertz-type dimensional scaling with equal tissue modulus (lambda_E = 1): a moment is
    stress x length^3, and an angle is dimensionless, so a rotational stiffness goes like
    lambda^3 (Mertz, Irwin, Prasad, Stapp Car Crash J. 47, 2003; the FMVSS 208 Nij
    intercepts of the 5th female and the 50th male obey moment ~ lambda^3, force ~ lambda^2
    with lambda = 0.794 for the neck).
    """
    return k * lam**3


def scale_joint_damping(c: float, lam: float, lam_t: float | None = None) -> float:
    """Joint damping (N m s/rad): moment x time, x lambda^3 lambda_t with the length-time
    scaling lambda_t = lambda (lambda_t = lambda_L sqrt(lambda_rho / lambda_E), equal density
    and modulus; Mertz et al. 2003). So x lambda^4 by default."""
    lam_t = lam if lam_t is None else lam_t
    return c * lam**3 * lam_t


#: Length-time-mass exponents (M, L, T) of the loader's dimensions.
DIMENSIONS: dict[str, tuple[int, int, int]] = {
    "1": (0, 0, 0), "angle": (0, 0, 0), "length": (0, 1, 0), "mass": (1, 0, 0),
    "inertia": (1, 2, 0), "time": (0, 0, 1), "velocity": (0, 1, -1),
    "acceleration": (0, 1, -2), "torque": (1, 2, -2), "rot_stiffness": (1, 2, -2),
    "rot_stiffness2": (1, 2, -2), "rot_damping": (1, 2, -1), "pressure": (1, -1, -2),
    "pressure_per_length": (1, -2, -2), "pressure_per_length2": (1, -3, -2),
    "pressure_damping": (1, -2, -1), "inv_angle": (0, 0, 0),
}


def dimensional_factor(dimension: str, lam_l: float, lam_m: float, lam_t: float) -> float:
    """Factor of a quantity of ``dimension`` when lengths, masses and times scale by
    lambda_L, lambda_M, lambda_T (exact dynamic similarity)."""
    a, b, c = DIMENSIONS[dimension]
    return lam_m**a * lam_l**b * lam_t**c


def scale_contact_law_parameter(key: str, value: float, lam: float, *, dimension: str | None = None) -> float:
    """Contact pressure-law rule: the same tissue stress-strain law (lambda_E = 1).

    The back/limb tissue under a surface is lambda times as thick, so the same pressure
    arises at lambda times the penetration: p'(lambda d) = p(d). Hence loading_linear and
    hysteresis_slope (Pa/m) x 1/lambda, loading_quadratic (Pa/m^2) x 1/lambda^2,
    unloading_offset and friction_stick_length x lambda; unloading_ratio and friction
    unchanged; the rate terms (Pa s/m, m/s) unchanged with lambda_t = lambda. This is the
    Mertz scaling with lambda_E = 1, lambda_t = lambda (contact force ~ lambda^2, as the
    area goes with lambda x breadth). It ignores that part of the compliance is the seat's
    mat, which does not scale with the occupant (docs/scaling.md).
    """
    dim = dimension or _LAW_DIMENSION[key]
    return value * dimensional_factor(dim, lam, lam**3, lam)


def neck_length_scale(lam_l: float, sex: str) -> float:
    """Neck length scale lambda_N for a body length scale lambda_L (both vs bmh50m).

    The FMVSS 208 Nij intercepts of the Hybrid III 5th female vs 50th male (tension
    4287 / 6806 N, compression 3880 / 6160 N, flexion 155 / 310 N m, extension 67 / 135 N m)
    give force ratio 0.630 = lambda^2 and moment ratio 0.500 = lambda^3 with one neck
    lambda = 0.794 (49 CFR 571.208 Nij intercepts), smaller than
    the stature ratio 1.501 / 1.753 = 0.856. Female: lambda_N = lambda_L^p, p chosen so that
    the 5th female (whose lambda_L :func:`solve_length_scales` finds with lambda_N = 0.7937)
    gets exactly 0.7937 (p = 1.55 for the shipped geometry; one data point, used for any
    female stature -- an extrapolation). Male: lambda_N = lambda_L (no male neck ratio among
    the sources; the 95th-male Nij intercepts are a lead, docs/scaling.md).
    """
    if sex == "male":
        return lam_l
    if sex != "female":
        raise InputError(f"sex: {sex!r}, expected 'male' or 'female'")
    return lam_l ** _reference()["neck_exponent_female"]


#: neck scale 5F/50M from the FMVSS 208 tension intercepts: sqrt(4287 / 6806 N)
NECK_LAMBDA_05F = math.sqrt(4287.0 / 6806.0)
HIII_05F_STATURE_M = 1.501


#: Keys that no law scales, and why (written into docs/scaling.md as well).
UNSCALED_KEYS = {
    "rom": "angles are dimensionless: ranges of motion kept (issue 13 scope, Mertz scaling)",
    "limit_rate_lower": "a rate per angle is dimensionless: kept with the rom (the same limit curve in angle)",
    "limit_rate_upper": "a rate per angle is dimensionless: kept with the rom (the same limit curve in angle)",
    "damping_t1": "muscle activation times kept: reflex/EMG latencies have no sourced size law",
    "damping_t2": "muscle activation times kept", "damping_t3": "muscle activation times kept",
    "damping_t4": "muscle activation times kept",
    "unloading_ratio": "dimensionless", "friction": "dimensionless",
}

_LAW_DIMENSION = {
    "loading_linear": "pressure_per_length", "loading_quadratic": "pressure_per_length2",
    "unloading_ratio": "1", "unloading_offset": "length", "hysteresis_slope": "pressure_per_length",
    "damping": "pressure_damping", "friction": "1", "friction_velocity": "velocity",
    "friction_stick_length": "length",
}
_JOINT_DIMENSION = {
    "stiffness": "rot_stiffness", "rom": "angle", "end_stiffness": "rot_stiffness",
    "end_hardening": "rot_stiffness2", "damping_a": "rot_damping", "damping_b": "rot_damping",
    "damping_c": "rot_damping", "damping_t1": "time", "damping_t2": "time",
    "damping_t3": "time", "damping_t4": "time",
}


# ----------------------------------------------------------------------------- measures
def _polyline(points: list[np.ndarray]) -> float:
    return float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(points)))


SPINE_CHAIN = ("hip", "l3_l4", "t11_t12", "t5", "t3", "c7_t1")
NECK_CHAIN = ("c7_t1", "c6_c7", "c5_c6", "c4_c5", "c3_c4", "c2_c3", "c1_c2", "oc_c1")


def _chain_lengths(spec: ModelSpec) -> dict[str, float]:
    """Straightened lengths [m]: ankle height, shank, thigh, spine, neck, head."""
    try:
        j = {jt.name: np.asarray(jt.centre) for jt in spec.joints}
        p = {pt.name: np.asarray(pt.at) for pt in spec.points}
        foot = next(s for s in spec.surfaces if s.name == "foot")
        a, b = np.asarray(foot.top), np.asarray(foot.bottom)
        t = (b - a) / np.linalg.norm(b - a)
        d = p["ankle"] - a
        ankle_h = abs(float(t[0] * d[1] - t[1] * d[0]))  # distance to the sole line
        return {
            "ankle_height": ankle_h,
            "shank": float(np.linalg.norm(p["ankle"] - j["knee"])),
            "thigh": float(np.linalg.norm(j["knee"] - j["hip"])),
            "spine": _polyline([j[n] for n in SPINE_CHAIN]),
            "neck": _polyline([j[n] for n in NECK_CHAIN]),
            "head": float(np.linalg.norm(p["head_top"] - j["oc_c1"])),
        }
    except (KeyError, StopIteration) as exc:
        raise ModelDefinitionError(
            f"{spec.name}: stature needs the bmh joints {SPINE_CHAIN + NECK_CHAIN + ('knee',)}, "
            f"the points ankle/head_top and the contact surface foot (missing {exc})") from None


def straightened_height(spec: ModelSpec) -> float:
    """Height of the straightened model [m]: sole-to-ankle (ankle to the foot surface line)
    + ankle-knee + knee-hip + the polyline hip -> L3/L4 -> T11/T12 -> T5 -> T3 -> C7/T1 ->
    neck joints -> OC -> vertex (``head_top``), i.e. the body chain stood up straight."""
    return sum(_chain_lengths(spec).values())


_REF_CACHE: dict[str, Any] = {}


def _reference() -> dict[str, Any]:
    """bmh50m measures (loaded once)."""
    if "ref" not in _REF_CACHE:
        from bmh.model.load import load_model

        spec = load_model(REFERENCE_MODEL)
        c = _chain_lengths(spec)
        masses = {b.name: b.mass for b in spec.bodies}
        h, n = sum(c.values()), c["neck"]
        # lambda_L of the 5th female with the neck at its Nij scale (see neck_length_scale)
        lam_05f = (h * HIII_05F_STATURE_M / REFERENCE_STATURE_M - NECK_LAMBDA_05F * n) / (h - n)
        _REF_CACHE["ref"] = {
            "chain": c, "height": h,
            "group_masses": {g: sum(masses[b] for b in m) for g, m in SEGMENT_GROUPS.items()},
            "neck_exponent_female": math.log(NECK_LAMBDA_05F) / math.log(lam_05f),
        }
    return _REF_CACHE["ref"]


def model_stature(spec: ModelSpec) -> float:
    """Stature of an occupant model [m], as defined for bmh (docs/scaling.md).

    The straightened height (:func:`straightened_height`) of a seated C-shaped model is
    longer than a standing stature (the chords of the kyphotic spine); the factor
    1.753 m / straightened height of bmh50m (= 0.979 for the shipped geometry) converts it,
    so bmh50m measures its nominal 1.753 m and a model scaled by lambda measures lambda x
    1.753 m only if every length of the chain was scaled consistently.
    """
    return straightened_height(spec) * REFERENCE_STATURE_M / _reference()["height"]


def sitting_height(spec: ModelSpec) -> float:
    """Seated-height proxy [m]: straight distance from the ``buttock`` point to the vertex
    (``head_top``) in the reference posture (compare Hybrid III sitting heights: 5th
    female 0.787 m, 50th male 0.884 m; the model's torso is reclined ~25 deg)."""
    p = {pt.name: np.asarray(pt.at) for pt in spec.points}
    return float(np.linalg.norm(p["head_top"] - p["buttock"]))


REFERENCE_SEAT = "jari"


def scaling_centre() -> np.ndarray:
    """Centre of the length scaling (file coordinates x, z [m]): the seat bight of the
    reference placement, i.e. the intersection of the seat-back and seat-pan planes of the
    built-in ``jari`` environment, in which the bmh50m reference posture is placed
    (its planes are tangent to the reference back and buttocks). A plane through the
    centre maps onto itself, so a scaled occupant still touches the same seat back and
    pan; the hip joint (origin of bmh50m) moves to (1 - lambda_L) x centre."""
    if "bight" not in _REF_CACHE:
        from bmh.model.load import load_environment

        env = load_environment(REFERENCE_SEAT)
        back, pan = env.plane("seat_back"), env.plane("seat_pan")
        # plane: n . (x - p) = 0 with n = (cos a, sin a) in internal (x, h) axes
        a = np.array([[math.cos(back.normal_angle), math.sin(back.normal_angle)],
                      [math.cos(pan.normal_angle), math.sin(pan.normal_angle)]])
        rhs = np.array([a[0] @ np.asarray(back.point), a[1] @ np.asarray(pan.point)])
        x, h = np.linalg.solve(a, rhs)
        _REF_CACHE["bight"] = np.array([x, -h])
    return _REF_CACHE["bight"].copy()


def _bight_text() -> str:
    b = scaling_centre() * 1e3
    return f"x = {b[0]:.1f} mm, z = {b[1]:.1f} mm"


def leg_refit_angle(knee: np.ndarray, sole: list[np.ndarray]) -> float:
    """Seated-posture re-fit of the lower legs on the reference seat [rad].

    A uniformly scaled occupant in the unscaled posture cannot touch the seat back, the pan
    and the floor of the same seat at once: scaled about the seat bight it keeps the back
    and pan contacts, but its feet end up above (smaller) or in (larger) the floor, and the
    equilibrium then pitches the whole body forward off the seat back to put the feet down
    (bmh05f on jari: -1.9 deg, no back contact at t = 0). The lower leg (shank + foot) is
    therefore turned about the knee by the angle returned here, so that the sole (edges of
    the ``foot`` surface, file coordinates x, z [m], already scaled) has the same clearance
    above the reference floor as bmh50m's. It is the one posture change of the family; the
    knee's ROM is measured from the new posture like every ROM. Returns 0 for bmh50m.
    """
    from bmh.model.load import load_environment

    if "floor" not in _REF_CACHE:
        env = load_environment(REFERENCE_SEAT)
        fl = env.plane("floor")
        n = np.array([math.cos(fl.normal_angle), math.sin(fl.normal_angle)])
        _REF_CACHE["floor"] = (np.asarray(fl.point), n)
    pt, n = _REF_CACHE["floor"]

    def clearance(pts: list[np.ndarray]) -> float:  # file (x, z) -> internal (x, h)
        return min(float(n @ (np.array([q[0], -q[1]]) - pt)) for q in pts)

    if "floor_clearance" not in _REF_CACHE:
        from bmh.model.load import load_model

        ref = load_model(REFERENCE_MODEL)
        f = next(sf for sf in ref.surfaces if sf.name == "foot")
        _REF_CACHE["floor_clearance"] = clearance([np.array([v[0], -v[1]]) for v in (f.top, f.bottom)])
    goal = _REF_CACHE["floor_clearance"]

    def g(phi: float) -> float:
        r = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        return clearance([knee + r @ (q - knee) for q in sole]) - goal

    if abs(g(0.0)) < 1e-12:
        return 0.0
    lim = math.radians(30.0)
    for lo, hi in ((-lim, 0.0), (0.0, lim)):
        if g(lo) * g(hi) <= 0:
            return float(brentq(g, lo, hi, xtol=1e-14, rtol=1e-14))
    raise ModelDefinitionError("scaled occupant: no lower-leg angle within 30 deg of the posture puts "
                               f"the feet on the {REFERENCE_SEAT} floor")


def solve_length_scales(stature_m: float, sex: str) -> tuple[float, float]:
    """(lambda_L, lambda_N) vs bmh50m that give the target stature.

    The neck (length N of the chain) scales by lambda_N = :func:`neck_length_scale`, the rest
    (H - N) by lambda_L: solve  lambda_L (H - N) + lambda_N(lambda_L) N = H stature / 1.753 m.
    """
    ref = _reference()
    h, n = ref["height"], ref["chain"]["neck"]
    goal = h * stature_m / REFERENCE_STATURE_M

    def f(lam: float) -> float:
        return lam * (h - n) + neck_length_scale(lam, sex) * n - goal

    lam_l = brentq(f, 0.3, 3.0, xtol=1e-15, rtol=1e-15)
    return lam_l, neck_length_scale(lam_l, sex)


# ----------------------------------------------------------------------------- document
def _fmt(x: float) -> float:
    """Round a written value to 6 significant digits (keeps files readable)."""
    if x == 0 or not math.isfinite(x):
        return float(x)
    return float(f"{x:.6g}")


SCALE_HEADER_MARK = "written by `bmh scale"
_SCALED_RE = re.compile(r"^DERIVED: scaled from (\S+) by .*?; original: (.*)$", re.DOTALL)


def _original(source: str) -> str:
    m = _SCALED_RE.match(source)
    return m.group(2) if m else source


def _set(q: Any, factor: float | None, law: str, src_name: str, mapper: Any = None) -> None:
    """Scale one ``{value, unit, source}`` entry in place (factor or a point mapper)."""
    v = q["value"]
    if mapper is not None or factor is None:
        q["value"] = [_fmt(c) for c in mapper([float(v[0]), float(v[1])])]
    elif isinstance(v, list):
        q["value"] = [_fmt(float(c) * factor) for c in v]
    else:
        q["value"] = _fmt(float(v) * factor)
        if "bounds" in q:
            lo, hi = (float(b) for b in q["bounds"])
            q["bounds"] = [_fmt(lo * factor), _fmt(hi * factor)]
            q["bounds_source"] = f"{_original(str(q['bounds_source']))} (bounds scaled with the value: {law})"
    q["source"] = f"DERIVED: scaled from {src_name} by {law}; original: {_original(str(q['source']))}"


def _parse_checked(text: str, where: str) -> ModelSpec:
    from bmh.model.load import parse_model

    return parse_model(tomllib.loads(text), where)


def _read_source(source: str | Path) -> tuple[tomlkit.TOMLDocument, str]:
    from bmh.model.load import BUILTIN_MODELS

    s = str(source)
    if s in BUILTIN_MODELS:
        text = resources.files("bmh.data").joinpath(BUILTIN_MODELS[s]).read_text(encoding="utf-8")
        return tomlkit.parse(_strip_scale_header(text)), s
    p = Path(s)
    if not p.is_file():
        raise InputError(f"{s!r}: neither a built-in model ({sorted(BUILTIN_MODELS)}) nor a TOML file")
    try:
        return tomlkit.parse(_strip_scale_header(p.read_text(encoding="utf-8"))), p.stem
    except tomlkit.exceptions.ParseError as exc:
        raise ModelDefinitionError(f"{p}: not valid TOML ({exc})") from None


def _strip_scale_header(text: str) -> str:
    """Drop the header block an earlier `bmh scale` wrote (it is rewritten)."""
    if SCALE_HEADER_MARK not in text.split("\n\n", 1)[0]:
        return text
    return text.split("\n\n", 1)[1]


def scale_occupant(source: str | Path = REFERENCE_MODEL, target: str | Target = "05f", *,
                   name: str | None = None) -> tuple[str, dict[str, Any]]:
    """Scale an occupant file (built-in name or TOML path) to ``target``.

    The recipe as docs/scaling.md lists it: the ratios of the source to the target (length,
    neck, segment masses), the maps of each body's points (the lower legs re-fitted to the
    floor), then one step per table: bodies, joints, points and surfaces, contours,
    contact laws (:class:`_Scaling` carries the ratios between the steps), then the header.

    Returns (TOML text of the complete scaled occupant, report dict with the ratios and the
    target vs achieved mass and stature). The text is validated by the loader before it
    is returned. The source must have the bmh segments (:data:`SEGMENT_GROUPS`).
    """
    tgt = target_from_name(target) if isinstance(target, str) else target
    doc, src_name = _read_source(source)
    src_spec = _parse_checked(tomlkit.dumps(doc), str(source))
    body_names = {b.name for b in src_spec.bodies}
    need = {b for m in SEGMENT_GROUPS.values() for b in m}
    if body_names != need:
        extra = sorted(body_names ^ need)
        raise ModelDefinitionError(f"{source}: family scaling needs exactly the bmh bodies "
                                   f"{sorted(need)} (differs in {extra})")
    ref = _reference()
    # size of the source vs bmh50m, measured on its geometry
    chain = _chain_lengths(src_spec)
    h_src = sum(chain.values())
    lam_l_src = (h_src - chain["neck"]) / (ref["height"] - ref["chain"]["neck"])
    lam_n_src = chain["neck"] / ref["chain"]["neck"]
    lam_l_tgt, lam_n_tgt = solve_length_scales(tgt.stature_m, tgt.sex)
    lam_l, lam_n = lam_l_tgt / lam_l_src, lam_n_tgt / lam_n_src
    masses = {b.name: b.mass for b in src_spec.bodies}
    fractions = segment_mass_fractions(tgt.sex, ref["group_masses"])
    lam_m = segment_masses(tgt.mass_kg, fractions, masses)

    jc = {jt.name: np.asarray(jt.centre) for jt in src_spec.joints}
    c7 = np.array([jc["c7_t1"][0], -jc["c7_t1"][1]])  # file coordinates (x, z) [m]
    oc = np.array([jc["oc_c1"][0], -jc["oc_c1"][1]])
    bight = scaling_centre()
    c7_new = bight + lam_l * (c7 - bight)
    oc_new = c7_new + lam_n * (oc - c7)

    def body_map(p_m: np.ndarray) -> np.ndarray:
        return bight + lam_l * (np.asarray(p_m) - bight)

    # the lower legs re-fitted to the reference floor (see leg_refit_angle)
    knee_new = body_map(np.array([jc["knee"][0], -jc["knee"][1]]))
    foot = next(sf for sf in src_spec.surfaces if sf.name == "foot")
    sole = [body_map(np.array([v[0], -v[1]])) for v in (foot.top, foot.bottom)]
    phi = leg_refit_angle(knee_new, sole)
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])

    def mapper_for(body: str):
        if body in NECK_BODIES:
            return lambda p: list(c7_new + lam_n * (np.asarray(p) * 1e-3 - c7))
        if body == "head":
            return lambda p: list(oc_new + lam_l * (np.asarray(p) * 1e-3 - oc))
        if body == "shank_foot":
            return lambda p: list(knee_new + rot @ (body_map(np.asarray(p) * 1e-3) - knee_new))
        return lambda p: list(body_map(np.asarray(p) * 1e-3))

    def in_mm(mapper):  # points in the file are mm (checked below)
        return lambda p: [c * 1e3 for c in mapper(p)]

    rl = f"lambda_L = {lam_l:.5g}"
    rn = f"lambda_N = {lam_n:.5g}"
    lenlaw = {b: (f"the neck length scale ({rn}, about C7-T1)" if b in NECK_BODIES else
                  f"the stature length scale ({rl}, head about the OC)" if b == "head" else
                  f"the stature length scale ({rl}, about the seat bight {_bight_text()})") for b in body_names}
    lenlaw["shank_foot"] += (f", then the lower leg turned {math.degrees(phi):+.3f} deg about the knee so the "
                             f"feet reach the {REFERENCE_SEAT} floor as in {REFERENCE_MODEL}")

    sc = _Scaling(lam_l, lam_n, lam_m, fractions, tgt, src_name, rl, rn, lenlaw, mapper_for, in_mm)
    _scale_bodies(doc, sc)
    _scale_joints(doc, sc)
    _scale_points_and_surfaces(doc, sc)
    _scale_contours(doc, sc)
    _scale_contact_laws(doc, sc)
    _scale_muscles(doc, sc)
    # meta and header
    new_name = name or f"bmh{tgt.name}"
    doc["meta"]["name"] = new_name
    doc["meta"]["description"] = (
        f"{new_name}: {tgt.sex}, {tgt.mass_kg:.4g} kg, {tgt.stature_m:.4g} m -- scaled from {src_name} by "
        f"`bmh scale` (docs/scaling.md); a scaled {'male' if tgt.sex == 'female' else 'occupant'}, "
        "not a model of female anatomy")
    header = (f"{new_name}: {SCALE_HEADER_MARK} {src_name}` (bmh.model.scale). Target: {tgt.sex}, "
              f"{tgt.mass_kg:.4g} kg, {tgt.stature_m:.4g} m ({tgt.source}). Ratios vs {src_name}: "
              f"{rl}, {rn}; lengths scaled about the seat bight of the reference seat "
              f"({REFERENCE_SEAT}: {_bight_text()}), so the hip joint is no longer at the origin; lower legs "
              f"turned {math.degrees(phi):+.3f} deg about the knee to reach the same floor. Every scaled "
              f"parameter's source says its law and ratios; the comments below describe the source model.")
    text = "".join(f"# {line}\n" for line in _wrap(header)) + "\n" + tomlkit.dumps(doc)
    spec = _parse_checked(text, new_name)
    report = {
        "name": new_name, "source": src_name, "target": tgt.__dict__.copy(),
        "lambda_L": lam_l, "lambda_N": lam_n, "lambda_L_vs_bmh50m": lam_l_tgt,
        "lambda_N_vs_bmh50m": lam_n_tgt,
        "lambda_m": {g: lam_m[m[0]] for g, m in SEGMENT_GROUPS.items()},
        "mass_kg": spec.total_mass, "stature_m": model_stature(spec),
        "sitting_height_m": sitting_height(spec), "knee_refit_deg": math.degrees(phi),
    }
    return text, report


@dataclass(frozen=True)
class _Scaling:
    """The ratios and point maps of one :func:`scale_occupant` call, shared by its steps."""

    lam_l: float  # stature length scale vs the source
    lam_n: float  # neck length scale vs the source
    lam_m: dict[str, float]  # mass scale per body
    fractions: dict[str, float]  # the target's segment mass fractions
    tgt: Target
    src_name: str
    rl: str  # "lambda_L = ..." (for the sources)
    rn: str  # "lambda_N = ..."
    lenlaw: dict[str, str]  # per body: the length law its points follow (for the sources)
    mapper_for: Callable[[str], Callable[[Any], list[float]]]  # body -> map of a point [m]
    in_mm: Callable[[Callable[[Any], list[float]]], Callable[[Any], list[float]]]

    def length_scale(self, body: str) -> float:
        return self.lam_n if body in NECK_BODIES else self.lam_l

    def move(self, q: Any, body: str, where: str) -> None:
        """A point entry (in mm) of ``body`` moved by the body's map."""
        _check_mm(q, where)
        _set(q, None, self.lenlaw[body], self.src_name, self.in_mm(self.mapper_for(body)))

    def breadth(self, q: Any, body: str) -> None:
        lg = self.length_scale(body)
        _set(q, math.sqrt(self.lam_m[body] / lg),
             f"the cross-section rule (x sqrt(lambda_m / lambda_l) = sqrt({self.lam_m[body]:.5g} / {lg:.5g}))",
             self.src_name)


def _check_mm(q: Any, where: str) -> None:
    if q["unit"] != "mm":
        raise ModelDefinitionError(f"{where}.unit: {q['unit']!r}, family scaling expects coordinates in mm")


def _scale_bodies(doc: Any, sc: _Scaling) -> None:
    """Each body (or each of its parts): mass by the segment mass law, CG by the body's map,
    inertia as m l^2."""
    for bname, b in doc["bodies"].items():
        parts = b["parts"].items() if "parts" in b else [(None, b)]
        lg = sc.length_scale(bname)
        for pname, part in parts:
            where = f"bodies.{bname}" + (f".parts.{pname}" if pname else "")
            grp = SEGMENT_OF[bname]
            _set(part["mass"], sc.lam_m[bname], f"the segment mass law (lambda_m = {sc.lam_m[bname]:.5g}: "
                 f"{sc.tgt.mass_kg:.4g} kg x {grp} fraction {sc.fractions[grp]:.4g})", sc.src_name)
            sc.move(part["cg"], bname, f"{where}.cg")
            _set(part["inertia"], sc.lam_m[bname] * lg**2,
                 f"I ~ m l^2 (x {sc.lam_m[bname]:.5g} x {lg:.5g}^2)", sc.src_name)


def _scale_joints(doc: Any, sc: _Scaling) -> None:
    """Each joint centre with its child's segment; the joint laws by the neck or stature scale."""
    child_of = {j: doc["joints"][j]["child"] for j in doc["joints"]}
    for jname, j in doc["joints"].items():
        child = child_of[jname]
        neck = bool(j.get("neck", False))
        # a joint centre moves with its child's segment (neck joints with the neck; the
        # OC-C1 joint belongs to the head and the neck alike, both maps agree there)
        sc.move(j["centre"], child if child != "head" else "c1", f"joints.{jname}.centre")
        _scale_joint_law(j, sc.lam_n if neck else sc.lam_l, "the neck scale " + sc.rn if neck else sc.rl, sc.src_name)
    if "neck_defaults" in doc:
        _scale_joint_law(doc["neck_defaults"], sc.lam_n, "the neck scale " + sc.rn, sc.src_name)


def _scale_muscles(doc: Any, sc: _Scaling) -> None:
    """[muscles]: a group's maximal moments as torques (Mertz: ~ lambda^3, force ~ lambda^2 x
    lever ~ lambda) with the neck scale for a group on the neck (its upper body the head or a
    neck body), the stature scale otherwise. Unchanged: the maximal angular velocity (fibre
    velocity ~ fibre length ~ lambda over a lever arm ~ lambda), the angles and ratios, and the
    times -- reflex delays and activation time constants are neural and chemical, not
    geometric (a stated choice)."""
    from bmh import laws as lawreg

    for _gname, g in doc.get("muscles", {}).items():
        neck = str(g.get("upper", "")) in (*NECK_BODIES, "head")
        lam, rtext = (sc.lam_n, "the neck scale " + sc.rn) if neck else (sc.lam_l, sc.rl)
        entry = lawreg.MUSCLE_LAWS.get(str(g.get("law", lawreg.DEFAULT_MUSCLE_LAW)))
        dims = {k: v[0] for k, v in entry.schema.items()} if entry is not None else {}
        for k, dim in dims.items():
            if dim == "torque" and isinstance(g.get(k), dict):
                _set(g[k], lam**3, f"maximal muscle moment ~ lambda^3 (force ~ cross-section ~ lambda^2, lever ~ "
                                   f"lambda; {rtext})", sc.src_name)


def _scale_points_and_surfaces(doc: Any, sc: _Scaling) -> None:
    """Points and contact surfaces with their body; surface breadths by the cross-section rule."""
    for pname, pt in doc["points"].items():
        sc.move(pt["at"], str(pt["body"]), f"points.{pname}.at")
    for sname, s in doc["contact_surfaces"].items():
        body = str(s["body"])
        for k in ("top", "bottom"):
            sc.move(s[k], body, f"contact_surfaces.{sname}.{k}")
        sc.breadth(s["breadth"], body)
    for pname, pl in doc.get("contact_planes", {}).items():
        # a face on an occupant body: its point moves with the body, its extent (lengths along
        # the face) scales with the body's length scale; the normal keeps its angle (the maps
        # of the bodies a plane sits on -- the thighs -- do not turn them)
        body = str(pl["body"])
        sc.move(pl["point"], body, f"contact_planes.{pname}.point")
        lg = sc.length_scale(body)
        _set(pl["extent"], lg, f"x the body's length scale ({lg:.5g})", sc.src_name)


def _scale_contours(doc: Any, sc: _Scaling) -> None:
    """Contact contours (circles of chords, e.g. the back of the head): centre with its body,
    radius x the body's length scale, breadth by the cross-section rule, arc unscaled."""
    for cname, cdef in doc.get("contact_contours", {}).items():
        body = str(cdef["body"])
        sc.move(cdef["centre"], body, f"contact_contours.{cname}.centre")
        _set(cdef["radius"], sc.length_scale(body),
             f"the length scale ({sc.rn if body in NECK_BODIES else sc.rl})", sc.src_name)
        sc.breadth(cdef["breadth"], body)


def _scale_contact_laws(doc: Any, sc: _Scaling) -> None:
    """The contact laws' parameters by the tissue pressure rule (lambda_E = 1)."""
    for law in doc["contact_laws"].values():
        dims = _law_dimensions(law, "contact")
        for k, q in law.items():
            if k not in dims or not isinstance(q, dict):
                continue
            f = scale_contact_law_parameter(k, 1.0, sc.lam_l, dimension=dims[k])
            if k in UNSCALED_KEYS or abs(f - 1.0) < 1e-12:
                continue
            _set(q, f, f"the tissue pressure rule (lambda_E = 1, {sc.rl}: x {f:.5g})", sc.src_name)


def _wrap(s: str, width: int = 92) -> list[str]:
    import textwrap

    return textwrap.wrap(s, width)


def _law_dimensions(table: Any, kind: str) -> dict[str, str]:
    """Parameter key -> dimension for a joint or contact-law table (its ``law`` entry in
    the bmh.laws registry when there is one, else the built-in law's keys)."""
    try:
        from bmh import laws as lawreg

        reg = lawreg.JOINT_LAWS if kind == "joint" else lawreg.CONTACT_LAWS
        default = lawreg.DEFAULT_JOINT_LAW if kind == "joint" else lawreg.DEFAULT_CONTACT_LAW
        entry = reg[str(table.get("law", default))]
        return {k: v[0] for k, v in entry.schema.items()}
    except (ImportError, AttributeError, KeyError):
        return dict(_JOINT_DIMENSION if kind == "joint" else _LAW_DIMENSION)


def _scale_joint_law(j: Any, lam: float, rtext: str, src_name: str) -> None:
    dims = _law_dimensions(j, "joint")
    for k in list(j.keys()):
        if k not in dims or k in UNSCALED_KEYS or not isinstance(j[k], dict):
            continue
        dim = dims[k]
        if dim in ("rot_stiffness", "rot_stiffness2", "torque"):
            _set(j[k], scale_joint_stiffness(1.0, lam), f"stiffness ~ lambda^3 ({rtext})", src_name)
        elif dim == "rot_damping":
            _set(j[k], scale_joint_damping(1.0, lam), f"damping ~ lambda^3 lambda_t, lambda_t = lambda ({rtext})", src_name)
        elif dim not in ("angle", "time", "1", "inv_angle"):  # another law's parameter: Mertz dimensions
            f = dimensional_factor(dim, lam, lam**3, lam)
            _set(j[k], f, f"Mertz dimensional scaling (lambda_E = 1, lambda_t = lambda; {rtext}: x {f:.5g})", src_name)


def write_scaled_occupant(out: str | Path, source: str | Path = REFERENCE_MODEL,
                          target: str | Target = "05f", *, name: str | None = None,
                          overwrite: bool = False) -> dict[str, Any]:
    """Scale (:func:`scale_occupant`) and write ``out`` completely or not at all.

    An existing ``out`` is replaced only with ``overwrite`` and only if ``bmh scale`` wrote
    it (its header says so): bmh never replaces a file it did not write. Returns the report.
    """
    out = Path(out)
    if out.exists():
        if not overwrite:
            raise InputError(f"--out {str(out)!r}: exists; expected a new file (or --overwrite to replace "
                             "a file bmh scale wrote)")
        try:
            head = out.read_text(encoding="utf-8").split("\n\n", 1)[0]
        except (OSError, UnicodeDecodeError):
            head = ""
        if SCALE_HEADER_MARK not in head:
            raise InputError(f"--out {str(out)!r}: exists and was not written by bmh scale; not replaced "
                             "(choose another file name)")
    if out.suffix != ".toml":
        raise InputError(f"--out {str(out)!r}: expected a .toml file name")
    tgt = target_from_name(target) if isinstance(target, str) else target
    family = FAMILY.get(tgt.name) == tgt
    # a family member is named bmh<member>, any other size after its file
    text, report = scale_occupant(source, tgt, name=name or (None if family else out.stem))
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return report


# ----------------------------------------------------------------------------- similarity
_GEOMETRY_KEYS = {"cg", "centre", "at", "top", "bottom", "breadth"}
_BODY_DIMENSION = {"mass": "mass", "inertia": "inertia"}


def similarity_scale_document(raw: dict[str, Any], lam_l: float, lam_m: float, lam_t: float) -> dict[str, Any]:
    """Exact dynamic similarity of an occupant (raw TOML dict, any model): every quantity
    x its dimensional factor (:func:`dimensional_factor`) -- all lengths (breadths too) and
    coordinates x lambda_L about the origin, masses x lambda_M, times (damping schedule)
    x lambda_T, angles unchanged. Not the family laws: this is the reference for the
    dimensional-analysis tests. Returns a new dict."""
    import copy

    out = copy.deepcopy(raw)

    def f(dim: str) -> float:
        return dimensional_factor(dim, lam_l, lam_m, lam_t)

    def apply(q: dict[str, Any], dim: str) -> None:
        k = f(dim)
        v = q["value"]
        q["value"] = [c * k for c in v] if isinstance(v, list) else v * k
        if "bounds" in q:
            q["bounds"] = [b * k for b in q["bounds"]]

    for b in out["bodies"].values():
        for part in (b["parts"].values() if "parts" in b else [b]):
            apply(part["mass"], "mass")
            apply(part["cg"], "length")
            apply(part["inertia"], "inertia")
    for j in [*out["joints"].values(), out.get("neck_defaults", {})]:
        dims = _law_dimensions(j, "joint")
        for k, q in j.items():
            if k == "centre":
                apply(q, "length")
            elif k in dims and isinstance(q, dict):
                apply(q, dims[k])
    for pt in out["points"].values():
        apply(pt["at"], "length")
    for s in out["contact_surfaces"].values():
        for k in ("top", "bottom", "breadth"):
            apply(s[k], "length")
    for c in out.get("contact_contours", {}).values():
        for k in ("centre", "radius", "breadth"):
            apply(c[k], "length")
    for pl in out.get("contact_planes", {}).values():
        for k in ("point", "extent"):
            apply(pl[k], "length")
    for law in out["contact_laws"].values():
        dims = _law_dimensions(law, "contact")
        for k, q in law.items():
            if k in dims and isinstance(q, dict):
                apply(q, dims[k])
    return out


# ----------------------------------------------------------------------------- thresholds
#: Euro NCAP 2026 Rear-Mid / Rear-High limits (BioRID-50, a 50th-male dummy) for the two
#: criteria ADSEAT proposed to lower for women [SRC: Euro NCAP `euroncap_rating_2026`
#: 5.4.9, data/cp_template.xlsx, sheet "CP - Rear Whiplash"].
MALE_LIMITS: dict[str, dict[str, Any]] = {
    "NIC": {"unit": "m^2/s^2", "rear_mid": {"hpl": 11.0, "lpl": 24.0, "capping": 27.0},
            "rear_high": {"hpl": 13.0, "lpl": 23.0, "capping": 25.5},
            "source": "SRC: Euro NCAP euroncap_rating_2026 5.4.9 cp_template.xlsx 'CP - Rear Whiplash' (BioRID-50)"},
    "Nkm": {"unit": "1", "rear_mid": {"capping": 0.69}, "rear_high": {"capping": 0.78},
            "source": "SRC: Euro NCAP euroncap_rating_2026 5.4.9 cp_template.xlsx 'CP - Rear Whiplash' (BioRID-50)"},
}
#: ADSEAT suggestion for female occupants [SRC: http://www.adseat.eu/index.php?pageId=69]:
#: NIC reference values -20 %, Nkm reference values -40 %. Proposals, not protocol limits.
ADSEAT_FEMALE_FACTORS = {"NIC": 0.8, "Nkm": 0.6}
ADSEAT_SOURCE = ("SRC: ADSEAT project, http://www.adseat.eu/index.php?pageId=69 -- suggested "
                 "female reference values: NIC -20 %, Nkm -40 % (PROPOSAL, not a protocol limit)")


def occupant_sex(model_name: str) -> str | None:
    """Sex of a built-in family member from its model name (``bmh05f`` -> ``female``);
    None for any other name (pass ``sex=`` to :func:`occupant_thresholds` then)."""
    key = str(model_name).lower().removeprefix("bmh")
    return FAMILY[key].sex if key in FAMILY else None


def occupant_thresholds(occupant: str | Target | None = None, *, sex: str | None = None) -> dict[str, Any]:
    """Criteria thresholds for an occupant (family name, :class:`Target`, or ``sex=``).

    Always the 50th-male limits (:data:`MALE_LIMITS`) and the Nkm intercepts of
    :data:`bmh.criteria.NKM_INTERCEPTS`. For a female occupant also ``female_proposal``:
    NIC limits x 0.8 and the Nkm reference values (intercepts) x 0.6 -- Nkm computed with
    those intercepts is Nkm / 0.6 -- each marked ``status = "proposal"``.
    """
    from bmh.criteria import NKM_INTERCEPTS

    if occupant is not None:
        tgt = occupant if isinstance(occupant, Target) else target_from_name(occupant)
        sex = tgt.sex
    if sex not in ("male", "female"):
        raise InputError(f"occupant sex: {sex!r}, expected 'male' or 'female'")
    nkm_ref = {k: v for k, v in NKM_INTERCEPTS.as_dict().items() if k != "status"}
    out: dict[str, Any] = {
        "sex": sex,
        "male_limits": {**{k: dict(v) for k, v in MALE_LIMITS.items()},
                        "Nkm_intercepts": {**nkm_ref, "status": NKM_INTERCEPTS.status}},
    }
    if sex == "female":
        fn, fk = ADSEAT_FEMALE_FACTORS["NIC"], ADSEAT_FEMALE_FACTORS["Nkm"]
        nic = MALE_LIMITS["NIC"]
        out["female_proposal"] = {
            "status": "proposal",
            "source": ADSEAT_SOURCE,
            "NIC": {"unit": nic["unit"],
                    **{p: {k: v * fn for k, v in nic[p].items()} for p in ("rear_mid", "rear_high")}},
            "Nkm_intercepts": {k: v * fk for k, v in nkm_ref.items()},
            "note": ("a female occupant's Nkm with these reference values is the 50th-male Nkm / "
                     f"{fk}; compare it with the male Nkm limits"),
        }
    return out
