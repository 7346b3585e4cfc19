"""The study report reads right (issue 23): numbers with sensible precision, a unit in every
header of a column of numbers (checked in headless Chromium too), times in ms, a notice for
failed runs and for a response whose runs split into groups (a bimodality check)."""

from __future__ import annotations

import itertools
import math
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bmh.study import run_study
from bmh.study.report import _num as num
from bmh.study.report import modes
from bmh.units import shown_unit

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run"]


# ---------------------------------------------------------------- numbers and units
def test_numbers_have_sensible_precision() -> None:
    assert num(4.7708e-15, 2.3) == "0"  # float noise beside indices of order 1
    assert num(4.7708e-15) == "4.77e-15"  # without a scale it is a number like any other
    assert num(0.012345) == "0.01235"
    assert num(22.3) == "22.30"
    assert num(1234.5678) == "1235"
    assert num(-0.5) == "-0.5000"
    assert num(2.5e7) == "2.5e+07"
    assert num(float("nan")) == "" and num(None) == ""


def test_shown_units_are_the_edge_convention() -> None:
    assert shown_unit("s") == (1e3, "ms")
    assert shown_unit("m") == (1e3, "mm")
    f, u = shown_unit("m/s^2")
    assert u == "g" and f == pytest.approx(1 / 9.80665)
    assert shown_unit("N*m") == (1.0, "N m")
    assert shown_unit("deg") == (1.0, "deg")
    assert shown_unit("") == (1.0, "1")


# ---------------------------------------------------------------- multi-modality
def test_two_groups_are_two_modes_and_one_group_is_one() -> None:
    rng = np.random.default_rng(3)
    # the case: TS1 at about +20 and -20 deg
    split = np.concatenate([rng.normal(20.0, 2.0, 30), rng.normal(-20.0, 2.0, 20)])
    m = modes(split)
    assert len(m) == 2
    assert sorted(round(x["at"]) for x in m) == pytest.approx([-20, 20], abs=2)
    assert sorted(round(100 * x["share"]) for x in m) == [40, 60]
    for sample in (rng.normal(0.0, 1.0, 200), rng.uniform(0.0, 1.0, 200), rng.exponential(1.0, 200)):
        assert len(modes(sample)) == 1
    # a group of 2 runs out of 50 is an outlier pair, not a mode (< 10 % of the runs)
    assert len(modes(np.concatenate([rng.normal(0.0, 1.0, 48), [30.0, 30.5]]))) == 1
    assert modes([1.0] * 20) == [] and modes([1.0, 2.0, 3.0]) == []


