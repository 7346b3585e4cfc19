"""Tests of bmh.viz: drawing geometry, moving seat parts, and viewer.html in headless Chromium.

The seat-part attributes (``seat_parts``, ``seat_back_pivot_m``, channels
``seatback_rot_deg`` and ``head_restraint_force_n``) follow the interface agreed with the
environment-bodies work; they are fabricated here on the synthetic dataset of
``tests/test_plots.py`` so that these tests do not depend on that work.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import shutil
import tempfile

import numpy as np
import pytest
import xarray as xr
from PIL import Image

from bmh.errors import InputError
from bmh.viz import write_animation, write_motion_strip, write_viewer
from bmh.viz.scene import scene
from test_plots import make_synthetic_responses

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"

_PIVOT = (-0.15, 0.07)  # [m] seat-back pivot (x, z) of the synthetic seat
_BACK_TOP = (-0.36, -0.66)


def _with_seat_parts(ds: xr.Dataset, rot_end_deg: float = 20.0) -> xr.Dataset:
    """The synthetic dataset plus a rotating seat back with a head restraint on it."""
    out = ds.copy()
    t = out["time_s"].values
    rot = rot_end_deg * np.clip(t / 0.15, 0.0, 1.0)
    out["seatback_rot_deg"] = ("time_s", rot, {"units": "deg", "long_name": "seat back rotation"})
    hr = 400.0 * np.sin(np.pi * np.clip((t - 0.08) / 0.1, 0.0, 1.0)) ** 2
    out["head_restraint_force_n"] = ("time_s", hr, {"units": "N", "long_name": "head restraint force"})
    parts = [
        {"name": "pan", "role": "seat_pan", "frame": "sled", "kind": "polygon",
         "x_m": [0.40, -0.15, -0.15, 0.40], "z_m": [0.02, 0.07, 0.12, 0.07]},
        {"name": "back", "role": "seat_back", "frame": "seat_back", "kind": "polygon",
         "x_m": [-0.15, _BACK_TOP[0], _BACK_TOP[0] - 0.08, -0.22], "z_m": [0.07, _BACK_TOP[1], _BACK_TOP[1], 0.09]},
        {"name": "hr", "role": "head_restraint", "frame": "seat_back", "kind": "polygon",
         "x_m": [-0.12, -0.08, -0.14, -0.18], "z_m": [-0.70, -0.80, -0.82, -0.72]},
        {"name": "floor", "role": "floor", "frame": "sled", "kind": "line", "x_m": [1.0, 0.3], "z_m": [0.42, 0.42]},
    ]
    out.attrs = dict(ds.attrs, seat_parts=json.dumps(parts), seat_back_pivot_m=json.dumps(list(_PIVOT)))
    return out


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    return make_synthetic_responses()


# --------------------------------------------------------------------------- seat parts


def test_seat_back_turns_rearward_about_its_pivot(ds: xr.Dataset) -> None:
    """phi > 0 (SAE rearward) moves the top of the seat back to -x; the pivot stays."""
    d = _with_seat_parts(ds, rot_end_deg=90.0)
    sc = scene(d, "test")
    names = [p.name for p in sc.seats]
    back0 = sc.seat_points(0)[names.index("back")]
    end = int(np.argmin(np.abs(sc.t_s - 0.2)))  # rotation 90 deg from 150 ms on
    back = sc.seat_points(end)[names.index("back")]
    # hand-computed: (x, z) relative to the pivot = (-0.21, -0.73) m; at 90 deg
    # x' = x cos + z sin = -0.73 m, z' = -x sin + z cos = +0.21 m
    top = back[1] - np.array(_PIVOT) * 1e3
    assert top == pytest.approx([-730.0, 210.0], abs=1e-6)
    assert back[0] == pytest.approx(back0[0])  # the pivot point itself
    # the head restraint turns with the seat back, the pan and the floor do not
    hr0, hr = sc.seat_points(0)[names.index("hr")], sc.seat_points(end)[names.index("hr")]
    assert np.all(hr[:, 0] < hr0[:, 0])
    for n in ("pan", "floor"):
        assert np.array_equal(sc.seat_points(end)[names.index(n)], sc.seat_points(0)[names.index(n)])


def test_static_seat_lines_drawn_as_solids_behind_the_surface(ds: xr.Dataset) -> None:
    """Without seat_parts, each seat line becomes a solid on the side opposite its normal."""
    sc = scene(ds, "test")
    pan = next(p for p in sc.seats if p.name == "seatpan").pts
    back = next(p for p in sc.seats if p.name == "seatback").pts
    # [p0, p1, p1 + off, p0 + off]: the solid's far side is offset by `off` from the line
    for part, axis, sign in ((pan, 1, +1), (back, 0, -1)):  # pan: down (+z); back: rearward (-x)
        assert part.shape == (4, 2)
        off = part[3] - part[0]
        assert np.allclose(part[2] - part[1], off)
        assert sign * off[axis] > 10.0


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda p: p[0].update(kind="mesh"), "kind 'mesh'"),
        (lambda p: p[0].update(x_m=[0.0]), "entry 0"),
    ],
)
def test_bad_seat_parts(ds: xr.Dataset, change, needle: str) -> None:
    d = _with_seat_parts(ds)
    parts = json.loads(d.attrs["seat_parts"])
    change(parts)
    d.attrs = dict(d.attrs, seat_parts=json.dumps(parts))
    with pytest.raises(InputError, match=needle):
        scene(d, "test")


def test_part_of_an_unknown_frame_is_drawn_static(ds: xr.Dataset) -> None:
    """A part on an environment body the drawing cannot move stays at t = 0 and says so."""
    from bmh.viz.stick import legend_handles

    d = _with_seat_parts(ds)
    parts = json.loads(d.attrs["seat_parts"])
    parts[2].update(frame="hr_hinge")  # the head restraint on a hinge of its own
    d.attrs = dict(d.attrs, seat_parts=json.dumps(parts))
    sc = scene(d, "test")
    k = [p.name for p in sc.seats].index("hr")
    assert np.array_equal(sc.seat_points(250)[k], sc.seat_points(0)[k])
    assert any("t = 0 position" in h.get_label() for h in legend_handles(sc))


def test_seat_part_lines_drawn_as_solids(ds: xr.Dataset) -> None:
    """A two-point line part (an unbounded plane) is drawn as a solid like the seat lines."""
    sc = scene(_with_seat_parts(ds), "test")
    floor = next(p for p in sc.seats if p.name == "floor")
    assert floor.kind == "polygon" and floor.pts.shape == (4, 2)
    # the floor line runs -x (its normal, up, turned +90 deg), so the material is below it
    assert np.allclose(floor.pts[3] - floor.pts[0], [0.0, 30.0])


def test_missing_pivot_is_an_error(ds: xr.Dataset) -> None:
    d = _with_seat_parts(ds)
    d.attrs = {k: v for k, v in d.attrs.items() if k != "seat_back_pivot_m"}
    with pytest.raises(InputError, match="seat_back_pivot_m"):
        scene(d, "test")


def _hr_centroid_x(path: pathlib.Path, frame: int) -> float:
    """Mean column of the head-restraint grey (#6f6f6f) in one GIF frame."""
    with Image.open(path) as im:
        im.seek(frame)
        rgb = np.asarray(im.convert("RGB"), dtype=int)
    grey = (np.abs(rgb - 111) <= 6).all(axis=2)
    cols = np.nonzero(grey)[1]
    assert cols.size > 20, "head restraint not drawn"
    return float(cols.mean())


def test_animation_draws_the_turning_seat_back(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    """The head restraint (on the seat back) moves rearward (left) when the seat back turns."""
    still = write_animation(_with_seat_parts(ds, rot_end_deg=0.0), tmp_path / "still.gif", frame_interval_s=0.1)
    turn = write_animation(_with_seat_parts(ds, rot_end_deg=25.0), tmp_path / "turn.gif", frame_interval_s=0.1)
    assert _hr_centroid_x(still, 3) == pytest.approx(_hr_centroid_x(still, 0), abs=4.0)  # head passes by
    assert _hr_centroid_x(turn, 3) < _hr_centroid_x(turn, 0) - 15.0
    write_motion_strip(_with_seat_parts(ds), tmp_path / "strip.png")  # draws too


# --------------------------------------------------------------------------- model geometry


@pytest.fixture(scope="module")
def jari_result():
    from bmh.run import simulate

    return simulate("bmh50m", "jari", duration_s=0.15, criteria=False)


@pytest.fixture(scope="module")
def jari_short(jari_result) -> xr.Dataset:
    return jari_result.responses


def test_outlines_move_rigidly_with_their_body(jari_short: xr.Dataset) -> None:
    """A node carried like an outline (by the two anchor nodes of its body) lands on the
    node the core computed, at every instant: the reconstruction is a rigid motion."""
    from bmh.model import load_case
    from bmh.viz.geometry import _node_table
    from bmh.viz.scene import Carried

    model, _ = load_case("bmh50m", "jari")
    pos, _on = _node_table(model)
    sc = scene(jari_short, "test")
    index = {n: i for i, n in enumerate(sc.nodes)}
    checked = 0
    for shape in sc.shapes:
        a, b = sc.nodes[shape.ia], sc.nodes[shape.ib]
        body = shape.name
        others = [n for n in _on[body] if n not in (a, b)]
        for n in others:
            probe = Carried(n, "probe", "near", shape.ia, shape.ib, shape.ref,
                            np.array([[pos[n][0], -pos[n][1]]]) * 1e3)
            for i in (0, sc.t_s.size // 2, sc.t_s.size - 1):
                got = sc.carried([probe], i)[0][0]
                assert got == pytest.approx([sc.x_mm[i, index[n]], sc.z_mm[i, index[n]]], abs=1e-6), (body, n)
                checked += 1
    assert checked > 20


def test_model_shapes_cover_every_body(jari_short: xr.Dataset) -> None:
    shapes = json.loads(jari_short.attrs["body_shapes"])
    bodies = {s["body"] for s in shapes}
    from bmh.model import load_case

    model, _ = load_case("bmh50m", "jari")
    assert bodies == {b.name for b in model.bodies}
    kinds = {s["body"]: (s["kind"], s["layer"]) for s in shapes}
    assert kinds["head"] == ("head", "near")
    assert kinds["ts3"][0] == "torso" and kinds["c4"][0] == "neck"
    assert kinds["upper_arm"] == ("limb", "far") and kinds["forearm_hand"][1] == "far"
    assert kinds["thigh"] == ("limb", "near")
    # the head contour reaches the vertex (head_top) and no farther
    head = next(s for s in shapes if s["body"] == "head")
    top = model.point("head_top").at
    cg = model.point("head_cg").at
    up = np.subtract(top, cg) / np.hypot(*np.subtract(top, cg))
    reach = max((x - cg[0]) * up[0] + (-z - cg[1]) * up[1] for x, z in zip(head["x_m"], head["z_m"], strict=True))
    assert reach == pytest.approx(np.hypot(*np.subtract(top, cg)), abs=1e-3)
    # every contact surface is drawn, carried by its own body
    surf = json.loads(jari_short.attrs["contact_surfaces"])
    assert {s["name"] for s in surf} == {s.name for s in model.surfaces}
    assert json.loads(jari_short.attrs["landmarks"])["T1"] == "t1sp"


def test_heel_below_floor_is_contact_penetration() -> None:
    """A heel drawn below the floor is the foot contact's penetration, not a drawing
    offset: the sole drawn (the foot contact surface, carried by the shank-foot nodes)
    sinks into the floor by depths whose pressure, integrated by hand with the limb law
    p(d) = k1 d + k2 d^2 over the sole, is the floor force the core computed. (In the
    shipped JARI case the relaxed legs rest on the pan and the feet barely touch the
    footrest, so the footrest is raised 30 mm here to load them.)"""
    from bmh.run import simulate

    jari_result = simulate("bmh50m", "jari", duration_s=0.15, criteria=False, force=True,
                           overrides={"seat.planes.floor.point": [660.0, 350.0]})
    model, env = jari_result.model, jari_result.environment
    foot = next(s for s in model.surfaces if s.name == "foot")
    assert np.allclose(foot.top, model.point("heel").at)  # the heel node is the sole's rear edge
    law = next(lw for lw in model.laws if lw.name == foot.law)
    floor = env.plane("floor")
    assert math.isclose(math.sin(floor.normal_angle), 1.0)  # horizontal, facing up
    sc = scene(jari_result.responses, "test")
    sole = sc.carried([c for c in sc.surfaces if c.name == "foot"], 0)[0] * 1e-3  # [m]
    d0, d1 = sole[:, 1] - (-floor.point[1])  # depth below the floor (z down)
    assert 0.002 < d0 < 0.030 and d1 > 0  # the heel sinks in by millimetres
    length = float(np.hypot(*(sole[1] - sole[0])))
    mean_p = law.loading_linear * (d0 + d1) / 2 + law.loading_quadratic * (d0 * d0 + d0 * d1 + d1 * d1) / 3
    force = mean_p * foot.breadth * length
    k = jari_result.raw.cm.pair_names.index(("foot", "floor"))
    assert force == pytest.approx(float(jari_result.raw.cn[0, k]), rel=0.02)


# --------------------------------------------------------------------------- viewer


def test_viewer_file_is_self_contained(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    path = write_viewer(_with_seat_parts(ds), tmp_path / "viewer.html")
    html = path.read_text(encoding="utf-8")
    assert path.stat().st_size < 3_000_000
    assert "<script src" not in html and "<link" not in html and "@import" not in html
    urls = {u.split('"')[0] for u in html.split("http")[1:]}
    assert urls <= {"://www.w3.org/2000/svg"}, urls  # the SVG namespace only: nothing fetched
    data = json.loads(html.split('<script id="bmh-data" type="application/json">')[1].split("</script>")[0])
    titles = [c["title"] for c in data["charts"]]
    assert "head-restraint force" in titles and "head rotation relative to T1" in titles
    assert len(data["frames"]["t_ms"]) == 301
    # a run without a head restraint writes a zero channel (and has_head_restraint = 0): no chart
    plain = ds.copy()
    plain["head_restraint_force_n"] = ("time_s", np.zeros(plain.sizes["time_s"]))
    html = write_viewer(plain, tmp_path / "plain.html").read_text(encoding="utf-8")
    data = json.loads(html.split('<script id="bmh-data" type="application/json">')[1].split("</script>")[0])
    assert "head-restraint force" not in [c["title"] for c in data["charts"]]


def test_viewer_bad_limits(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    with pytest.raises(InputError, match="max_frames"):
        write_viewer(ds, tmp_path / "v.html", max_frames=1)


def _chromium_driver(tmp: pathlib.Path):
    """Selenium driving the system Chromium through the system chromedriver.

    Selenium is in the test extra: a missing client is a failure, not a skip.
    """
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run",
                f"--user-data-dir={tmp}", "--window-size=1400,1000"):
        opts.add_argument(arg)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


@pytest.mark.skipif(not (os.access(CHROMIUM, os.X_OK) and shutil.which(CHROMEDRIVER)),
                    reason="needs /usr/bin/chromium and /usr/bin/chromedriver "
                           "(Debian: apt-get install -y chromium chromium-driver)")
def test_viewer_slider_moves_figure_and_cursors(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    from selenium.webdriver.common.by import By

    d = _with_seat_parts(ds)
    path = write_viewer(d, tmp_path / "viewer.html")
    frame_t = json.loads(path.read_text().split('type="application/json">')[1].split("</script>")[0])["frames"]["t_ms"]
    nodes = list(d["node"].values)
    head_x = d["node_x_m"].values[:, nodes.index("head_cg")] * 1e3
    t_ms = d["time_s"].values * 1e3
    driver = _chromium_driver(pathlib.Path(tempfile.mkdtemp(dir=tmp_path)))
    try:
        driver.get(path.as_uri())

        def state() -> dict:
            return {
                "time": driver.find_element(By.ID, "time").text,
                "cx": float(driver.find_element(By.ID, "head-cg").get_attribute("cx")),
                "cursor": [float(e.get_attribute("x1")) for e in driver.find_elements(By.CSS_SELECTOR, "line.cursor")],
                "back": driver.find_element(By.CSS_SELECTOR, 'polygon[data-role="seat_back"]').get_attribute("points"),
                "frame": driver.find_element(By.TAG_NAME, "body").get_attribute("data-frame"),
            }

        before = state()
        assert before["time"] == "t = 0.0 ms" and before["frame"] == "0"
        assert before["cx"] == pytest.approx(head_x[0], abs=0.06)
        k = 200  # move the slider as a user does: set its value and fire 'input'
        driver.execute_script(
            "const s = document.getElementById('slider'); s.value = arguments[0];"
            "s.dispatchEvent(new Event('input', {bubbles: true}));", k)
        after = state()
        assert after["frame"] == str(k)
        assert after["time"] == f"t = {frame_t[k]:.1f} ms"
        i = int(np.argmin(np.abs(t_ms - frame_t[k])))
        assert after["cx"] == pytest.approx(head_x[i], abs=0.06)  # the figure moved with the data
        assert abs(after["cx"] - before["cx"]) > 5.0
        assert len(after["cursor"]) >= 6 and all(a > b + 50 for a, b in zip(after["cursor"], before["cursor"], strict=True))
        assert after["back"] != before["back"]  # the seat back turned
        # keyboard on the slider moves it one frame
        from selenium.webdriver.common.keys import Keys

        driver.find_element(By.ID, "slider").send_keys(Keys.ARROW_RIGHT)
        assert driver.find_element(By.TAG_NAME, "body").get_attribute("data-frame") == str(k + 1)
        errors = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
        assert not errors, errors
    finally:
        driver.quit()


def test_run_case_writes_viewer(tmp_path: pathlib.Path) -> None:
    from bmh.run import run_case

    run_case(tmp_path / "a", duration_s=0.05, plots=False, animation=False, viewer=True, force=True)
    assert (tmp_path / "a" / "viewer.html").is_file()
    run_case(tmp_path / "b", duration_s=0.05, plots=False, animation=False, force=True)
    assert not (tmp_path / "b" / "viewer.html").exists()  # follows `animation` by default


def test_pulse_figure_adds_the_head_restraint_force(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    """pulse.png draws head_restraint_force_n with the seat forces when the run has it; an
    overlay without the channel is drawn without it."""
    from bmh.viz import write_plots

    def grey(path: pathlib.Path) -> np.ndarray:
        with Image.open(path) as im:
            return np.asarray(im.convert("L"), dtype=int)

    plain = write_plots(ds, tmp_path / "plain")
    with_hr = write_plots(_with_seat_parts(ds), tmp_path / "hr")
    a, b = grey(plain[-1]), grey(with_hr[-1])
    assert a.shape == b.shape and np.mean(a != b) > 1e-3
    assert np.array_equal(grey(plain[0]), grey(with_hr[0]))  # fig11 has no such channel
    over = write_plots(_with_seat_parts(ds), tmp_path / "over", overlays={"no head restraint": ds})
    assert np.mean(grey(over[-1]) != b) > 1e-4  # the overlay's seat forces are drawn


@pytest.mark.skipif(not (os.access(CHROMIUM, os.X_OK) and shutil.which(CHROMEDRIVER)),
                    reason="needs /usr/bin/chromium and /usr/bin/chromedriver "
                           "(Debian: apt-get install -y chromium chromium-driver)")
def test_viewer_of_a_real_run_moves_the_outlines(jari_result, tmp_path: pathlib.Path) -> None:
    """The outline path of the page (body shapes, contact surfaces, landmarks) runs without
    a script error and moves the head outline with the slider."""
    from selenium.webdriver.common.by import By

    path = write_viewer(jari_result.responses, tmp_path / "viewer.html")
    driver = _chromium_driver(pathlib.Path(tempfile.mkdtemp(dir=tmp_path)))
    try:
        driver.get(path.as_uri())
        head = driver.find_element(By.CSS_SELECTOR, 'polygon[data-body="head"]')
        before = head.get_attribute("points")
        assert len(driver.find_elements(By.CSS_SELECTOR, "polygon[data-body]")) >= 17
        assert len(driver.find_elements(By.CSS_SELECTOR, "polyline[data-surface]")) == len(jari_result.model.surfaces)
        driver.execute_script(
            "const s = document.getElementById('slider'); s.value = 90;"
            "s.dispatchEvent(new Event('input', {bubbles: true}));")
        assert head.get_attribute("points") != before
        assert driver.find_element(By.ID, "lm-T1").get_attribute("cx") not in ("", None)
        errors = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
        assert not errors, errors
    finally:
        driver.quit()
