"""The references a JARI run's figures and viewer draw (issue 23): the paper's Table 4 values,
the section 4 events, the plausibility ranges, each with the model's value beside it.

The expected numbers are the paper's (Himmetoglu et al. 2009: Table 4 BMH column 22.3, 19.4,
13.0, -7.3, -9.7 deg; maximum head retraction at 89 ms; the pelvis leaves the seat back at
175 ms) and the representative volunteer of Table 4 (17, 13, 5, -9, -4 deg), written here
by hand, not read from the code.
"""

from __future__ import annotations

import copy
import json
import os
import pathlib
import re
import shutil
import tempfile

import pytest

from bmh.viz._common import _new_figure
from bmh.viz.figures import _FIGURES, _draw_references
from bmh.viz.references import applies_to, run_references

PAPER_TS = {"TS1": 22.3, "TS2": 19.4, "TS3": 13.0, "TS4": -7.3, "TS5": -9.7}
VOLUNTEER_TS = {"TS1": 17.0, "TS2": 13.0, "TS3": 5.0, "TS4": -9.0, "TS5": -4.0}


@pytest.fixture(scope="module")
def jari_run():
    """A JARI run with an override (0.25 s: the retraction event and the 175 ms separation
    are inside it)."""
    from bmh.run import simulate

    return simulate("bmh50m", "jari", duration_s=0.25, criteria=False,
                    overrides={"joints.t3.stiffness": 600.0})


def _panel(filename: str, channel: str):
    spec = next(s for s in _FIGURES if s.filename == filename)
    return next(p for p in spec.panels if channel in p.channels)


def _texts(ax) -> str:
    return "\n".join(t.get_text() for t in ax.texts)


def test_references_are_the_papers_numbers(jari_run) -> None:
    refs = run_references(jari_run.responses.attrs["environment_name"], jari_run.summary)
    by = {(r.label, r.quantity): r for r in refs}
    for ts, v in PAPER_TS.items():
        r = by[("paper (BMH model)", f"torso_max_rotation_deg.{ts}")]
        assert r.value == pytest.approx(v) and r.unit == "deg"
        assert r.model == pytest.approx(jari_run.summary["torso_max_rotation_deg"][ts])
    for ts, v in VOLUNTEER_TS.items():
        assert by[("volunteer (Table 4)", f"torso_max_rotation_deg.{ts}")].value == pytest.approx(v)
    assert by[("paper (BMH model)", "events.max_head_retraction_s")].value == pytest.approx(0.089)
    assert by[("paper (BMH model)", "events.pelvis_seatback_separation_s")].value == pytest.approx(0.175)
    head = by[("plausibility range", "peaks.head_rel_t1_rot_deg.max")]
    assert (head.lower, head.upper) == (15.0, 60.0)
    # the 35 km/h scenario's limit is another case's, not drawn on this run
    assert not any(r.quantity.startswith("end_stops") for r in refs)
    # other seats: no paper reference (the neck-moment limits depend on the severity only)
    assert not applies_to("generic_seat")
    assert {r.quantity.split(".")[1] for r in run_references("generic_seat", jari_run.summary)} == {
        "upper_neck_my_nm", "lower_neck_my_nm"}
    assert run_references("jari_rigid_seat", None) == []