# ---------------------------------------------------------------- a real study's report
class _Tables(HTMLParser):
    """The tables of a page: [(header cells, [row cells with their classes])]."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[tuple[list[str], list[list[tuple[str, str]]]]] = []
        self._cell: list[str] | None = None
        self._cls = ""
        self._th = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append(([], []))
        elif tag == "tr" and self.tables:
            self.tables[-1][1].append([])
        elif tag in ("td", "th") and self.tables:
            self._cell, self._cls, self._th = [], a.get("class") or "", tag == "th"

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            text = "".join(self._cell).strip()
            head, rows = self.tables[-1]
            if self._th and len(rows) == 1:
                head.append(text)
            rows[-1].append((text, self._cls))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _check_headers(page: str) -> int:
    """Every column holding numbers (td.num) has a unit in brackets in its header; returns
    how many such columns were seen."""
    p = _Tables()
    p.feed(page)
    seen = 0
    for head, rows in p.tables:
        for k, h in enumerate(head):
            if any(len(r) > k and "num" in r[k][1].split() for r in rows[1:]):
                seen += 1
                assert "[" in h and h.endswith("]"), f"header {h!r} of a column of numbers has no unit"
    return seen


KEEP = ["torso_max_rotation_deg.TS1", "events.max_head_retraction_s", "peaks.t1_x_m.min"]


@pytest.fixture(scope="module")
def morris_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study_report") / "m"
    spec = {
        "study": {"name": "report_check", "seed": 5},
        "base": {"model": "bmh50m", "environment": "jari", "duration_s": 0.15},
        "factors": [
            {"path": "joints.t3.damping_a", "range": [1.0, 4.0], "unit": "N*m*s/rad"},
            {"path": "contact_laws.torso.friction", "range": [0.3, 0.6], "unit": "1"},
            {"path": "posture.l3_l4", "levels": [0.0, 2.0, 4.0], "unit": "deg"},
        ],
        "design": {"method": "morris", "trajectories": 2, "num_levels": 4},
        "responses": {"keep": KEEP},
        "report": {"best": 1},
    }
    df = run_study(spec, out)
    return out, df


def test_study_report_units_precision_and_ms(morris_study) -> None:
    out, df = morris_study
    page = (out / "report.html").read_text()
    assert _check_headers(page) >= 3 * 3 + 6  # sensitivity (3 responses x 3 indices) and best runs
    assert "events.max_head_retraction_s [ms]" in page and "peaks.t1_x_m.min [mm]" in page
    # the best run's retraction time in ms (runs.csv holds seconds)
    best = df[df["status"] == "ok"].sort_values(KEEP[0]).iloc[0]
    assert f"<td class='num'>{num(best[KEEP[1]] * 1e3)}</td>" in page
    # no float noise printed as a number with many digits or a tiny exponent
    assert not [m for m in re.findall(r"<td class='num'>([^<]*)</td>", page)
                if "e-" in m and float(m) != 0 and abs(float(m)) < 1e-9]


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        p = shutil.which(name)
        if p:
            return p
    return None


def test_study_report_headers_in_chromium(morris_study) -> None:
    """The page as Chromium builds it: a unit in every header of a column of numbers."""
    exe = _chromium()
    if exe is None:
        pytest.skip("needs chromium (.ci/run installs it)")
    out, _ = morris_study
    with tempfile.TemporaryDirectory(prefix="bmh-chromium-") as profile:
        proc = subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom",
                               (out / "report.html").resolve().as_uri()], capture_output=True, text=True,
                              timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert _check_headers(proc.stdout) >= 15


def test_failed_runs_and_two_modes_are_flagged(tmp_path: Path) -> None:
    """A study with failing runs says so at the top; a response whose runs split into two
    groups is named with its modes. (The table is built by hand around a real spec: the
    report's rendering is what is checked.)"""
    from bmh.study.report import render_html
    from bmh.study.study import load_study

    spec = load_study({
        "study": {"name": "flags", "seed": 1},
        "base": {"model": "bmh50m", "environment": "jari"},
        "factors": [{"path": "joints.t3.damping_a", "range": [1.0, 4.0], "unit": "N*m*s/rad"}],
        "design": {"method": "lhs", "runs": 40},
        "responses": {"keep": ["torso_max_rotation_deg.TS1", "events.max_head_retraction_s"]},
        "report": {"best": 0},
    })
    rng = np.random.default_rng(7)
    ts1 = np.concatenate([rng.normal(20.0, 1.5, 20), rng.normal(-20.0, 1.5, 16), [math.nan] * 4])
    table = pd.DataFrame({
        "run": np.arange(40), "status": ["ok"] * 36 + ["failed"] * 4,
        "error": [""] * 36 + ["equilibrium not found"] * 4,
        "joints.t3.damping_a": np.linspace(1.0, 4.0, 40), "torso_max_rotation_deg.TS1": ts1,
        "events.max_head_retraction_s": np.concatenate([rng.normal(0.1, 0.002, 36), [math.nan] * 4]),
    })
    units = {"torso_max_rotation_deg.TS1": "deg", "events.max_head_retraction_s": "s"}
    page = render_html(spec, table, units, table.iloc[:0], [], elapsed_s=1.0, timing={})
    assert "id='failed-note'" in page and "4 of 40 runs failed" in page
    note = page[page.index("id='multimodal-note'"):]
    note = note[:note.index("</div>")]
    assert "torso_max_rotation_deg.TS1" in note and "events.max_head_retraction_s" not in note
    assert "(56 % of the runs)" in note and "(44 % of the runs)" in note  # 20 and 16 of the 36 that ran
    assert "equilibrium not found" in page


def test_log_axis_tick_labels_do_not_overlap() -> None:
    """A log-scale factor over less than a decade (the generic-seat example's back-foam
    stiffness, 150-600 kPa/m): matplotlib labels its minor ticks too, and they overlapped.
    Every labelled tick of every panel must stand clear of its neighbours."""
    from bmh.study.report import main_effects_plot
    from bmh.study.study import load_study

    spec = load_study({
        "study": {"name": "log_axis", "seed": 1},
        "base": {"model": "bmh50m", "environment": "jari"},
        "factors": [{"path": "contact_laws.torso.friction", "range": [0.15, 0.55], "unit": "1", "scale": "log"},
                    {"path": "joints.t3.damping_a", "range": [1.0, 4.0], "unit": "N*m*s/rad"}],
        "design": {"method": "lhs", "runs": 30},
        "responses": {"keep": ["torso_max_rotation_deg.TS1"]},
        "report": {"best": 0},
    })
    rng = np.random.default_rng(2)
    table = pd.DataFrame({"run": np.arange(30), "status": ["ok"] * 30, "error": [""] * 30,
                          "contact_laws.torso.friction": np.exp(rng.uniform(np.log(0.15), np.log(0.55), 30)),
                          "joints.t3.damping_a": rng.uniform(1.0, 4.0, 30),
                          "torso_max_rotation_deg.TS1": rng.normal(20.0, 2.0, 30)})
    fig = main_effects_plot(spec, table, {"torso_max_rotation_deg.TS1": "deg"})
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    checked = 0
    for ax in fig.axes:
        boxes = [t.get_window_extent(renderer) for t in ax.get_xticklabels(which="both")
                 if t.get_visible() and t.get_text() and ax.get_xlim()[0] <= t.get_position()[0] <= ax.get_xlim()[1]]
        boxes.sort(key=lambda b: b.x0)
        assert len(boxes) >= 2, "a panel with fewer than two labelled ticks cannot be read"
        for a, b in itertools.pairwise(boxes):
            assert a.x1 <= b.x0, f"tick labels overlap: {a} and {b}"
        checked += 1
    assert checked == 2
