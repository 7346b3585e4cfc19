"""Protocol runs end to end (CLI and Python), score.json content, bad input, and the report
rendered by a real headless Chromium."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from bmh.cli.main import main
from bmh.errors import InputError
from bmh.protocols import euroncap_whiplash as ew
from bmh.protocols import list_protocols, run_protocol
from bmh.protocols import report as report_mod
from bmh.protocols.pulses import load_pulse
from bmh.protocols.scoring import _geometry, effective_height_mm
from bmh.signal import cfc_filter


@pytest.fixture(scope="module")
def euroncap_run(tmp_path_factory):
    """`bmh protocol euroncap-whiplash --env jari --out DIR` (rigid seat, no head restraint)."""
    out = tmp_path_factory.mktemp("proto") / "enc"
    assert main(["protocol", "euroncap-whiplash", "--env", "jari", "--out", str(out)]) == 0
    return out


def test_protocol_list(capsys):
    assert main(["protocol", "list"]) == 0
    out = capsys.readouterr().out
    for p in list_protocols():
        assert p.name in out
    assert {"euroncap-whiplash", "iihs-iiwpg", "fmvss202a"} <= {p.name for p in list_protocols()}


def test_run_writes_score_report_and_one_run_dir_per_pulse(euroncap_run):
    out = euroncap_run
    assert sorted(p.name for p in out.iterdir()) == [".bmh-run.json", "high", "mid", "report.html",
                                                     "score.json"]
    for key in ("mid", "high"):
        for f in ("summary.json", "responses.csv", "responses.nc", "parameters.csv", "motion.png"):
            assert (out / key / f).is_file()
    s = json.loads((out / "score.json").read_text())
    assert s["protocol"] == "euroncap-whiplash"
    assert "not a BioRID II" in s["occupant"]["note"]
    for key in ("mid", "high"):
        p = s["pulses"][key]
        assert {"points", "max_points", "capped", "capped_by", "criteria"} <= set(p)
        for name in p["criteria"]:
            c = p["criteria"][name]
            assert {"value", "unit", "colour", "score_pct", "capped", "hpl", "lpl",
                    "capping_limit", "source", "definition"} <= set(c)
        # each pulse used its own built-in pulse
        want = load_pulse(p["pulse"]["name"]).delta_v_m_s * 3.6
        assert p["pulse"]["sled"]["delta_v_kmh"] == pytest.approx(want, abs=0.05)
    assert s["pulses"]["high"]["pulse"]["sled"]["delta_v_kmh"] == pytest.approx(24.0, abs=0.05)
    assert "total" in s and "geometry" in s


def test_no_head_restraint_runs_and_says_so(euroncap_run):
    s = json.loads((euroncap_run / "score.json").read_text())
    for key in ("mid", "high"):
        p = s["pulses"][key]
        assert p["no_head_restraint_contact"] is True
        assert p["head_restraint_contact"]["message"] == "no head-restraint contact"
        thrc = p["criteria"]["t_hrc_start"]
        assert thrc["value"] is None and thrc["value_si"] is None  # null, not zero
        assert "no head-restraint contact" in thrc["note"]
    geo = s["geometry"]
    assert geo["assessed"] is False and geo["points"] is None  # not assessed, not zero
    assert "static front-seat geometry (2 x 0.5 points)" in s["total"]["not_assessed"]
    html = (euroncap_run / "report.html").read_text()
    assert "No head-restraint contact" in html


def test_end_stops_reached_are_named_from_the_run_itself(euroncap_run):
    """score.json lists, per pulse, each joint that passes its range of motion and when it
    first does; recomputed here from the run's own joint deflections and ROM limits (the
    JARI arms swing rearward to the shoulder's end stop at 16 and 24 km/h)."""
    s = json.loads((euroncap_run / "score.json").read_text())
    html = (euroncap_run / "report.html").read_text()
    for key in ("mid", "high"):
        listed = s["pulses"][key]["end_stops_reached"]
        ds = xr.open_dataset(euroncap_run / key / "responses.nc", engine="h5netcdf")
        t, d = ds["time_s"].values, ds["joint_deflection_deg"].values
        lo, hi = ds["joint_rom_lower_deg"].values, ds["joint_rom_upper_deg"].values
        want = []
        for k, joint in enumerate(ds["joint"].values):
            out = [i for i in range(t.size) if d[i, k] > hi[k] or d[i, k] < lo[k]]
            if out:
                want.append((float(t[out[0]]), str(joint)))
        ds.close()
        assert [(e["t_s"], e["joint"]) for e in listed] == sorted(want)
        assert "shoulder" in [e["joint"] for e in listed]
        first = listed[0]
        assert f'{first["joint"]} {first["t_s"] * 1e3:.1f} ms' in html


