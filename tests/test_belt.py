"""The seat belt: its law by hand, its force in the compiled core against the gradient of its
elastic energy (an independent finite-difference computation), a belted run's physics, and the
environment file's refusals (issue 20, scope item 2)."""

from __future__ import annotations

import itertools
from importlib import resources

import numpy as np
import pytest
import tomlkit

from bmh import laws
from bmh.core import assemble
from bmh.core import dynamics as dyn
from bmh.errors import ModelDefinitionError
from bmh.model import load_environment, load_model
from bmh.model.load import check_case
from bmh.run import simulate, write_responses_csv
from bmh.summary_schema import find


def test_tension_law_by_hand():
    assert laws.belt_tension(0.30, 0.31, 5.0, 1e5, 500.0) == 0.0  # slack: nothing, whatever the rate
    assert laws.belt_tension(0.32, 0.31, 0.0, 1e5, 500.0) == pytest.approx(1000.0)  # 10 mm x 100 kN/m
    assert laws.belt_tension(0.32, 0.31, 1.0, 1e5, 500.0) == pytest.approx(1500.0)  # + 500 N s/m x 1 m/s
    assert laws.belt_tension(0.32, 0.31, -4.0, 1e5, 500.0) == 0.0  # webbing never pushes
    assert laws.belt_potential(0.32, 0.31, 1e5) == pytest.approx(0.5 * 1e5 * 0.01 ** 2)


def test_free_length_retractor_reels_in_and_pays_out_only_its_give():
    # no retractor: fixed
    assert laws.belt_free_length(0.20, 0.30, False, 0.01) == 0.30
    # a retractor follows a shorter segment (plus its give), never a longer one
    assert laws.belt_free_length(0.20, 0.30, True, 0.025) == pytest.approx(0.225)
    assert laws.belt_free_length(0.40, 0.30, True, 0.025) == 0.30
    assert laws.belt_free_length(0.29, 0.30, True, 0.025) == 0.30  # within its give: unchanged


@pytest.fixture(scope="module")
def belted():
    return simulate("bmh50m", "generic_seat_belted")


def _lengths(cm, q):
    """Length of every belt segment at q -- anchor, occupant point(s), buckle -- from the world
    positions of the post-processing kernel's body frames (not the belt code)."""
    out = dyn.make_output(1, q.size, cm.parent.size, cm.pr_body.size)
    out.q[0] = q
    nb = cm.parent.size
    pos, ang = np.zeros((1, nb, 2)), np.zeros((1, nb))
    dyn.postprocess(out, cm.tree, cm.workspace(), np.arange(nb, dtype=np.int64), np.zeros((nb, 2)),
                    np.zeros(0, dtype=np.int64), pos, np.zeros((1, nb, 2)), ang, np.zeros((1, 0, 3)))

    def world(b, local):
        if b < 0:  # on the sled
            return np.asarray(local, dtype=float)
        c, s = np.cos(ang[0, b]), np.sin(ang[0, b])
        return pos[0, b] + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
    lengths = []
    for row in cm.belt_p:
        path = [world(int(row[laws.BP_ABODY]), row[laws.BP_AX:laws.BP_AH + 1]),
                world(int(row[laws.BP_BODY]), row[laws.BP_PX:laws.BP_PH + 1])]
        if row[laws.BP_BODY2] >= 0:
            path.append(world(int(row[laws.BP_BODY2]), row[laws.BP_P2X:laws.BP_P2H + 1]))
        if row[laws.BP_BBODY] > -1.5:
            path.append(world(int(row[laws.BP_BBODY]), row[laws.BP_BX:laws.BP_BH + 1]))
        lengths.append(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(path)))
    return lengths


def test_belt_force_is_minus_the_gradient_of_its_energy(belted):
    """Generalised belt forces (Q with the belt minus Q without, at rest, both segments taut by
    a chosen free length) against -dV/dq by central differences of V = sum 1/2 k (L(q) - Lf)^2,
    L from the body frames of the post-processing kernel."""
    cm = belted.raw.cm
    q0 = cm.q0.copy()
    assert cm.belt_p[:, laws.BP_BODY2].max() >= 0  # the diagonal runs over two occupant points
    free = np.array(_lengths(cm, q0)) - 0.02  # 20 mm stretched
    k = cm.belt_p[:, laws.BP_K]

    def energy(q):
        return sum(laws.belt_potential(li, fi, ki) for li, fi, ki in zip(_lengths(cm, q), free, k))

    belts = dyn.make_belts(cm.belt_p, 0)
    belts.st[:, laws.BS_LF] = free
    ws = cm.workspace()
    v = np.zeros(cm.ndof)
    mem = dyn.Memory(*(a.copy() for a in cm.mem0))
    dyn.assemble(0.0, q0, v, 0.0, cm.g, cm.tree, cm.joints, cm.contacts, mem, False, ws, True, cm.muscles(0), belts)
    q_belt = ws.Q.copy()
    dyn.assemble(0.0, q0, v, 0.0, cm.g, cm.tree, cm.joints, cm.contacts, mem, False, ws, True, cm.muscles(0), dyn.NO_BELTS)
    got = q_belt - ws.Q
    h = 1e-6
    want = np.zeros(cm.ndof)
    for i in range(cm.ndof):
        dq = np.zeros(cm.ndof)
        dq[i] = h
        want[i] = -(energy(q0 + dq) - energy(q0 - dq)) / (2 * h)
    assert np.abs(want).max() > 100.0  # the test pulls with real force
    assert np.allclose(got, want, rtol=1e-5, atol=1e-3 * np.abs(want).max()), (got, want)