def test_neck_moment_limits_at_the_volunteer_severity(jari_run) -> None:
    """|My| below the Nkm intercepts, 88.1 N m flexion (+ My) and 47.5 N m extension (- My)
    (Schmitt et al. 2002), at a delta-V of at most 10 km/h, as bmh validate's severity sweep."""
    from bmh.validation import severity

    assert severity.VOLUNTEER_MAX_KMH == 10.0
    limits = {r.quantity: (r.lower, r.upper) for r in run_references("jari_rigid_seat", jari_run.summary)
              if "neck_my" in r.quantity}
    assert limits == {"peaks.upper_neck_my_nm.max": (None, 88.1), "peaks.upper_neck_my_nm.min": (-47.5, None),
                      "peaks.lower_neck_my_nm.max": (None, 88.1), "peaks.lower_neck_my_nm.min": (-47.5, None)}
    assert severity.LIMITS["neck_moment_flexion"]["max"] == 88.1
    assert severity.LIMITS["neck_moment_extension"]["max"] == 47.5
    fast = copy.deepcopy(jari_run.summary)
    fast["pulse"]["delta_v_kmh"] = 16.0  # above the volunteer severity: no neck limit
    assert not [r for r in run_references("jari_rigid_seat", fast) if "neck_my" in r.quantity]
    fast["pulse"]["delta_v_kmh"] = 9.3
    fast["peaks"]["upper_neck_my_nm"]["min"] = -60.0  # an extension moment beyond 47.5 N m
    crossed = [r for r in run_references("jari_rigid_seat", fast) if r.crossed]
    assert [r.name for r in crossed] == ["upper-neck extension moment"]


def test_torso_figure_shows_table4_beside_the_model(jari_run) -> None:
    refs = run_references("jari_rigid_seat", jari_run.summary)
    fig = _new_figure((10.0, 5.0), 100)
    ax = fig.add_axes((0.1, 0.1, 0.5, 0.8))
    panel = _panel("fig15_torso.png", "ts1_rot_deg")
    assert _draw_references(ax, panel, refs, beside=True)
    # a dashed line at each Table 4 value, in the colour of its segment's curve
    hlines = {round(float(line.get_ydata()[0]), 6): line.get_color() for line in ax.lines
              if list(line.get_xdata()) == [0, 1]}
    for i, v in enumerate(PAPER_TS.values()):
        assert hlines[v] == f"C{i}"
    table = _texts(ax)
    rows = {line.split()[0]: line for line in table.splitlines()}
    assert rows["paper"].split()[-5:] == ["22.3", "19.4", "13", "-7.3", "-9.7"]
    assert rows["volunteer"].split()[-5:] == ["17", "13", "5", "-9", "-4"]
    ts1 = jari_run.summary["torso_max_rotation_deg"]["TS1"]
    assert rows["model"].split()[1] == f"{ts1:.3g}"
    # the pelvis event: the paper's 175 ms and the model's time, as vertical lines
    labels = [line.get_label() for line in ax.lines]
    assert "paper (BMH model): pelvis leaves seat back 175 ms" in labels
    sep = jari_run.summary["events"]["pelvis_seatback_separation_s"]
    assert sep is not None
    assert f"model: pelvis leaves seat back {sep * 1e3:.3g} ms" in labels


def test_head_figure_marks_a_crossed_limit(jari_run) -> None:
    panel = _panel("fig12_head.png", "head_rel_t1_rot_deg")
    summary = copy.deepcopy(jari_run.summary)
    summary["peaks"]["head_rel_t1_rot_deg"]["max"] = 75.0  # beyond the 60 deg bound
    summary["peaks"]["head_rel_t1_rot_deg"]["t_max_s"] = 0.2
    for s, crossed in ((jari_run.summary, False), (summary, True)):
        fig = _new_figure((5.0, 4.0), 100)
        ax = fig.add_axes((0.1, 0.1, 0.8, 0.7))
        assert _draw_references(ax, panel, run_references("jari_rigid_seat", s))
        ys = sorted(float(line.get_ydata()[0]) for line in ax.lines if list(line.get_xdata()) == [0, 1])
        assert ys == [15.0, 60.0]
        xs = [float(line.get_xdata()[0]) for line in ax.lines if list(line.get_ydata()) == [0, 1]]
        assert 89.0 in xs  # the paper's retraction event [ms]
        markers = [line for line in ax.lines if line.get_marker() == "X"]
        text = _texts(ax)
        if crossed:
            assert len(markers) == 1 and list(markers[0].get_xdata()) == [200.0]
            assert list(markers[0].get_ydata()) == [75.0]
            assert "LIMIT CROSSED" in text and "75" in text
        else:
            peak = jari_run.summary["peaks"]["head_rel_t1_rot_deg"]["max"]
            assert 15.0 <= peak <= 60.0 and not markers and "LIMIT CROSSED" not in text


