"""The progressive limb law (bmh.laws.progressive_limit_torque, registry entry
"progressive_limit"): hand-computed torques, its potential, the registry entry and the loader's
refusals, the dispatcher, and the occupant that uses it (bmh50m_soft_limbs)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bmh import laws
from bmh.errors import ModelDefinitionError
from bmh.model import load_model

MODELS = Path(__file__).resolve().parent.parent / "src" / "bmh" / "data" / "models"
LIMBS = ("shoulder", "elbow", "hip", "knee")


def _t(e, k=0.0, lo=-1.0, hi=0.5, mlo=0.0, blo=10.0, mhi=0.0, bhi=10.0):
    return laws.progressive_limit_torque(e, k, lo, hi, mlo, blo, mhi, bhi)


def _u(e, k=0.0, lo=-1.0, hi=0.5, mlo=0.0, blo=10.0, mhi=0.0, bhi=10.0):
    return laws.progressive_limit_potential(e, k, lo, hi, mlo, blo, mhi, bhi)


def test_torque_by_hand():
    # no limit terms: a linear spring, 10 N m/rad x 0.3 rad
    assert _t(0.3, k=10.0) == pytest.approx(3.0, rel=1e-15)
    # the initial posture carries no torque, whatever the terms
    assert _t(0.0, k=10.0, mlo=2.0, mhi=3.0) == 0.0
    # the upper term doubles every ln 2 / B beyond hi: at hi + ln2/10 it is 2 x 2 N m, less the
    # constant 2 exp(-10 x 0.5) that zeroes it at the posture
    e = 0.5 + math.log(2.0) / 10.0
    assert _t(e, mhi=2.0) == pytest.approx(4.0 - 2.0 * 0.006737947, abs=1e-9)
    # at the bound itself: the reference moment less the same constant
    assert _t(0.5, mhi=2.0) == pytest.approx(2.0 - 0.013475894, abs=1e-9)
    # the lower term: the mirror image (a negative torque, 3 N m x e^1 at 0.1 rad below lo)
    assert _t(-1.1, mlo=3.0, blo=10.0) == pytest.approx(-(3.0 * 2.718281828 - 3.0 * 4.539993e-5), abs=1e-8)
    # a term of zero moment is absent (its rate does not matter)
    assert _t(0.9, k=1.0, mhi=0.0, bhi=1e3) == pytest.approx(0.9)


def test_no_wall_the_stiffness_rises_smoothly():
    """Beyond the bound the slope grows by e per 1/B rad; at the bound it is k + M B (a
    finite step, no jump of the torque itself)."""
    k, mhi, bhi = 5.0, 6.0, 30.0
    h = 1e-7
    slope = (_t(0.5 + h, k=k, mhi=mhi, bhi=bhi) - _t(0.5 - h, k=k, mhi=mhi, bhi=bhi)) / (2 * h)
    assert slope == pytest.approx(k + mhi * bhi, rel=1e-5)
    s1 = (_t(0.5 + 1 / bhi + h, k=k, mhi=mhi, bhi=bhi) - _t(0.5 + 1 / bhi - h, k=k, mhi=mhi, bhi=bhi)) / (2 * h)
    assert s1 - k == pytest.approx(math.e * mhi * bhi, rel=1e-5)


@pytest.mark.parametrize("e", [-1.3, -1.0, -0.4, 0.0, 0.2, 0.5, 0.7])
def test_potential_is_the_integral_of_the_torque(e):
    p = dict(k=8.0, mlo=1.5, blo=20.0, mhi=2.5, bhi=12.0)
    assert _u(0.0, **p) == 0.0
    # the torque is the slope of the potential (central difference)
    h = 1e-6
    assert (_u(e + h, **p) - _u(e - h, **p)) / (2 * h) == pytest.approx(_t(e, **p), rel=1e-6, abs=1e-9)
    # and the potential is the integral (trapezoids on a fine grid)
    x = np.linspace(0.0, e, 20001)
    y = np.array([_t(xx, **p) for xx in x])
    assert _u(e, **p) == pytest.approx(float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x))), rel=1e-6, abs=1e-12)
    assert _u(e, **p) >= 0.0  # a spring that resists both ways stores energy both ways


def test_registry_entry_is_built_in_with_its_schema():
    entry = laws.JOINT_LAWS["progressive_limit"]
    assert entry.code == laws.JOINT_PROGRESSIVE < laws.N_BUILTIN_JOINT  # dispatched without a function pointer
    assert entry.function is laws.progressive_limit_torque
    assert entry.potential is laws.progressive_limit_potential
    s = entry.schema
    assert s["stiffness"] == ("rot_stiffness", "scalar", ">=0")
    assert s["rom"] == ("angle", "vec2", "range")
    for side in ("lower", "upper"):
        assert s[f"limit_moment_{side}"] == ("torque", "scalar", ">=0")
        assert s[f"limit_rate_{side}"] == ("inv_angle", "scalar", ">0")
    assert set(laws.JOINT_DAMPING_SCHEMA) <= set(s)  # every joint's damping c(t)
    assert laws.law_columns("progressive_limit") == entry.columns == (
        "limit_moment_lower", "limit_rate_lower", "limit_moment_upper", "limit_rate_upper")
    assert laws.plugin_columns("progressive_limit") == ()  # not a plug-in: no function tuple in the core


def test_dispatcher_reads_the_row():
    row = np.zeros((2, laws.N_JL))
    row[1, laws.JL_K], row[1, laws.JL_LO], row[1, laws.JL_HI] = 4.0, -0.8, 0.6
    row[1, laws.PL_MLO], row[1, laws.PL_BLO], row[1, laws.PL_MHI], row[1, laws.PL_BHI] = 1.0, 15.0, 2.0, 25.0
    for e in (-1.0, -0.2, 0.0, 0.3, 0.7):
        want = _t(e, 4.0, -0.8, 0.6, 1.0, 15.0, 2.0, 25.0)
        assert laws.joint_torque(laws.JOINT_PROGRESSIVE, e, row, 1, 0.0) == want
        assert laws.joint_energy(laws.JOINT_PROGRESSIVE, e, row, 1, 0.0) == _u(e, 4.0, -0.8, 0.6, 1.0, 15.0, 2.0, 25.0)
        assert laws.joint_memory(laws.JOINT_PROGRESSIVE, e, row, 1, 0.25) == 0.25  # no memory


def _elbow_file(tmp_path, **changes) -> Path:
    """bmh50m_soft_limbs with its elbow's progressive-law keys changed (key -> TOML value text, or
    None to drop)."""
    text = (MODELS / "bmh50m_soft_limbs.toml").read_text()
    head, rest = text.split("[joints.elbow]", 1)
    block, tail = rest.split("\n[", 1)
    lines = block.split("\n")
    for key, val in changes.items():
        i = next(i for i, ln in enumerate(lines) if ln.startswith(f"{key} ="))
        if val is None:
            del lines[i]
        else:
            lines[i] = f"{key} = {val}"
    p = tmp_path / "m.toml"
    p.write_text(head + "[joints.elbow]" + "\n".join(lines) + "\n[" + tail)
    return p


def test_the_loader_refuses_bad_progressive_parameters(tmp_path):
    with pytest.raises(ModelDefinitionError, match=r"joints\.elbow\.limit_rate_upper.*missing"):
        load_model(_elbow_file(tmp_path, limit_rate_upper=None))
    with pytest.raises(ModelDefinitionError, match=r"joints\.elbow\.limit_rate_lower"):
        load_model(_elbow_file(tmp_path, limit_rate_lower='{ value = -3.0, unit = "1/rad", source = "user: test" }'))
    with pytest.raises(ModelDefinitionError, match=r"joints\.elbow\.limit_moment_upper"):
        load_model(_elbow_file(tmp_path, limit_moment_upper='{ value = 2.0, unit = "N*m/rad", source = "user: test" }'))
    with pytest.raises(ModelDefinitionError, match=r"joints\.elbow\.end_stiffness"):  # the BMH law's key
        load_model(_elbow_file(tmp_path, stiffness='{ value = 5.0, unit = "N*m/rad", source = "user: test" }\n'
                                                    'end_stiffness = { value = 5.0, unit = "N*m/rad", source = "user: test" }'))


def test_rates_per_degree_are_converted(tmp_path):
    m = load_model(_elbow_file(tmp_path, limit_rate_lower='{ value = 0.5, unit = "1/deg", source = "user: test" }'))
    assert dict(m.joint("elbow").params)["limit_rate_lower"] == pytest.approx(0.5 * 180.0 / math.pi)


def test_soft_limbs_is_bmh50m_but_for_its_limb_laws():
    """bmh50m_soft_limbs: the progressive law on the four limb joints with bmh50m's mid-range
    stiffness and damping; every other joint, body and surface as bmh50m. The default occupant
    and the family keep the BMH law on the limbs (docs/model.md, "Limb laws": the 35 km/h
    calibration targets)."""
    ref, m = load_model("bmh50m"), load_model("bmh50m_soft_limbs")
    for j in ref.joints:
        b = m.joint(j.name)
        if j.name in LIMBS:
            assert (j.law, b.law) == ("bmh_joint", "progressive_limit"), j.name
            assert b.stiffness == j.stiffness and b.damping == j.damping and b.damping_times == j.damping_times
        else:
            assert b == j, j.name
    assert m.bodies == ref.bodies and m.surfaces == ref.surfaces and m.planes == ref.planes
    for fam in ("bmh05f", "bmh50f", "bmh95m"):
        assert {load_model(fam).joint(j).law for j in LIMBS} == {"bmh_joint"}, fam


def test_hip_and_knee_coefficients_are_the_sourced_ones():
    """Anderson & Pandy 1999 limit terms (docs/references.md) mapped to the deflection from the
    posture by hand: hip flexion 65 deg, knee angle -62 deg (the file's reasoning)."""
    m = load_model("bmh50m_soft_limbs")
    hip, knee = dict(m.joint("hip").params), dict(m.joint("knee").params)
    assert (hip["limit_moment_upper"], hip["limit_rate_upper"]) == (2.44, 5.05)
    assert (hip["limit_moment_lower"], hip["limit_rate_lower"]) == (1.51, 21.88)
    assert (knee["limit_moment_upper"], knee["limit_rate_upper"]) == (6.09, 33.94)
    assert (knee["limit_moment_lower"], knee["limit_rate_lower"]) == (11.03, 11.33)
    assert math.degrees(m.joint("hip").rom[1]) == pytest.approx(math.degrees(1.81) - 65.0, abs=0.05)
    assert math.degrees(m.joint("hip").rom[0]) == pytest.approx(-40.0 - 65.0, abs=0.05)
    assert math.degrees(m.joint("knee").rom[1]) == pytest.approx(math.degrees(0.13) + 62.0, abs=0.1)
    assert math.degrees(m.joint("knee").rom[0]) == pytest.approx(math.degrees(-2.4) + 62.0, abs=0.1)