def test_a_belted_run(belted):
    raw, ds = belted.raw, belted.responses
    tension = raw.belts[:, :, 0]
    assert tension.min() >= 0.0
    assert np.all(tension[0] == 0.0)  # at rest: the lap belt has slack, the diagonal its give
    # the lap belt is slack while the pelvis moves rearward into the seat back (the first 100 ms)
    t = raw.t
    lap = raw.cm.belt_names.index("lap")
    assert tension[t < 0.1, lap].max() == 0.0
    # a slack belt does nothing: the run is the unbelted seat's until the first segment carries
    # load, and differs after
    unbelted = simulate("bmh50m", "generic_seat")
    first = int(np.flatnonzero(tension.max(axis=1) > 0.0)[0])
    a, b = unbelted.responses["t1_x_m"].values, ds["t1_x_m"].values
    assert np.array_equal(a[:first + 1], b[:first + 1])
    assert not np.array_equal(a, b)
    assert "belt" not in unbelted.summary
    # channels, summary, csv
    assert list(ds["belt_segment"].values) == ["lap", "shoulder"]
    blk = belted.summary["belt"]
    assert blk["lap"]["tension_max_n"] == pytest.approx(float(tension[:, lap].max()))
    for seg, b in blk.items():
        for key in b:
            assert find(f"belt.{seg}.{key}") is not None


def test_csv_has_the_belt(belted, tmp_path):
    write_responses_csv(belted.responses, tmp_path / "r.csv")
    head = (tmp_path / "r.csv").read_text().splitlines()[0].split(",")
    assert "lap_belt_tension_n" in head and "shoulder_belt_length_m" in head


def _env_with(tmp_path, edit):
    doc = tomlkit.parse(resources.files("bmh.data").joinpath("environments/generic_seat_belted.toml").read_text(encoding="utf-8"))
    edit(doc["belt"])
    path = tmp_path / "e.toml"
    path.write_text(tomlkit.dumps(doc), encoding="utf-8")
    return path


@pytest.mark.parametrize("edit, match", [
    (lambda b: b["segments"]["lap"].__setitem__("landmark", "navel"), r"belt\.segments\.lap\.landmark: 'navel'"),
    (lambda b: b["segments"]["lap"].__setitem__("anchor_body", "b_pillar"), r"anchor_body: 'b_pillar', expected 'sled'"),
    (lambda b: b["segments"]["lap"].__setitem__("strands", 3), r"strands: 3, expected 1 or 2"),
    (lambda b: b["segments"]["lap"]["slack"].__setitem__("value", 300.0), r"slack\.value: 300 mm, expected at most 200 mm"),
    (lambda b: b["segments"]["lap"].__setitem__("retractor", "yes"), r"retractor: 'yes', expected true or false"),
    (lambda b: b["webbing_ea"].__setitem__("unit", "N/m"), r"belt\.webbing_ea\.unit"),
    (lambda b: b["segments"]["lap"].__setitem__("buckle_body", "sled"), r"buckle_body: given without a buckle"),
    (lambda b: b.__setitem__("segments", {}), r"belt\.segments: .*expected a table of segments"),
])
def test_environment_refusals(tmp_path, edit, match):
    with pytest.raises(ModelDefinitionError, match=match):
        load_environment(_env_with(tmp_path, edit))


def test_an_occupant_without_belt_landmarks_is_refused_at_load(tmp_path):
    doc = tomlkit.parse(resources.files("bmh.data").joinpath("models/bmh50m.toml").read_text(encoding="utf-8"))
    del doc["points"]["belt_shoulder"]
    path = tmp_path / "m.toml"
    path.write_text(tomlkit.dumps(doc), encoding="utf-8")
    with pytest.raises(ModelDefinitionError, match=r"belt\.segments\.shoulder\.landmark: 'belt_shoulder': occupant model"):
        check_case(load_model(path), load_environment("generic_seat_belted"))


def test_an_anchor_on_the_landmark_is_refused_at_load(tmp_path):
    # the lap anchor put on the pelvis point (60, -40) mm: no direction to pull in
    path = _env_with(tmp_path, lambda b: b["segments"]["lap"]["anchor"].__setitem__("value", [60.0, -40.0]))
    with pytest.raises(ModelDefinitionError, match=r"belt\.segments\.lap: the webbing from anchor to belt_lap is 0 mm"):
        check_case(load_model("bmh50m"), load_environment(path))


def test_unbelted_cases_have_no_belt():
    assert assemble.build(load_model("bmh50m"), load_environment("jari")).belt_p.shape == (0, laws.N_BP)