def test_scores_follow_from_the_values_in_score_json(euroncap_run):
    """Rescore the reported SI values with score_pulse and recompute one criterion from the
    run's own responses: score.json is consistent with both."""
    s = json.loads((euroncap_run / "score.json").read_text())
    for key in ("mid", "high"):
        p = s["pulses"][key]
        vals = {k: (c["value_si"] if c["value_si"] is not None else
                    (math.inf if k == "t_hrc_start" else None)) for k, c in p["criteria"].items()}
        again = ew.score_pulse(key, vals)
        assert again.points == p["points"] and again.capped == p["capped"]
        ds = xr.open_dataset(euroncap_run / key / "responses.nc", engine="h5netcdf")
        t = ds["time_s"].values
        fz = cfc_filter(ds["upper_neck_fz_n"].values, 1 / (t[1] - t[0]), 1000)
        assert p["criteria"]["upper_neck_fz"]["value_si"] == pytest.approx(max(fz.max(), 0.0))
        ds.close()
    # the rigid JARI seat without head restraint at 16/24 km/h: the neck loads reach capping
    assert s["pulses"]["mid"]["capped"] and s["pulses"]["mid"]["points"] == 0.0


def test_geometry_from_the_seat_summary():
    # H-point at the origin, torso line 25 deg from vertical; a head-restraint top 830 mm up
    # that line: (x, z) = (-830 sin 25, -830 cos 25) (z down) -> effective height 830 mm
    a = math.radians(25.0)
    seat = {"head_restraint": True, "backset_mm": 30.0, "back_angle_deg": 25.0,
            "h_point_xz_mm": [0.0, 0.0],
            "head_restraint_top_xz_mm": [-830 * math.sin(a), -830 * math.cos(a)]}
    assert effective_height_mm(seat) == pytest.approx(830.0)
    # moving the top along the face direction (perpendicular to the torso line) keeps it
    moved = dict(seat, head_restraint_top_xz_mm=[-830 * math.sin(a) + 50 * math.cos(a),
                                                 -830 * math.cos(a) - 50 * math.sin(a)])
    assert effective_height_mm(moved) == pytest.approx(830.0)
    g = _geometry({"seat": seat})
    assert g["assessed"] and g["points"] == 1.0 and g["max_points"] == 1.0
    g = _geometry({"seat": dict(seat, backset_mm=100.0)})
    assert g["points"] == 0.0  # backset over the 45 mm and 70 mm pass/fail limits
    assert not _geometry({})["assessed"]
    assert "no head restraint" in _geometry({"seat": {"head_restraint": False}})["reason"]


