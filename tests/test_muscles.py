"""Active (reflex) muscle groups: the law's pieces by hand, the moment's distribution in the
compiled core by hand, a run against the passive model it extends, the model file's refusals,
and what the JARI case shows with them (issue 20, scope item 1)."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest
import tomlkit

from bmh import laws
from bmh.core import dynamics as dyn
from bmh.errors import ModelDefinitionError
from bmh.model import load_model
from bmh.run import simulate, write_responses_csv
from bmh.summary_schema import find


def test_excitation_is_proportional_and_saturates():
    th = math.radians(30.0)
    assert laws.muscle_excitation(-0.1, th) == 0.0
    assert laws.muscle_excitation(0.0, th) == 0.0
    assert laws.muscle_excitation(math.radians(12.0), th) == pytest.approx(12.0 / 30.0)
    assert laws.muscle_excitation(math.radians(45.0), th) == 1.0


def test_activation_is_the_exact_first_order_response():
    # rising with the activation time, falling with the deactivation time
    assert laws.muscle_activation(0.0, 1.0, 0.010, 0.010, 0.040) == pytest.approx(1.0 - math.exp(-1.0))
    assert laws.muscle_activation(1.0, 0.0, 0.040, 0.010, 0.040) == pytest.approx(math.exp(-1.0))
    assert laws.muscle_activation(0.3, 0.8, 0.0, 0.010, 0.040) == 0.3  # no time, no change
    # two half steps are one whole step (the exact solution composes)
    a = laws.muscle_activation(laws.muscle_activation(0.1, 0.9, 0.003, 0.01, 0.04), 0.9, 0.003, 0.01, 0.04)
    assert a == pytest.approx(laws.muscle_activation(0.1, 0.9, 0.006, 0.01, 0.04))


def test_velocity_factor_hand_values_and_continuity():
    k, fe = 0.25, 1.4
    assert laws.muscle_velocity_factor(0.0, fe, k) == 1.0
    assert laws.muscle_velocity_factor(-1.0, fe, k) == 0.0
    assert laws.muscle_velocity_factor(-2.0, fe, k) == 0.0
    assert laws.muscle_velocity_factor(-0.5, fe, k) == pytest.approx(0.5 / (1.0 + 2.0))  # (1+s)/(1-s/k)
    assert laws.muscle_velocity_factor(50.0, fe, k) == pytest.approx(fe)
    h = 1e-6  # the same slope 1 + 1/k = 5 on both sides of s = 0
    left = (1.0 - laws.muscle_velocity_factor(-h, fe, k)) / h
    right = (laws.muscle_velocity_factor(h, fe, k) - 1.0) / h
    assert left == pytest.approx(5.0, rel=1e-4) and right == pytest.approx(5.0, rel=1e-4)
    # net moment: extensors minus flexors; extending (omega > 0) lengthens the flexors
    m = laws.muscle_moment(0.5, 0.2, 0.0, 30.0, 51.0, 33.0, fe, k)
    assert m == pytest.approx(0.2 * 51.0 - 0.5 * 30.0)


@pytest.fixture(scope="module")
def runs():
    return simulate("bmh50m", "jari"), simulate("bmh50m_active", "jari")


def test_muscle_moment_acts_on_every_joint_between_its_bodies(runs):
    """Q with the muscles minus Q without, at a state with the head turned back by 12 deg at
    C1-head after the onset: the flexors' moment -12/30 x 30 N m on each neck hinge, on the
    lumbar hinges nothing (no deviation there), elsewhere nothing."""
    cm = runs[1].raw.cm
    neck = [g for g, n in enumerate(cm.muscle_names) if n == "neck"][0]
    up, lo = int(cm.muscle_p[neck, laws.MG_UP]), int(cm.muscle_p[neck, laws.MG_LO])
    q0 = cm.q0.copy()
    v = np.zeros(cm.ndof)
    t = float(cm.muscle_p[:, laws.MG_TON].max()) + 0.01

    def q_with_muscles(q, theta0_from):
        mus = dyn.make_muscles(cm.muscle_p, 0)
        # the sensed angles at q0 (world angles of the bodies: sums of the root and hinge angles)
        parent = cm.parent

        def world(b, qq):
            a = 0.0
            while b > 0:
                a += qq[b + 2]
                b = parent[b]
            return a + qq[2]
        for g in range(cm.muscle_p.shape[0]):
            u, r = int(cm.muscle_p[g, laws.MG_UP]), int(cm.muscle_p[g, laws.MG_REF])
            mus.st[g, laws.MS_TH0] = world(u, theta0_from) - (world(r, theta0_from) if r >= 0 else 0.0)
            mus.st[g, laws.MS_T] = t - 10.0  # long ago: the activation has reached the excitation
        ws = cm.workspace()
        dyn.assemble(t, q, v, 0.0, cm.g, cm.tree, cm.joints, cm.contacts, dyn.Memory(*(a.copy() for a in cm.mem0)),
                     False, ws, True, mus, dyn.NO_BELTS)
        q_m = ws.Q.copy()
        dyn.assemble(t, q, v, 0.0, cm.g, cm.tree, cm.joints, cm.contacts, dyn.Memory(*(a.copy() for a in cm.mem0)),
                     False, ws, True, dyn.NO_MUSCLES, dyn.NO_BELTS)
        return q_m - ws.Q

    q = q0.copy()
    q[up + 2] += math.radians(12.0)  # the head's hinge (C1-head)
    dq = q_with_muscles(q, q0)
    expect = np.zeros(cm.ndof)
    b = up
    while b != lo:
        expect[b + 2] = -(12.0 / 30.0) * 30.0
        b = cm.parent[b]
    assert np.allclose(dq, expect, atol=1e-9), (dq, expect)
    assert np.count_nonzero(expect) == 8  # the eight neck levels C7-T1 .. C1-head


def test_run_is_the_passive_run_until_the_onset_then_recovers(runs):
    passive, active = runs
    t = active.responses["time_s"].values
    onset = float(active.raw.cm.muscle_p[:, laws.MG_TON].min())
    before = t < onset
    a = passive.responses["head_rel_t1_rot_deg"].values
    b = active.responses["head_rel_t1_rot_deg"].values
    assert np.array_equal(a[before], b[before])
    assert not np.array_equal(a, b)
    # issue 20's JARI must-show, for the active model: peak <= 60 deg and the head comes back
    assert b.max() <= 60.0
    assert b[-1] < 0.25 * b.max()
    assert active.summary["criteria"]["head_rebound_velocity"]["value"] is not None
    # the passive model: still extending at the end of the record (the defect the muscles address)
    assert a[-1] >= 0.95 * a.max()


def test_recorded_moment_is_the_law_of_the_recorded_activations(runs):
    """The recorded net moment equals the law evaluated on the recorded activations and the
    head-T1 rate from the recorded velocities (the sum of the neck hinges' rates)."""
    active = runs[1]
    cm, raw = active.raw.cm, active.raw
    g = cm.muscle_names.index("neck")
    p = cm.muscle_p[g]
    up, lo = int(p[laws.MG_UP]), int(p[laws.MG_LO])
    dofs = []
    b = up
    while b != lo:
        dofs.append(b + 2)
        b = cm.parent[b]
    omega = raw.v[:, dofs].sum(axis=1)
    af, ae, m = raw.muscles[:, g, 0], raw.muscles[:, g, 1], raw.muscles[:, g, 2]
    want = [laws.muscle_moment(af[i], ae[i], omega[i], p[laws.MG_MF], p[laws.MG_ME], p[laws.MG_WMAX],
                               p[laws.MG_FECC], p[laws.MG_KHILL]) for i in range(omega.size)]
    assert np.allclose(m, want, rtol=1e-12, atol=1e-9)
    assert 0.0 <= af.min() and af.max() <= 1.0 and 0.0 <= ae.min() and ae.max() <= 1.0
    assert np.abs(m).max() <= max(p[laws.MG_MF], p[laws.MG_ME]) * p[laws.MG_FECC] + 1e-9
    # the activation never rises faster than its time constant allows
    t = raw.t
    dt = np.diff(t)
    bound = 1.0 - (1.0 - af[:-1]) * np.exp(-dt / p[laws.MG_TACT])
    assert np.all(af[1:] <= bound + 1e-12)


def test_channels_summary_and_csv(runs, tmp_path):
    active = runs[1]
    ds = active.responses
    assert list(ds["muscle_group"].values) == ["neck", "lumbar"]
    assert ds["muscle_moment_nm"].attrs["units"] == "N*m"
    mus = active.summary["muscles"]
    assert mus["neck"]["onset_s"] >= float(active.raw.cm.muscle_p[0, laws.MG_TON])
    assert mus["neck"]["moment_min_nm"] == pytest.approx(float(ds["muscle_moment_nm"].values[:, 0].min()))
    for g, block in mus.items():
        for k in block:
            assert find(f"muscles.{g}.{k}") is not None, k
    write_responses_csv(ds, tmp_path / "r.csv")
    head = (tmp_path / "r.csv").read_text().splitlines()[0].split(",")
    assert "neck_muscle_moment_nm" in head and "lumbar_muscle_extensor_activation" in head
    assert "muscles" not in runs[0].summary


def _model_with(tmp_path, edit):
    doc = tomlkit.parse(resources.files("bmh.data").joinpath("models/bmh50m_active.toml").read_text(encoding="utf-8"))
    edit(doc["muscles"])
    path = tmp_path / "m.toml"
    path.write_text(tomlkit.dumps(doc), encoding="utf-8")
    return path


@pytest.mark.parametrize("edit, match", [
    (lambda m: m["neck"].__setitem__("lower", "head"), r"muscles\.neck\.lower: 'head' is not below 'head'"),
    (lambda m: m["neck"].__setitem__("lower", "thigh"), r"muscles\.neck\.lower: 'thigh' is not below"),
    (lambda m: m["neck"].__setitem__("upper", "skull"), r"muscles\.neck\.upper: 'skull', expected one of the bodies"),
    (lambda m: m["neck"].__setitem__("sense", "vision"), r"muscles\.neck\.sense: 'vision'"),
    (lambda m: m["neck"].__setitem__("law", "hill3d"), r"muscles\.neck\.law: 'hill3d'"),
    (lambda m: m["neck"]["eccentric_factor"].__setitem__("value", 0.8), r"eccentric_factor\.value: 0\.8, expected >= 1"),
    (lambda m: m["lumbar"]["deactivation_time"].__setitem__("value", 5.0), r"lumbar\.deactivation_time\.value: 5 ms, expected at least"),
    (lambda m: m["neck"]["max_flexion_moment"].__setitem__("unit", "N*m/rad"), r"max_flexion_moment\.unit"),
    (lambda m: m["neck"].pop("onset_delay"), r"muscles\.neck\.onset_delay: missing"),
])
def test_model_file_refusals(tmp_path, edit, match):
    with pytest.raises(ModelDefinitionError, match=match):
        load_model(_model_with(tmp_path, edit))


def test_active_model_is_bmh50m_plus_muscles():
    a, p = load_model("bmh50m_active"), load_model("bmh50m")
    assert [m.name for m in a.muscles] == ["neck", "lumbar"] and p.muscles == ()
    assert a.joints == p.joints and a.bodies == p.bodies and a.laws == p.laws