def test_run_plots_and_viewer_name_the_variant(jari_run, tmp_path: pathlib.Path) -> None:
    from bmh.viz import write_plots, write_viewer

    files = write_plots(jari_run.responses, tmp_path / "plots", summary=jari_run.summary)
    assert len(files) == 5
    html = write_viewer(jari_run.responses, tmp_path / "viewer.html", summary=jari_run.summary).read_text()
    title = re.search(r"<title>(.*?)</title>", html).group(1)
    for part in ("model bmh50m", "seat jari_rigid_seat", "pulse power_triangle (dV 9.3 km/h, peak 3.8 g)",
                 "overrides: joints.t3.stiffness=600.0"):
        assert part in title
    data = json.loads(re.search(r'<script id="bmh-data" type="application/json">(.*?)</script>', html,
                                re.S).group(1))
    charts = {c["title"]: c["refs"] for c in data["charts"]}
    oc = charts["OC x relative to T1 (retraction < 0)"]
    assert {"kind": "v", "value": 89.0, "crossed": False, "label": "paper 89 ms"} in oc
    head = charts["head rotation relative to T1"]
    assert sorted(r["value"] for r in head if r["kind"] == "h") == [15.0, 60.0]
    table = html[html.index('<table id="references"'):]
    table = table[:table.index("</table>")]
    assert "<td>TS1 largest rotation</td><td>paper (BMH model)</td><td>22.3</td>" in table
    assert "Himmetoglu et al. 2009, Table 4" in table


def test_viewer_without_overrides_says_none(tmp_path: pathlib.Path) -> None:
    from bmh.run import simulate
    from bmh.viz import write_viewer

    res = simulate("bmh50m", "jari", duration_s=0.15, criteria=False, pulse_scale=2.0)
    html = write_viewer(res.responses, tmp_path / "v.html").read_text()
    title = re.search(r"<title>(.*?)</title>", html).group(1)
    assert "pulse power_triangle x2 (dV 18.6 km/h" in title and "overrides: none" in title
    assert 'id="references"' not in html  # no summary given: no references


@pytest.mark.skipif(not (os.access("/usr/bin/chromium", os.X_OK) and shutil.which("/usr/bin/chromedriver")),
                    reason="needs /usr/bin/chromium and /usr/bin/chromedriver "
                           "(Debian: apt-get install -y chromium chromium-driver)")
def test_viewer_draws_the_references_in_chromium(jari_run, tmp_path: pathlib.Path) -> None:
    """The page's script draws the reference lines (the paper's 89 ms on the retraction chart,
    the 15/60 deg plausibility bounds) without a script error; the heading names the variant."""
    from selenium.webdriver.common.by import By

    from bmh.viz import write_viewer
    from test_viz import _chromium_driver

    path = write_viewer(jari_run.responses, tmp_path / "viewer.html", summary=jari_run.summary)
    driver = _chromium_driver(pathlib.Path(tempfile.mkdtemp(dir=tmp_path)))
    try:
        driver.get(path.as_uri())
        heading = driver.find_element(By.TAG_NAME, "h1").text
        assert "overrides: joints.t3.stiffness=600.0" in heading and "seat jari_rigid_seat" in heading
        oc = driver.find_element(By.CSS_SELECTOR, 'svg[data-title="OC x relative to T1 (retraction < 0)"]')
        labels = [e.get_attribute("data-label") for e in oc.find_elements(By.CSS_SELECTOR, "line.ref")]
        assert "paper 89 ms" in labels
        head = driver.find_element(By.CSS_SELECTOR, 'svg[data-title="head rotation relative to T1"]')
        bounds = head.find_elements(By.CSS_SELECTOR, "line.ref")
        assert sum(e.get_attribute("data-label") == "plausible 15 to 60 deg" for e in bounds) == 2
        rows = driver.find_elements(By.CSS_SELECTOR, "#references tbody tr")
        assert len(rows) >= 13  # 10 paper targets, 3 ranges, 5 volunteer values
        errors = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
        assert not errors, errors
    finally:
        driver.quit()