def test_unknown_protocol_writes_nothing(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["protocol", "euroncap-low", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "euroncap-low" in err[0] and "euroncap-whiplash" in err[0]
    assert not out.exists()
    with pytest.raises(InputError, match="unknown"):
        run_protocol("nope", out_dir=out)
    assert not out.exists()


def test_a_pulse_failing_its_corridor_leaves_the_old_results(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    b = load_pulse("euroncap-mid")
    bad = tmp_path / "sled.csv"
    np.savetxt(bad, np.column_stack([b.time_s, 0.8 * b.accel_m_s2]), delimiter=",",
               header="time_s,accel_x_m_s2", comments="")
    with pytest.raises(InputError, match="delta_v"):
        run_protocol("euroncap-whiplash", out_dir=out, pulses={"mid": bad})
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    with pytest.raises(InputError, match="pulse 'low'"):
        run_protocol("euroncap-whiplash", out_dir=out, pulses={"low": bad})


def test_a_folder_with_other_files_is_refused_unless_overwrite(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"notes\.txt"):
        run_protocol("fmvss202a", out_dir=out, report=False)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    r = run_protocol("fmvss202a", out_dir=out, report=False, overwrite=True)
    assert (out / "notes.txt").read_text() == "mine" and (out / "score.json").is_file()
    assert any("notes.txt" in n for n in r.output_notes)


def test_iiwpg_and_fmvss_report_values_and_mark_unverified(tmp_path):
    r = run_protocol("iihs-iiwpg", out_dir=tmp_path / "iihs", report=False)
    c = r.score["pulses"]["iiwpg"]["criteria"]
    for k in ("t1_accel_x", "t_hrc_start", "upper_neck_fx_pos", "upper_neck_fz"):
        assert "UNVERIFIED" in c[k]["threshold_status"] and c[k]["verdict"] is None
    assert c["t1_accel_x"]["unit"] == "g" and c["t1_accel_x"]["value"] > 0
    assert c["t_hrc_start"]["value"] is None
    r = run_protocol("fmvss202a", out_dir=tmp_path / "fm", report=False)
    c = r.score["pulses"]["dynamic"]["criteria"]
    assert c["head_torso_rotation"]["limit"] == 12.0 and c["HIC15"]["limit"] == 500.0
    rot = c["head_torso_rotation"]["value"]
    assert c["head_torso_rotation"]["verdict"] == ("within the limit" if rot <= 12 else "exceeds the limit")
    # HIC15 recomputed from the run's own head accelerations (CFC 1000, resultant of x and z,
    # in g) by the definition, over every pair of samples at most 15 ms apart, with SciPy's
    # cumulative trapezoid instead of bmh's running sum
    from scipy.integrate import cumulative_trapezoid

    ds = r.responses["dynamic"]
    t = ds["time_s"].values
    fs = 1 / (t[1] - t[0])
    a = np.hypot(cfc_filter(ds["head_accel_x_m_s2"].values, fs, 1000),
                 cfc_filter(ds["head_accel_z_m_s2"].values, fs, 1000)) / 9.80665
    cum = cumulative_trapezoid(a, t, initial=0.0)
    best, start = 0.0, None
    for k in range(1, int(round(0.015 * fs)) + 1):
        d = t[k:] - t[:-k]
        h = d * ((cum[k:] - cum[:-k]) / d) ** 2.5
        if h.max() > best:
            best, start = float(h.max()), float(t[int(np.argmax(h))])
    assert best > 0 and c["HIC15"]["value"] == pytest.approx(best, rel=1e-6)
    assert c["HIC15"]["t_s"] == pytest.approx(start, abs=1e-9)
    assert c["HIC15"]["verdict"] == ("within the limit" if best <= 500 else "exceeds the limit")


# ---------------------------------------------------------------------------------------
# the report in a real browser
# ---------------------------------------------------------------------------------------
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run"]


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        p = shutil.which(name)
        if p:
            return p
    return "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None


class _Table(HTMLParser):
    """Rows of the table with id="score-table": [(data-part, [cell texts])]."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[tuple[str, list[str]]] = []
        self._in = False
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table" and a.get("id") == "score-table":
            self._in = True
        elif self._in and tag == "tr":
            self.rows.append((a.get("data-part", ""), []))
        elif self._in and tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "table" and self._in:
            self._in = False
        elif self._in and tag in ("td", "th") and self._cell is not None:
            self.rows[-1][1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def test_report_renders_in_headless_chromium(euroncap_run):
    exe = _chromium()
    if exe is None:
        pytest.skip("needs chromium (.ci/run installs it)")
    report = (euroncap_run / "report.html").resolve()
    with tempfile.TemporaryDirectory(prefix="bmh-chromium-") as profile:
        proc = subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom",
                               report.as_uri()], capture_output=True, text=True, timeout=120,
                              check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    assert "not a BioRID II" in dom
    parser = _Table()
    parser.feed(dom)
    rows = {part: cells for part, cells in parser.rows if part}
    s = json.loads((euroncap_run / "score.json").read_text())
    assert set(rows) == {"mid", "high", "geometry", "total"}
    for key in ("mid", "high"):
        assert float(rows[key][1]) == pytest.approx(s["pulses"][key]["points"], abs=5e-5)
        assert float(rows[key][2]) == s["pulses"][key]["max_points"]
    assert rows["geometry"][1] == "not assessed"
    assert float(rows["total"][1]) == pytest.approx(s["total"]["points"], abs=5e-5)
    # the time-history and stick-figure images are inline and decoded by the browser
    assert dom.count('src="data:image/png;base64,') == 4
    assert Path(report).read_text().count("<img") == 4


@pytest.fixture(scope="module")
def generic_seat_run(tmp_path_factory):
    """`bmh protocol euroncap-whiplash --env generic_seat --out DIR` (the shipped seat with a
    head restraint)."""
    out = tmp_path_factory.mktemp("proto_gs") / "gs"
    assert main(["protocol", "euroncap-whiplash", "--env", "generic_seat", "--out", str(out)]) == 0
    return out


def test_generic_seat_on_the_command_line_scores_with_geometry(generic_seat_run):
    """Both pulses with head-restraint contact, the static geometry assessed for both seats."""
    s = json.loads((generic_seat_run / "score.json").read_text())
    for key in ("mid", "high"):
        assert s["pulses"][key]["head_restraint_contact"]["start_s"] is not None
    geo = s["geometry"]
    assert geo["assessed"] and set(geo["seats"]) == {"driver", "front_passenger"}
    assert 700 < geo["effective_height_mm"] < 900


def test_generic_seat_report_renders_with_geometry(generic_seat_run):
    """The report's score table in Chromium equals score.json, geometry rows included."""
    exe = _chromium()
    if exe is None:
        pytest.skip("needs chromium (.ci/run installs it)")
    out = generic_seat_run
    s = json.loads((out / "score.json").read_text())
    geo = s["geometry"]
    with tempfile.TemporaryDirectory(prefix="bmh-chromium-") as profile:
        proc = subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom",
                               (out / "report.html").resolve().as_uri()],
                              capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    parser = _Table()
    parser.feed(proc.stdout)
    rows = {part: cells for part, cells in parser.rows if part}
    assert set(rows) == {"mid", "high", "geometry-driver", "geometry-front_passenger", "total"}
    for seat in ("driver", "front_passenger"):
        assert float(rows[f"geometry-{seat}"][1]) == pytest.approx(geo["seats"][seat]["points"], abs=5e-5)
    assert float(rows["total"][1]) == pytest.approx(s["total"]["points"], abs=5e-5)
    assert "Head-restraint contact" in proc.stdout


def test_a_registered_protocol_runs_end_to_end(tmp_path, euroncap_run):
    """A protocol is one registered declaration (pulses and hooks): run_protocol measures,
    scores, finishes and reports it through the hooks, with no protocol named anywhere
    else. Its NIC is the Euro NCAP Rear-Mid NIC of the same seat and pulse (the same run)."""
    from bmh.protocols import measures as M
    from bmh.protocols.registry import PROTOCOLS, Protocol, register_protocol

    def measures(ds, summary):
        ms, win = M.euroncap_measures(ds, summary)
        return {"NIC": ms["NIC"]}, win

    def score_pulse(key, ms, win, duration_s):
        return {"criteria": {"NIC": {"value": ms["NIC"].value, "unit": ms["NIC"].unit}}, "points": None}

    def finish(score, first):
        score["total"] = {"worst_nic": max(p["criteria"]["NIC"]["value"] for p in score["pulses"].values())}

    def report_pulse(key, p, ds, win):
        return [f'<p id="test-nic-{key}">NIC {p["criteria"]["NIC"]["value"]:.3f}</p>']

    proto = Protocol("test-nic-only", "NIC only (test)", ("mid",), ("euroncap-mid",), False, "test protocol",
                     measures=measures, score_pulse=score_pulse, finish=finish, report_pulse=report_pulse,
                     notes=("a test protocol",))
    register_protocol(proto)
    try:
        with pytest.raises(ValueError, match="registered already"):
            register_protocol(proto)
        res = run_protocol("test-nic-only", environment="jari", out_dir=tmp_path / "p")
        score = json.loads((tmp_path / "p" / "score.json").read_text())
        enc = json.loads((euroncap_run / "score.json").read_text())
        nic = score["pulses"]["mid"]["criteria"]["NIC"]["value"]
        # the Euro NCAP entry is rounded to the calculator's 2 decimals
        assert nic == pytest.approx(enc["pulses"]["mid"]["criteria"]["NIC"]["value"], abs=0.005)
        assert score["total"] == {"worst_nic": nic} and "a test protocol" in score["estimates"]
        html = (tmp_path / "p" / "report.html").read_text()
        assert f'id="test-nic-mid">NIC {nic:.3f}<' in html and res.protocol == "test-nic-only"
    finally:
        del PROTOCOLS["test-nic-only"]


def test_generic_seat_names_the_peaks_a_limb_stop_sets(generic_seat_run):
    """Issue 20 item 3: a criterion peak within 5 ms of a limb end-stop engagement is flagged in
    score.json and report.html. The shipped generic seat at Rear-High is the known case: the
    lower-neck loads peak 1-3 ms after the elbow and the knee reach their stops (~235-237 ms)."""
    s = json.loads((generic_seat_run / "score.json").read_text())
    arts = s["pulses"]["high"]["end_stop_artefacts"]
    by = {a["criterion"]: a for a in arts}
    for crit in ("lower_neck_fx_abs", "lower_neck_my_ext"):  # the capping peaks of the issue
        assert crit in by and by[crit]["joint"] in ("elbow", "knee") and 0.0 <= by[crit]["dt_ms"] <= 5.0, arts
    summ = json.loads((generic_seat_run / "high" / "summary.json").read_text())
    limb = {e["joint"] for e in summ["end_stops"]["engagements"] if e["limb"]}
    assert {"elbow", "knee"} <= limb
    # each flagged peak is really near a limb engagement of that run (5 ms before its start
    # to 5 ms after its largest excursion)
    for a in arts:
        assert any(e["limb"] and e["joint"] == a["joint"] and e["start_s"] - 0.005 <= a["t_s"] <= e["t_peak_s"] + 0.005
                   for e in summ["end_stops"]["engagements"]), a
    html = (generic_seat_run / "report.html").read_text()
    assert 'id="artefacts-high"' in html and "Possible model artefacts" in html
# ---------------------------------------------------------------------------------------
# colours that cannot contradict the capping (issue 23)
# ---------------------------------------------------------------------------------------
_PASSING = {"green", "yellow", "orange", "brown"}  # the band colours that give points


class _Criteria(HTMLParser):
    """Rows of the criteria tables: {criterion: {"capped": text, "colour": data-colour, "style": style}}."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict[str, str]] = []
        self._row: dict[str, str] | None = None
        self._cells: list[str] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "tr" and a.get("data-criterion"):
            self._row, self._cells = {"criterion": a["data-criterion"]}, []
        elif self._row is not None and tag == "td":
            self._cell = []
            if "band" in (a.get("class") or "").split():
                self._row["colour"] = a.get("data-colour", "")
                self._row["style"] = a.get("style", "")

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None and self._row is not None:
            self._cells.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self._row["cells"] = "|".join(self._cells)
            self.rows.append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _capped_rows(page: str) -> list[dict[str, str]]:
    """The criteria rows of a report whose 'capped' cell (the 10th column) says yes."""
    p = _Criteria()
    p.feed(page)
    return [r for r in p.rows if r["cells"].split("|")[9:10] == ["yes"]]


def _assert_no_capped_passes(rows: list[dict[str, str]]) -> None:
    for r in rows:
        assert r["colour"] not in _PASSING, r
        for colour in _PASSING:
            assert f"background:{report_mod.BAND_CSS[colour]}" not in r["style"], r


def test_capped_criterion_is_never_coloured_as_passing():
    """The issue's case: T1 acceleration at or above its capping limit caps only together with
    T-HRC(start), so the scorer gives it the colour green; the report must not show green."""
    p = {"criteria": {"t1_accel_x": {
        "value": 18.19 * 9.80665, "unit": "g", "hpl": None, "lpl": None, "capping_limit": 15.55,
        "thresholds": None, "colour": "green", "score_pct": None, "capped": True,
        "definition": "T1 x-acceleration", "note": "at or above its capping limit, but it caps only together "
                                                    "with t_hrc_start"}}}
    page = "".join(report_mod._criteria_table("high", p))
    rows = _capped_rows(page)
    assert len(rows) == 1 and rows[0]["colour"] == "capping"
    _assert_no_capped_passes(rows)
    assert "capping limit reached" in page and "(band alone: green)" in page


def test_reports_in_chromium_colour_no_capped_criterion_as_passing(euroncap_run, generic_seat_run):
    exe = _chromium()
    if exe is None:
        pytest.skip("needs chromium (.ci/run installs it)")
    n_capped = 0
    for out in (euroncap_run, generic_seat_run):
        with tempfile.TemporaryDirectory(prefix="bmh-chromium-") as profile:
            proc = subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom",
                                   (out / "report.html").resolve().as_uri()],
                                  capture_output=True, text=True, timeout=120, check=False)
        assert proc.returncode == 0, proc.stderr[-2000:]
        rows = _capped_rows(proc.stdout)
        _assert_no_capped_passes(rows)
        n_capped += len(rows)
        s = json.loads((out / "score.json").read_text())
        expect = sum(bool(c["capped"]) for p in s["pulses"].values() for c in p["criteria"].values())
        assert len(rows) == expect
    assert n_capped >= 1  # the rigid JARI seat has no head-restraint contact: T-HRC caps
