"""Calibration ensembles: journal reading, target groups, Pareto front, member selection,
parameter spread, propagation of the criteria, output files and the `bmh ensemble` command.

The journals are synthetic (hand-made rows on the real parameter list of the
himmetoglu2009_physio targets); one small real propagation runs two members on the case.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bmh.calibration import load_targets
from bmh.calibration.calibrate import _journal_header, parameter_defs
from bmh.calibration.ensemble import (
    build_ensemble,
    group_costs,
    load_journal,
    load_journals,
    load_members,
    meets_targets,
    parameter_spread,
    pareto_front,
    propagate,
    propagate_members,
    select_members,
    target_group,
    unique_points,
    write_ensemble,
    write_members,
)
from bmh.errors import InputError

TARGETS = "himmetoglu2009_physio"


@pytest.fixture(scope="module")
def case():
    ts = load_targets(TARGETS)
    return ts, parameter_defs(ts, ts.model, ts.environment)


def _row(name, quantity, cost, ok=True, scenario="", weight=1.0):
    return {"name": name, "quantity": quantity, "scenario": scenario, "kind": "value", "model": 1.0,
            "cost": cost, "weight": weight, "pass": ok, "unit": "", "source": "test", "target": 1.0,
            "tolerance": 1.0, "error": 0.0}


def _rows(paper=(0.1, 0.2), physio=(0.3,), fail=(), extra=()):
    """Rows of 2 paper targets (TS1, the retraction time), 2 physiology targets (head
    extension, the 16 km/h T1 acceleration), a weight-0 row that always fails; ``fail``:
    names that fail."""
    rows = [_row("TS1", "torso_max_rotation_deg.TS1", paper[0], "TS1" not in fail),
            _row("retraction time", "events.max_head_retraction_s", paper[1], "retraction time" not in fail),
            _row("head extension", "peaks.head_rel_t1_rot_deg.max", physio[0], "head extension" not in fail),
            _row("T1 accel 16", "criteria.t1_accel_x", 0.0, "T1 accel 16" not in fail, scenario="dv16"),
            _row("reported only", "seat_contact.pelvis_on_back.initial_force_n", 0.0, False, weight=0.0)]
    return rows + list(extra)


def _write_journal(folder, ts, defs, seed, points, *, model=None):
    """points: [(u, rows) or (u, rows, error)]; the objective is the sum of the row costs."""
    folder.mkdir(parents=True, exist_ok=True)
    head = {"journal": "bmh-calibration",
            **_journal_header(ts, defs, seed=seed, popsize=30, sigma0=0.25, refine=0.2, max_ev=100,
                              model=model or ts.model, environment=ts.environment)}
    lines = [json.dumps(head)]
    for i, pt in enumerate(points):
        u, rows = pt[0], pt[1]
        err = pt[2] if len(pt) > 2 else None
        obj = 1e4 if err else sum(r["cost"] for r in rows)
        lines.append(json.dumps({"phase": 0, "generation": i // 10, "member": i % 10, "u": [float(x) for x in u],
                                 "objective": obj, "rows": [] if err else rows, "values": {}, "error": err}))
    (folder / "journal.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return folder


def _u0(defs):
    return np.array([d.u(d.initial) for d in defs])


# ----------------------------------------------------------------------------- groups, Pareto
def test_target_group_by_quantity():
    assert target_group({"quantity": "torso_max_rotation_deg.TS3", "scenario": ""}) == "paper"
    assert target_group({"quantity": "events.pelvis_seatback_separation_s", "scenario": ""}) == "paper"
    assert target_group({"quantity": "pulse.delta_v_kmh", "scenario": ""}) == "paper"
    for q in ("criteria.NIC", "peaks.head_rel_t1_rot_deg.max", "head_retraction.value_m",
              "seat_contact.thighs_on_pan.initial_force_n", "stemper.head_t1_angle.iso18571"):
        assert target_group({"quantity": q, "scenario": ""}) == "physiology"
    # the paper reports the 9.3 km/h case only: another scenario's event is physiology
    assert target_group({"quantity": "events.max_head_retraction_s", "scenario": "dv24"}) == "physiology"
    rows = _rows(paper=(1.5, 2.0), physio=(4.0,)) + [_row("x", "criteria.Nkm", 0.25)]
    assert group_costs(rows) == {"paper": 3.5, "physiology": 4.25}


def test_pareto_front_hand_checked():
    pts = [(1, 5), (2, 3), (3, 3), (2, 4), (4, 1), (5, 0.5), (5, 2), (0.5, 10), (1, 5), (6, 0.5), (7, 9),
           (math.inf, 0.0), (0.1, math.nan)]
    # (3,3) is beaten by (2,3), (2,4) by (2,3), (5,2) by (4,1), (6,0.5) by (5,0.5), (7,9) by all;
    # the duplicate (1,5) stays; non-finite costs are left out
    assert pareto_front(pts) == [(0.5, 10), (1, 5), (1, 5), (2, 3), (4, 1), (5, 0.5)]
    assert pareto_front([]) == []
    assert pareto_front([(3, 3)]) == [(3, 3)]
    # the same with a key
    objs = [{"a": a, "b": b} for a, b in [(2, 2), (1, 3), (3, 1), (2, 3)]]
    assert pareto_front(objs, key=lambda o: (o["a"], o["b"])) == [objs[1], objs[0], objs[2]]


# ----------------------------------------------------------------------------- reading
def test_load_journal_points_overrides_and_costs(tmp_path, case):
    ts, defs = case
    rng = np.random.default_rng(4)
    us = [rng.uniform(0, 1, len(defs)) for _ in range(3)]
    j = _write_journal(tmp_path / "c", ts, defs, 77, [(us[0], _rows((1.0, 2.0), (3.0,))),
                                                      (us[1], _rows((0.5, 0.0), (0.25,), fail=("TS1",))),
                                                      (us[2], [], "integration failed")])
    jr = load_journal(j)
    assert jr.seed == 77 and jr.model == ts.model and jr.environment == ts.environment
    assert len(jr.points) == 3 and [p.ok for p in jr.points] == [True, True, False]
    p = jr.points[0]
    assert (p.paper_cost, p.physiology_cost, p.objective) == (3.0, 3.0, 6.0)
    assert jr.points[1].misses() == ["TS1"]  # the weight-0 row does not count
    # overrides: the header's bounds applied to u by hand (log: lower * (upper/lower)**u)
    for d, ui in zip(defs, us[0]):
        want = d.lower * (d.upper / d.lower) ** ui if d.log else d.lower + ui * (d.upper - d.lower)
        for path in d.paths:
            assert p.overrides[path] == pytest.approx(want, rel=1e-12)
    assert set(p.overrides) == {path for d in defs for path in d.paths}
    # the same through the journal file itself
    assert len(load_journal(j / "journal.jsonl").points) == 3


def test_journal_refusals(tmp_path, case):
    ts, defs = case
    with pytest.raises(InputError, match=r"no journal\.jsonl"):
        load_journal(tmp_path)
    with pytest.raises(InputError, match="no such file"):
        load_journal(tmp_path / "missing")
    j = _write_journal(tmp_path / "c", ts, defs, 1, [(_u0(defs), _rows()), (_u0(defs), _rows()), (_u0(defs), _rows())])
    f = j / "journal.jsonl"
    lines = f.read_text().splitlines()
    # a damaged line in the middle: an error naming the file and the line
    f.write_text("\n".join([*lines[:2], lines[2][:40], *lines[3:]]) + "\n")
    with pytest.raises(InputError, match=r"journal\.jsonl.*line 3 is damaged"):
        load_journal(j)
    # a cut last line (a calibration still writing): skipped
    f.write_text("\n".join(lines[:3]) + "\n" + lines[3][:50])
    jr = load_journal(j)
    assert len(jr.points) == 2 and jr.skipped_cut_line
    # a record with the wrong number of parameters
    bad = json.loads(lines[1])
    bad["u"] = bad["u"][:-1]
    f.write_text("\n".join([lines[0], json.dumps(bad)]) + "\n")
    with pytest.raises(InputError, match="line 2 has"):
        load_journal(j)
    # not a calibration journal
    f.write_text(json.dumps({"journal": "bmh-study"}) + "\n")
    with pytest.raises(InputError, match="not a bmh-calibration journal"):
        load_journal(j)
    f.write_text("")
    with pytest.raises(InputError, match="empty"):
        load_journal(j)
    # journals of another case cannot form one ensemble
    a = _write_journal(tmp_path / "a", ts, defs, 1, [(_u0(defs), _rows())])
    b = _write_journal(tmp_path / "b", ts, defs, 2, [(_u0(defs), _rows())], model="bmh50m")
    with pytest.raises(InputError, match="differ in model"):
        load_journals([a, b])


# ----------------------------------------------------------------------------- selection
def _two_seed_journals(tmp_path, ts, defs):
    """Seed 1: passing points of objective 1, 2, 3, a point failing TS1 (objective 0.5);
    seed 2: passing 1.5, 5 and the start point (also in seed 1) -- all costs hand-set."""
    rng = np.random.default_rng(11)
    u0 = _u0(defs)

    def u():
        return rng.uniform(0.05, 0.95, len(defs))

    def rows(obj, fail=()):
        return _rows((obj / 2, 0.0), (obj / 2,), fail=fail)

    a = _write_journal(tmp_path / "s1", ts, defs, 1, [(u0, rows(9.0, fail=("head extension",))),
                                                      (u(), rows(2.0)), (u(), rows(1.0)), (u(), rows(3.0)),
                                                      (u(), rows(0.5, fail=("TS1",))), (u(), [], "failed")])
    b = _write_journal(tmp_path / "s2", ts, defs, 2, [(u0, rows(9.0, fail=("head extension",))),
                                                      (u(), rows(5.0)), (u(), rows(1.5))])
    return a, b


def test_selection_round_robin_over_seeds_and_allowed_misses(tmp_path, case):
    ts, defs = case
    a, b = _two_seed_journals(tmp_path, ts, defs)
    pts = unique_points(load_journals([a, b]))
    assert len(pts) == 7  # 9 points, the failed one out, the start point once
    # the seeds take turns: 1 (seed 1), 1.5 (seed 2), 2 (seed 1), then seed 2's 5 before seed 1's 3
    assert [p.objective for p in select_members(pts, n_max=3)] == [1.0, 1.5, 2.0]
    m4 = select_members(pts, n_max=4)
    assert [(p.objective, p.seed) for p in m4] == [(1.0, 1), (1.5, 2), (2.0, 1), (5.0, 2)]
    assert [p.objective for p in select_members(pts)] == [1.0, 1.5, 2.0, 3.0, 5.0]
    # an allowed miss admits the 0.5 point (fails TS1) -- it leads seed 1 now
    m = select_members(pts, n_max=2, allowed_misses=["TS1"])
    assert [p.objective for p in m] == [0.5, 1.5]
    assert not meets_targets(pts[0]) and meets_targets(pts[0], ["head extension"])
    with pytest.raises(InputError, match=r"allowed miss 'TS 1'.*did you mean 'TS1'"):
        select_members(pts, allowed_misses=["TS 1"])
    with pytest.raises(InputError, match="n_max"):
        select_members(pts, n_max=0)


def test_parameter_spread_and_bound_flags(tmp_path, case):
    ts, defs = case
    n = len(defs)
    ua = np.full(n, 0.5)
    ub = np.full(n, 0.5)
    uc = np.full(n, 0.5)
    ua[0], ub[0], uc[0] = 0.2, 0.6, 0.4     # spread 0.4 of the bounds
    ua[1], ub[1], uc[1] = 0.005, 0.5, 0.5   # one member at the lower bound (within 1 %)
    ua[2], ub[2], uc[2] = 0.5, 0.995, 0.98  # one at the upper bound; 0.98 is not
    j = _write_journal(tmp_path / "c", ts, defs, 3, [(ua, _rows()), (ub, _rows()), (uc, _rows())])
    pts = load_journal(j).points
    sp = parameter_spread(defs, pts)
    assert sp[0]["spread_of_bounds"] == pytest.approx(0.4)
    d0 = defs[0]
    assert sp[0]["min"] == pytest.approx(d0.value(0.2)) and sp[0]["max"] == pytest.approx(d0.value(0.6))
    assert sp[0]["median"] == pytest.approx(d0.value(0.4))
    assert not sp[0]["at_bound"]
    assert sp[1]["at_lower_bound"] == [pts[0].label] and not sp[1]["at_upper_bound"]
    assert sp[2]["at_upper_bound"] == [pts[1].label] and not sp[2]["at_lower_bound"]
    assert sp[3]["spread_of_bounds"] == 0.0


# ----------------------------------------------------------------------------- propagation
def test_propagation_brackets_members_and_reproduces_simulate(tmp_path, case):
    from bmh.run import simulate

    ts, defs = case
    u0 = _u0(defs)
    u1 = u0.copy()
    names = [d.paths[0] for d in defs]
    u1[names.index("neck_defaults.stiffness")] = 0.9  # a stiffer neck: other criteria
    u1[names.index("joints.t3.end_stiffness")] = 0.1
    j = _write_journal(tmp_path / "c", ts, defs, 5, [(u0, _rows()), (u1, _rows((0.3, 0.3)))])
    scale = 16 / 9.3
    res = build_ensemble([j], pulse_scale=scale)
    assert len(res.members) == 2
    prop = res.propagation
    assert [c["pulse_scale"] for c in prop["cases"]] == [1.0, scale]
    for c in prop["cases"]:
        assert not c["errors"]
        for k, r in c["ranges"].items():
            vals = [v[k] for v in c["values"]]
            assert all(v is not None for v in vals), k
            assert r["min"] <= r["median"] <= r["max"] and r["n"] == 2
            assert r["min"] == min(vals) and r["max"] == max(vals)
    # the members differ (the overrides reach the runs)
    v = prop["cases"][0]["values"]
    assert v[0]["NIC"] != v[1]["NIC"]
    # the start-point member is the first-estimate model: the NIC of bmh.run.simulate
    start = [i for i, p in enumerate(res.members) if np.allclose(p.u, u0)][0]
    for c in prop["cases"]:
        ref = simulate(ts.model, ts.environment, pulse_scale=c["pulse_scale"]).summary["criteria"]["NIC"]["value"]
        assert c["values"][start]["NIC"] == pytest.approx(ref, rel=1e-9)
    # units from the summary schema
    assert prop["criteria"]["NIC"]["unit"] == "m^2/s^2" and prop["criteria"]["head_retraction"]["unit"] == "m"
    # the members file carries the overrides exactly: the same criteria without the journals
    mf = write_members(res, tmp_path / "members.json")
    doc = load_members(mf)
    assert doc["model"] == ts.model and [m["seed"] for m in doc["members"]] == [5, 5]
    again = propagate_members(mf)
    assert again["cases"][0]["values"] == prop["cases"][0]["values"]


def test_members_file_refusals(tmp_path, case):
    ts, defs = case
    j = _write_journal(tmp_path / "c", ts, defs, 5, [(_u0(defs), _rows())])
    res = build_ensemble([j], propagation=False)
    assert res.propagation is None
    other = tmp_path / "notes.json"
    other.write_text('{"mine": 1}')
    with pytest.raises(InputError, match="not a members file bmh wrote"):
        write_members(res, other)
    assert other.read_text() == '{"mine": 1}'
    p = write_members(res, tmp_path / "m.json")
    write_members(res, p)  # its own file: replaced
    with pytest.raises(InputError, match="not a bmh-ensemble-members"):
        load_members(other)
    bad = json.loads(p.read_text())
    bad["members"][0]["overrides"]["joints.t3.damping_a"] = "x"
    with pytest.raises(InputError, match="member 1"):
        load_members(bad)
    with pytest.raises(InputError, match="no members"):
        propagate([], ts.model, ts.environment)


# ----------------------------------------------------------------------------- files, command
def test_write_ensemble_files_and_folder_rule(tmp_path, case):
    ts, defs = case
    a, b = _two_seed_journals(tmp_path, ts, defs)
    res = build_ensemble([a, b], n_max=3, propagation=False)
    out = tmp_path / "out"
    files = write_ensemble(res, out)
    assert sorted(files) == ["ensemble.json", "ensemble.md", "members.json", "pareto.png"]
    doc = json.loads((out / "ensemble.json").read_text())
    assert [m["objective"] for m in doc["members"]] == [1.0, 1.5, 2.0]
    assert doc["best"]["objective"] == 1.0 and doc["meeting_targets"] == 5
    assert doc["distinct_points"] == 7 and doc["failed"] == 1
    # the front in (paper, physiology): hand-set costs put every point on the diagonal
    # (paper = physiology = objective / 2), so only the lowest objective is non-dominated
    assert [p["objective"] for p in doc["pareto_front"]] == [0.5]
    md = (out / "ensemble.md").read_text()
    assert "## Pareto front" in md and "## Members" in md and "## Parameter spread" in md
    assert (out / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a folder with a file bmh did not write is refused, nothing written
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "mine.txt").write_text("x")
    with pytest.raises(InputError, match="bmh did not"):
        write_ensemble(res, foreign)
    assert sorted(f.name for f in foreign.iterdir()) == ["mine.txt"]


def test_cli_ensemble(tmp_path, case, capsys):
    from bmh.cli.main import main

    ts, defs = case
    a, b = _two_seed_journals(tmp_path, ts, defs)
    out = tmp_path / "ens"
    rc = main(["ensemble", str(a), str(b), "--out", str(out), "--n-max", "2", "--allow-miss", "TS1",
               "--no-propagation"])
    assert rc == 0
    assert "2 members" in capsys.readouterr().out
    doc = json.loads((out / "ensemble.json").read_text())
    assert [m["objective"] for m in doc["members"]] == [0.5, 1.5]
    assert doc["selection"]["allowed_misses"] == ["TS1"]
    members = json.loads((out / "members.json").read_text())
    assert [m["seed"] for m in members["members"]] == [1, 2]
    # a typo in --allow-miss: one line, exit 1, the folder unchanged
    before = (out / "ensemble.json").read_bytes()
    assert main(["ensemble", str(a), "--out", str(out), "--allow-miss", "TS9", "--no-propagation"]) == 1
    assert "allowed miss 'TS9'" in capsys.readouterr().err
    assert (out / "ensemble.json").read_bytes() == before
    # a foreign folder is refused before anything runs
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "x.txt").write_text("x")
    assert main(["ensemble", str(a), "--out", str(foreign), "--no-propagation"]) == 1
    assert "--overwrite" in capsys.readouterr().err


def test_no_member_meets_the_targets(tmp_path, case):
    ts, defs = case
    j = _write_journal(tmp_path / "c", ts, defs, 8, [(_u0(defs), _rows(fail=("TS1",))),
                                                     (np.full(len(defs), 0.3), _rows(fail=("TS1", "head extension")))])
    res = build_ensemble([j])  # nothing to propagate: no runs
    assert res.members == [] and res.best is None and res.propagation is None
    assert res.miss_counts == {"TS1": 2, "head extension": 1}
    files = write_ensemble(res, tmp_path / "out")
    assert "members.json" in files
    assert "No evaluated point meets the targets" in (tmp_path / "out" / "ensemble.md").read_text()
    with pytest.raises(InputError, match="no members"):
        propagate_members(tmp_path / "out" / "members.json")
