"""bmh study: fast path = simulate, bad input, determinism, failures, designs, journal, lock."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pandas as pd
import pytest

from bmh.case import Case, CaseSpec
from bmh.errors import InputError, ModelDefinitionError
from bmh.run import simulate
from bmh.study import make_executor
from bmh.study.journal import LOCK_NAME, Journal
from bmh.study.study import load_study, run_study
from bmh.summary_paths import lookup

KEEP = ["torso_max_rotation_deg.TS1", "peaks.head_rel_t1_rot_deg.max", "events.max_head_retraction_s",
        "peaks.t1_x_m.min", "ramping.t1_rise_m"]


def study_dict(**design) -> dict:
    return {
        "study": {"name": "t", "seed": 5},
        "base": {"model": "bmh50m", "environment": "jari"},
        "factors": [
            {"path": "joints.t3.damping_a", "range": [1.0, 4.0], "unit": "N*m*s/rad"},
            {"path": "contact_laws.torso.friction", "range": [0.3, 0.6], "unit": "1"},
            {"path": "posture.l3_l4", "levels": [0.0, 2.0, 4.0], "unit": "deg"},
        ],
        "design": design or {"method": "lhs", "runs": 6},
        "responses": {"keep": KEEP[:3]},
        "report": {"best": 0},
    }


# ---------------------------------------------------------------- fast path
VARIANTS = [
    {},
    {"joints.t3.stiffness": 400.0, "contact_laws.torso.friction": 0.5, "posture.l3_l4": -2.0,
     "seat.planes.seat_back.normal_angle": 22.0, "joints.l3_l4.damping_t1": 90.0},
    {"bodies.head.mass": 4.8, "joints.t3.stiffness": 400.0},  # a body mass: re-parsed
    {"neck_defaults.stiffness": 60.0, "neck_defaults.damping_t1": 70.0},  # every neck joint using it
    {"pulse.peak_time_fraction": 0.35, "contact_laws.torso.friction": 0.5},  # the pulse table only
    {"pulse.delta_v": 12.0, "seat.planes.seat_back.point": [-265.0, -206.3]},  # pulse + geometry: re-built
]


@pytest.mark.parametrize("overrides", VARIANTS)
def test_fast_path_equals_simulate(overrides):
    """Cold start: bit-identical to bmh.run.simulate; warm start: within 1e-12 (relative)."""
    ref = simulate("bmh50m", "jari", overrides=overrides, criteria=False).summary
    cold = Case(CaseSpec("bmh50m", "jari", responses=tuple(KEEP), warm_start=False)).simulate(overrides, full=True)
    warm = Case(CaseSpec("bmh50m", "jari", responses=tuple(KEEP), warm_start=True)).simulate(overrides)
    for q in KEEP:
        assert cold["responses"][q] == lookup(ref, q), q
        assert warm["responses"][q] == pytest.approx(lookup(ref, q), rel=1e-12, abs=1e-12), q
    # the whole summary (every peak of every channel, the pulse), not only the kept values
    for ch, pk in ref["peaks"].items():
        assert cold["summary"]["peaks"][ch] == pk, ch
    assert cold["summary"]["pulse"] == ref["pulse"]


def test_fast_path_equals_simulate_on_the_generic_seat_at_rear_mid():
    """Seat bodies, foams and a head restraint placed at equilibrium: array-path and
    re-parsed factors, warm start, against simulate."""
    from bmh.study.study import _builtin_pulse

    pulse = _builtin_pulse("euroncap-mid")
    keep = ("criteria.NIC", "criteria.T_HRC", "peaks.head_rel_t1_rot_deg.max", "seat.back_angle_deg")
    over = {"head_restraint.backset": 35.0, "seat.bodies.seat_back.stiffness": 80.0, "joints.t3.damping_a": 3.0}
    ref = simulate("bmh50m", "generic_seat", pulse=pulse, overrides=over, criteria=True).summary
    fc = Case(CaseSpec("bmh50m", "generic_seat", pulse=pulse, responses=keep))
    got = fc.simulate(over)["responses"]
    for q in keep:
        assert got[q] == pytest.approx(lookup(ref, q), rel=1e-9, abs=1e-9), q
    cold = Case(CaseSpec("bmh50m", "generic_seat", pulse=pulse, responses=keep, warm_start=False))
    assert cold.simulate(over)["responses"] == {q: lookup(ref, q) for q in keep}  # bit-identical


def test_fast_path_pulse_scale_and_fixed_overrides():
    spec = CaseSpec("bmh50m", "jari", pulse_scale=1.3, overrides=(("joints.t5.damping_a", 5.0),),
                    responses=tuple(KEEP), warm_start=False)
    got = Case(spec).simulate({"pulse_scale": 1.1, "joints.t3.damping_a": 2.0})["responses"]
    ref = simulate("bmh50m", "jari", pulse_scale=1.1, criteria=False,
                   overrides={"joints.t5.damping_a": 5.0, "joints.t3.damping_a": 2.0}).summary
    assert got == {q: lookup(ref, q) for q in KEEP}


def test_fast_path_computes_only_the_kept_criteria_and_equals_simulate():
    keep = ("criteria.NIC", "criteria.Nkm", "criteria.upper_neck_fx.value", "torso_max_rotation_deg.TS1")
    over = {"joints.t3.damping_a": 2.0}
    ref = simulate("bmh50m", "jari", overrides=over, criteria=True).summary
    fc = Case(CaseSpec("bmh50m", "jari", responses=keep, warm_start=False))
    assert fc.criteria == ["NIC", "Nkm", "upper_neck_fx"]
    got = fc.simulate(over)["responses"]
    assert got == {q: lookup(ref, q) for q in keep}
    assert all(v is not None for v in got.values())
    from bmh.criteria import criteria_summary
    from bmh.run import simulate as sim

    ds = sim("bmh50m", "jari", criteria=False).responses
    part = criteria_summary(ds, strict=False, only=["NIC"])
    assert set(part) == {"NIC", "T_HRC", "LNL"}
    assert part["NIC"] == criteria_summary(ds, strict=False)["NIC"]


def test_fast_path_refuses_what_the_loader_refuses():
    fc = Case(CaseSpec("bmh50m", "jari", responses=tuple(KEEP)))
    with pytest.raises(ModelDefinitionError, match="outside its bounds") as e1:
        fc.core_model({"joints.t3.damping_a": 100.0})
    # the same message as the loader's
    with pytest.raises(ModelDefinitionError) as e2:
        simulate("bmh50m", "jari", overrides={"joints.t3.damping_a": 100.0})
    assert str(e1.value) == str(e2.value)
    # the plausibility checks of simulate: an implausible head mass is refused the same way
    with pytest.raises(InputError) as e3:
        fc.core_model({"bodies.head.mass": 100.0})
    with pytest.raises(InputError) as e4:
        simulate("bmh50m", "jari", overrides={"bodies.head.mass": 100.0})
    assert str(e3.value) == str(e4.value) and "head" in str(e3.value)
    with pytest.raises(ModelDefinitionError, match=r"t1 <= t2 <= t3 <= t4"):
        fc.core_model({"joints.t3.damping_t3": 100.0})  # below t2 = 110 ms


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("change, message", [
    (lambda d: d["factors"][0].update(path="joints.t3.stiffnes"),
     r"factors\[0\] \(joints\.t3\.stiffnes\): no such parameter in the model 'bmh50m'"),
    (lambda d: d["factors"][0].update(range=[0.1, 10.0]),
     r"factors\[0\] \(joints\.t3\.damping_a\): range \[0\.1, 10\.0\] N\*m\*s/rad is outside the parameter's bounds \[0\.5, 5\.0\]"),
    (lambda d: d["factors"][2].update(unit="mm"),
     r"factors\[2\] \(posture\.l3_l4\)\.unit: 'mm', expected a unit of the parameter's dimension: \['deg', 'rad'\]"),
    (lambda d: d["responses"].update(keep=["peaks.head_rel_t1_rot_deg.maxx"]),
     r"responses\.keep: 'peaks\.head_rel_t1_rot_deg\.maxx' is not a value of the run summary"),
    (lambda d: d["design"].update(runs=0), r"design\.runs: 0, the study has no runs"),
    (lambda d: d["factors"][2].update(levels=[]), r"factors\[2\] \(posture\.l3_l4\)\.levels: \[\], expected a non-empty list"),
    (lambda d: d["design"].update(method="latin"), r"design\.method: 'latin', expected one of"),
    (lambda d: d["base"].update(pulse="euroncap-middle"), r"base\.pulse: 'euroncap-middle', expected a CSV file or a built-in pulse"),
])
def test_bad_study_is_one_clear_error_before_any_run(tmp_path, change, message):
    d = study_dict()
    change(d)
    with pytest.raises(InputError, match=message):
        run_study(d, tmp_path / "out")
    assert not (tmp_path / "out" / "journal.jsonl").exists()


def test_cli_bad_input_and_unreachable_scheduler(tmp_path, capsys, monkeypatch):
    from bmh.cli.main import main
    from bmh.study import executor

    monkeypatch.setattr(executor, "DASK_CONNECT_TIMEOUT_S", 1.0)
    f = tmp_path / "s.toml"
    f.write_text('[base]\nmodel = "bmh50m"\n[[factors]]\npath = "joints.nope.stiffness"\nrange = [1, 2]\nunit = "N*m/rad"\n'
                 '[design]\nmethod = "lhs"\nruns = 3\n[responses]\nkeep = ["torso_max_rotation_deg.TS1"]\n')
    assert main(["study", str(f), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "factors[0] (joints.nope.stiffness): no such parameter" in err[0], err
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    f.write_text(f.read_text().replace("joints.nope", "joints.t3"))
    assert main(["study", str(f), "--out", str(tmp_path / "o"), "--scheduler", f"tcp://127.0.0.1:{port}"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"bmh: error: cannot reach the Dask scheduler at tcp://127.0.0.1:{port}: "), err
    assert not (tmp_path / "o").exists()


def test_output_folder_with_user_files_is_refused(tmp_path):
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"holds 1 file bmh did not write \(notes\.txt\).*--overwrite"):
        run_study(study_dict(), tmp_path / "o")
    assert [p.name for p in (tmp_path / "o").iterdir()] == ["notes.txt"]
    # with overwrite the study is written beside it
    run_study(study_dict(), tmp_path / "o", overwrite=True, report=False)
    assert (tmp_path / "o" / "notes.txt").read_text() == "mine" and (tmp_path / "o" / "runs.csv").exists()


# ---------------------------------------------------------------- running
def test_table_independent_of_executor_and_outputs(tmp_path):
    serial = run_study(study_dict(), tmp_path / "a", report=False)
    with make_executor("process", 2) as ex:
        pool = run_study(study_dict(), tmp_path / "b", executor=ex, report=False)
    pd.testing.assert_frame_equal(serial, pool, check_exact=True)
    assert list(serial.columns) == ["run", "joints.t3.damping_a", "contact_laws.torso.friction", "posture.l3_l4",
                                    *KEEP[:3], "status", "error"]
    assert (serial["status"] == "ok").all() and len(serial) == 6
    # levels factor takes only its levels; range factors stay in range
    assert set(serial["posture.l3_l4"]) <= {0.0, 2.0, 4.0}
    assert serial["joints.t3.damping_a"].between(1.0, 4.0).all()
    # each row is the run simulate() gives for its factor values (fast path with warm start)
    row = serial.iloc[2]
    ref = simulate("bmh50m", "jari", criteria=False, overrides={
        "joints.t3.damping_a": row["joints.t3.damping_a"], "contact_laws.torso.friction": row["contact_laws.torso.friction"],
        "posture.l3_l4": row["posture.l3_l4"]}).summary
    for q in KEEP[:3]:
        assert row[q] == pytest.approx(lookup(ref, q), rel=1e-12)
    pq = pd.read_parquet(tmp_path / "a" / "runs.parquet")
    pd.testing.assert_frame_equal(pq, serial, check_exact=True)
    csv = pd.read_csv(tmp_path / "a" / "runs.csv", keep_default_na=False)
    assert csv["run"].tolist() == list(range(6))
    units = (tmp_path / "a" / "runs_units.csv").read_text().splitlines()[1].split(",")
    assert units[1:4] == ["N*m*s/rad", "1", "deg"] and units[4] == "deg" and units[6] == "s"
    assert (tmp_path / "a" / "study.toml").exists()


def test_failing_variant_is_recorded_and_the_study_goes_on(tmp_path):
    d = study_dict()
    # each level is valid on its own with the shipped T3 times (t1 95.2, t2 161.2, t3 180,
    # t4 220 ms); the 3 combinations with t2 > t3 (168/165, 175/165, 175/170) are refused by
    # the loader's rule t1 <= t2 <= t3 <= t4
    d["factors"][:2] = [{"path": "joints.t3.damping_t2", "levels": [110.0, 168.0, 175.0], "unit": "ms"},
                        {"path": "joints.t3.damping_t3", "levels": [165.0, 170.0, 200.0], "unit": "ms"}]
    d["design"] = {"method": "full_factorial"}
    df = run_study(d, tmp_path / "o", report=False)
    assert len(df) == 3 * 3 * 3
    bad = df["joints.t3.damping_t2"] > df["joints.t3.damping_t3"]
    assert bad.sum() == 3 * 3
    assert (df[bad]["status"] == "failed").all() and (df[~bad]["status"] == "ok").all()
    assert df[bad]["error"].str.contains("expected t1 <= t2 <= t3 <= t4").all()
    assert df[bad][KEEP[0]].isna().all() and df[~bad][KEEP[0]].notna().all()


def test_full_factorial_morris_saltelli_cmaes_and_report(tmp_path):
    d = study_dict(method="morris", trajectories=2, num_levels=4)
    d["report"] = {"best": 1}
    df = run_study(d, tmp_path / "m")
    assert len(df) == 2 * (3 + 1)
    page = (tmp_path / "m" / "report.html").read_text()
    assert "Sensitivity indices (Morris, SALib)" in page and "mu* [deg]" in page  # TS1 in deg
    assert "data:image/png;base64," in page
    best = df.sort_values(KEEP[0]).iloc[0]
    assert (tmp_path / "m" / "best" / f"{int(best['run']):06d}" / "summary.json").exists()
    s = json.loads((tmp_path / "m" / "best" / f"{int(best['run']):06d}" / "summary.json").read_text())
    assert s["torso_max_rotation_deg"]["TS1"] == pytest.approx(best[KEEP[0]], rel=1e-6)  # summary.json: 7 digits

    d = study_dict(method="cmaes", objective=KEEP[1], max_evaluations=8, popsize=4,
                   constraints=[f"{KEEP[0]} <= 30"])
    d["factors"] = d["factors"][:2]
    df = run_study(d)
    assert len(df) == 8 and list(df["run"]) == list(range(8))


def test_builtin_protocol_pulse_as_base_pulse():
    d = study_dict()
    d["base"]["pulse"] = "euroncap-mid"
    spec = load_study(d)
    assert spec.case.pulse.endswith("euroncap_mid.csv")


def test_saltelli_and_halton_sizes():
    from bmh.study.study import design_points, n_runs

    d = study_dict(method="saltelli", base_samples=4)
    spec = load_study(d)
    assert n_runs(spec) == 4 * (3 + 2) == len(design_points(spec))
    d = study_dict(method="halton", runs=7)
    assert len(design_points(load_study(d))) == 7


# ---------------------------------------------------------------- journal and lock
def test_journal_repairs_a_cut_last_line_and_refuses_another_header(tmp_path):
    p = tmp_path / "j.jsonl"
    with Journal(p, {"a": 1}, kind="bmh-study") as j:
        j.append([{"run": 0}, {"run": 1}])
    p.write_bytes(p.read_bytes() + b'{"run": 2, "resp')  # killed while writing
    with Journal(p, {"a": 1}, kind="bmh-study") as j:
        assert [r["run"] for r in j.records] == [0, 1] and j.repaired == len(b'{"run": 2, "resp')
        j.append([{"run": 2}])
    lines = p.read_text().splitlines()
    assert [json.loads(x).get("run") for x in lines[1:]] == [0, 1, 2]
    with pytest.raises(InputError, match=r"written for another study \(differs in: a\)"):
        Journal(p, {"a": 2}, kind="bmh-study").open()
    assert len(p.read_text().splitlines()) == 4  # untouched


def test_second_writer_is_refused_and_a_stale_lock_is_taken_over(tmp_path):
    p = tmp_path / "j.jsonl"
    first = Journal(p, {"a": 1}, kind="bmh-study", what="bmh study").open()
    try:
        with pytest.raises(InputError, match=rf"is in use by bmh study \(pid {os.getpid()} on {socket.gethostname()}"):
            Journal(p, {"a": 1}, kind="bmh-study").open()
    finally:
        first.close()
    assert not (tmp_path / LOCK_NAME).exists()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": pid, "host": socket.gethostname(), "started": "x"}))
    msgs = []
    with Journal(p, {"a": 1}, kind="bmh-study", notify=msgs.append):
        pass
    assert len(msgs) == 1 and f"left by process {pid}" in msgs[0] and "no longer running" in msgs[0]


def _numeric_leaves(d, prefix=""):
    """Every numeric leaf of a nested summary as {dotted path: value}."""
    out = {}
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in items:
        p = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, (dict, list)):
            out.update(_numeric_leaves(v, p))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[p] = v
    return out


@pytest.mark.parametrize("env,over", [
    ("jari", {"joints.t3.damping_a": 2.0, "contact_laws.torso.friction": 0.5}),
    ("generic_seat", {"head_restraint.backset": 35.0, "seat.bodies.seat_back.stiffness": 80.0}),
])
def test_study_path_summary_equals_the_full_result_in_every_numeric_leaf(env, over):
    """The study path post-processes the landmark nodes only; every number of its summary
    (all criteria included) must equal the full pipeline's (every node, drawings) exactly."""
    from bmh.study.study import _builtin_pulse

    pulse = _builtin_pulse("euroncap-mid") if env == "generic_seat" else None
    case = Case(CaseSpec("bmh50m", env, pulse=pulse, responses=("criteria.NIC",), warm_start=False))
    full = _numeric_leaves(case.result(over).summary)
    study = _numeric_leaves(case.simulate(over, full=True)["summary"])
    assert set(study) == set(full)
    assert len(full) > 100  # the comparison covers the whole summary, not a stub
    diff = {p: (study[p], full[p]) for p in full if not (study[p] == full[p] or (study[p] != study[p] and full[p] != full[p]))}
    assert diff == {}


def test_compute_responses_node_selection_keeps_the_landmarks_with_the_same_numbers():
    from bmh.responses import compute_responses

    case = Case(CaseSpec("bmh50m", "jari", responses=("criteria.NIC",), warm_start=False))
    res = case.result({})
    all_nodes = [str(n) for n in res.responses["node"].values]
    extra = all_nodes[0]
    sub = compute_responses(res.raw, drawing=False, nodes=[extra])
    kept = [str(n) for n in sub["node"].values]
    assert extra in kept and "head_cg" in kept and len(kept) < len(all_nodes)
    for n in kept:
        assert (sub["node_x_m"].sel(node=n).values == res.responses["node_x_m"].sel(node=n).values).all(), n
        assert (sub["node_z_m"].sel(node=n).values == res.responses["node_z_m"].sel(node=n).values).all(), n
    with pytest.raises(InputError, match=r"'nowhere'.*not stick nodes"):
        compute_responses(res.raw, drawing=False, nodes=["nowhere"])
    with pytest.raises(InputError, match="drawing=True"):
        compute_responses(res.raw, drawing=True, nodes=[extra])
