"""Tests of bmh.plots / bmh.viz: response figures, stick-figure animation and motion strip.

The dataset is synthetic (see :func:`make_synthetic_responses`) and follows the responses
schema of ``docs/conventions.md``; no dynamics are run.
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest
import xarray as xr
from PIL import Image

from bmh.errors import InputError
from bmh.plots import (
    SIGN_NOTE,
    required_plot_channels,
    write_animation,
    write_motion_strip,
    write_plots,
)

# Seated occupant in the sled frame (x forward, z down) [m]; origin near the H-point.
_NODES: dict[str, tuple[float, float]] = {
    "ankle": (0.42, 0.40),
    "toe": (0.52, 0.42),
    "knee": (0.42, -0.05),
    "hip": (0.0, 0.0),
    "ic": (-0.06, -0.10),
    "l3": (-0.05, -0.18),
    "t12": (-0.06, -0.30),
    "t8": (-0.07, -0.40),
    "t3": (-0.07, -0.50),
    "c7_t1": (-0.06, -0.57),
    "t1sp": (-0.10, -0.58),
    "c4": (-0.05, -0.63),
    "oc": (-0.04, -0.69),
    "head_cg": (-0.02, -0.72),
    "head_top": (-0.03, -0.82),
    "nose": (0.06, -0.72),
    "shoulder": (-0.04, -0.52),
    "elbow": (0.02, -0.30),
    "wrist": (0.20, -0.20),
    "hand": (0.26, -0.18),
}
_EDGES = [
    ["toe", "ankle"],
    ["ankle", "knee"],
    ["knee", "hip"],
    ["hip", "ic"],
    ["ic", "l3"],
    ["l3", "t12"],
    ["t12", "t8"],
    ["t8", "t3"],
    ["t3", "c7_t1"],
    ["c7_t1", "t1sp"],
    ["c7_t1", "c4"],
    ["c4", "oc"],
    ["oc", "head_cg"],
    ["head_cg", "head_top"],
    ["head_cg", "nose"],
    ["t3", "shoulder"],
    ["shoulder", "elbow"],
    ["elbow", "wrist"],
    ["wrist", "hand"],
]
# each line runs along its plane's tangent (normal turned +90 deg, bmh.viz.geometry), so the
# seat material lies on its right-hand side (x right, z down): under the pan, behind the back
_SEAT = [
    {"name": "seatpan", "x_m": [0.40, -0.15], "z_m": [0.02, 0.07]},
    {"name": "seatback", "x_m": [-0.15, -0.36], "z_m": [0.07, -0.66]},
]

_UNITS = {"_m": "m", "_m_s2": "m/s^2", "_deg": "deg", "_n": "N", "_nm": "N*m", "_s": "s"}


def _units(name: str) -> str:
    for suffix in sorted(_UNITS, key=len, reverse=True):
        if name.endswith(suffix):
            return _UNITS[suffix]
    raise AssertionError(name)


def make_synthetic_responses(
    rate_hz: float = 1000.0,
    duration_s: float = 0.3,
    model_name: str = "BMH",
    environment_name: str = "JARI",
) -> xr.Dataset:
    """Build a responses dataset following ``docs/conventions.md`` exactly.

    A 20-node seated stick figure moves smoothly: the torso rotates rearwards about the
    hip (extension), the head lags (retraction, then extension). Every plotted channel is
    a smooth function of time.

    Parameters
    ----------
    rate_hz
        Sample rate [Hz].
    duration_s
        Duration [s]; samples at 0, 1/rate_hz, ..., duration_s.
    model_name, environment_name
        Dataset attributes.

    Returns
    -------
    xarray.Dataset
    """
    n = round(duration_s * rate_hz) + 1
    t = np.arange(n) / rate_hz
    s = np.clip(t / 0.2, 0.0, 1.0)
    bump = np.sin(np.pi * np.clip(t / 0.3, 0.0, 1.0)) ** 2  # 0 -> 1 -> 0
    torso = np.deg2rad(15.0) * bump  # rearward rotation (+)
    head = np.deg2rad(40.0) * np.sin(np.pi * np.clip((t - 0.05) / 0.25, 0.0, 1.0)) ** 2
    slide = -0.02 * s**2  # whole body slides rearward a little

    names = list(_NODES)
    base = np.array([_NODES[k] for k in names])  # (nn, 2)
    upper = np.array([k not in ("ankle", "toe", "knee", "hip") for k in names])
    headish = np.array([k in ("oc", "head_cg", "head_top", "nose") for k in names])
    oc = np.array(_NODES["oc"])

    def rot(p: np.ndarray, c: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # positive = rearward (anticlockwise seen with x right, z down): x' = cx + dx cos + dz sin
        dx, dz = p[0] - c[0], p[1] - c[1]
        return c[0] + dx * np.cos(a) + dz * np.sin(a), c[1] - dx * np.sin(a) + dz * np.cos(a)

    x = np.repeat(base[None, :, 0], n, axis=0)
    z = np.repeat(base[None, :, 1], n, axis=0)
    hip = np.array(_NODES["hip"])
    for j in np.flatnonzero(upper):
        x[:, j], z[:, j] = rot(base[j], hip, torso)
    ocx, ocz = rot(oc, hip, torso)
    for j in np.flatnonzero(headish):
        px, pz = rot(base[j], hip, torso)
        dx, dz = px - ocx, pz - ocz
        a = head - torso
        x[:, j] = ocx + dx * np.cos(a) + dz * np.sin(a)
        z[:, j] = ocz - dx * np.sin(a) + dz * np.cos(a)
    x += slide[:, None]

    pulse = 40.0 * np.sin(np.pi * np.clip(t / 0.1, 0.0, 1.0)) ** 2 * (t <= 0.1)
    ch: dict[str, np.ndarray] = {
        "sled_accel_x_m_s2": pulse,
        "t1_x_m": x[:, names.index("t1sp")] - x[0, names.index("t1sp")],
        "t1_z_m": z[:, names.index("t1sp")] - z[0, names.index("t1sp")],
        "t1_rot_deg": np.rad2deg(torso),
        "t1_accel_x_m_s2": 60.0 * np.sin(2 * np.pi * t / 0.15),
        "t1_accel_z_m_s2": -20.0 * np.sin(2 * np.pi * t / 0.1),
        "head_rot_deg": np.rad2deg(head),
        "head_rel_t1_rot_deg": np.rad2deg(head - torso),
        "oc_rel_t1_x_m": -0.03 * bump,
        "oc_rel_t1_z_m": 0.005 * bump,
        "head_accel_x_m_s2": 120.0 * np.sin(2 * np.pi * t / 0.2),
        "head_accel_z_m_s2": -40.0 * np.sin(2 * np.pi * t / 0.12),
        "ic_x_m": x[:, names.index("ic")] - x[0, names.index("ic")],
        "ic_z_m": z[:, names.index("ic")] - z[0, names.index("ic")],
        "spine_elongation_m": 0.01 * bump,
        "upper_neck_fx_n": 100.0 * bump,
        "upper_neck_fz_n": 200.0 * bump,
        "upper_neck_my_nm": 10.0 * bump,
        "lower_neck_fx_n": 150.0 * bump,
        "lower_neck_fz_n": 250.0 * bump,
        "lower_neck_my_nm": 20.0 * bump,
        "seatback_force_n": 2000.0 * bump,
        "seatpan_force_n": 500.0 + 300.0 * bump,
        "pelvis_seatback_force_n": 600.0 * bump,
    }
    for i, k in enumerate((1.0, 0.85, 0.6, -0.35, -0.45), start=1):
        ch[f"ts{i}_rot_deg"] = k * np.rad2deg(torso)

    data_vars = {
        name: (("time_s",), values, {"units": _units(name), "long_name": name})
        for name, values in ch.items()
    }
    data_vars["node_x_m"] = (("time_s", "node"), x, {"units": "m", "long_name": "node x (sled frame)"})
    data_vars["node_z_m"] = (
        ("time_s", "node"),
        z,
        {"units": "m", "long_name": "node z (sled frame, down)"},
    )
    ds = xr.Dataset(
        data_vars,
        coords={"time_s": ("time_s", t, {"units": "s", "long_name": "time"}), "node": ("node", names)},
        attrs={
            "stick_edges": json.dumps(_EDGES),
            "seat_lines": json.dumps(_SEAT),
            "model_name": model_name,
            "environment_name": environment_name,
            "dt_s": 1.0 / rate_hz,
        },
    )
    return ds


EXPECTED_PNGS = ["fig11_t1.png", "fig12_head.png", "fig13_ic_spine.png", "fig15_torso.png", "pulse.png"]


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    return make_synthetic_responses()


def _assert_png(path: pathlib.Path, min_size: tuple[int, int] = (300, 200)) -> Image.Image:
    assert path.is_file() and path.stat().st_size > 0
    with Image.open(path) as im:
        assert im.format == "PNG"
        im.load()
        w, h = im.size
        assert min_size[0] <= w <= 5000 and min_size[1] <= h <= 3000
        return im.convert("RGB")


def _ink_fraction(im: Image.Image) -> float:
    """Fraction of non-white pixels (0 for a blank image)."""
    a = np.asarray(im.convert("L"))
    return float(np.mean(a < 250))


def test_write_plots_files(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    paths = write_plots(ds, tmp_path / "plots")
    assert [p.name for p in paths] == EXPECTED_PNGS
    # layout: 2x3 panels for Figs 11-12, one row of 3 for Fig. 13, one axes and a margin for Fig. 15
    aspect = {
        "fig11_t1.png": (1.5, 2.0),
        "fig12_head.png": (1.5, 2.0),
        "fig13_ic_spine.png": (2.5, 3.5),
        "fig15_torso.png": (1.8, 2.2),  # the axes and, right of it, the references (a JARI run)
        "pulse.png": (2.0, 3.0),
    }
    for p in paths:
        assert p.parent == tmp_path / "plots"
        im = _assert_png(p)
        assert _ink_fraction(im) > 0.01, f"{p.name} looks blank"
        lo, hi = aspect[p.name]
        assert lo <= im.size[0] / im.size[1] <= hi, (p.name, im.size)


def test_write_plots_with_overlays(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    other = ds.copy(deep=True)
    other["t1_x_m"] = other["t1_x_m"] * 0.8
    # a reference with only a few channels and another time base
    ref = xr.Dataset(
        {"head_rot_deg": (("time_s",), np.linspace(0.0, 30.0, 51))},
        coords={"time_s": np.linspace(0.0, 0.25, 51)},
    )
    plain = write_plots(ds, tmp_path / "plain")
    over = write_plots(ds, tmp_path / "over", overlays={"stiffer": other, "volunteer mean": ref})
    assert [p.name for p in over] == EXPECTED_PNGS
    # the overlay draws extra curves: the T1 and head figures differ from the plain ones
    for name in ("fig11_t1.png", "fig12_head.png"):
        a = np.asarray(Image.open(tmp_path / "plain" / name).convert("L"), dtype=int)
        b = np.asarray(Image.open(tmp_path / "over" / name).convert("L"), dtype=int)
        assert a.shape == b.shape
        assert np.mean(a != b) > 0.001, name
    assert len(plain) == len(over)


def test_overlay_without_time_rejected(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    bad = xr.Dataset({"t1_x_m": (("n",), np.zeros(3))})
    with pytest.raises(InputError, match="overlay 'bad'"):
        write_plots(ds, tmp_path, overlays={"bad": bad})


@pytest.mark.parametrize(
    "channel", ["t1_accel_z_m_s2", "oc_rel_t1_x_m", "ts4_rot_deg", "pelvis_seatback_force_n"]
)
def test_missing_channel_raises(ds: xr.Dataset, tmp_path: pathlib.Path, channel: str) -> None:
    broken = ds.drop_vars(channel)
    with pytest.raises(InputError, match=f"'{channel}'"):
        write_plots(broken, tmp_path)
    assert not list(tmp_path.glob("*.png")), "nothing must be written when a channel is missing"


def test_missing_channels_all_named(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    broken = ds.drop_vars(["ic_x_m", "head_rot_deg"])
    with pytest.raises(InputError) as info:
        write_plots(broken, tmp_path)
    assert "'ic_x_m'" in str(info.value) and "'head_rot_deg'" in str(info.value)


def test_required_channels_cover_layout(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    # required_plot_channels() is exactly what write_plots reads: a dataset with only those
    # channels plots, and without any one of them it is refused, naming that channel
    req = required_plot_channels()
    assert len(req) == len(set(req)) and "sled_accel_x_m_s2" in req
    files = write_plots(ds[req], tmp_path / "only")
    assert files and all(pathlib.Path(f).is_file() for f in files)
    for name in req:
        with pytest.raises(InputError, match=f"'{name}'"):
            write_plots(ds[[c for c in req if c != name]], tmp_path / name)
    assert "SAE J211" in SIGN_NOTE


def test_animation_gif(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    out = write_animation(ds, tmp_path / "motion.gif")
    assert out == tmp_path / "motion.gif"
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == 31
        w, h = im.size
        assert 150 <= w <= 1200 and 150 <= h <= 1200
        assert im.info.get("duration") == 100
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("L"), dtype=int))
    # the figure moves: the first and the middle frame differ
    assert np.mean(frames[0] != frames[15]) > 0.001
    # but the background (axes, seat) is the same: most pixels are unchanged
    assert np.mean(frames[0] != frames[15]) < 0.5


def test_animation_frame_count_options(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    out = write_animation(ds, tmp_path / "m.gif", frame_interval_s=0.05, fps=20)
    with Image.open(out) as im:
        assert im.n_frames == 7
        assert im.info.get("duration") == 50


@pytest.mark.parametrize("kwargs", [{"frame_interval_s": 0.0}, {"fps": -1}])
def test_animation_bad_options(ds: xr.Dataset, tmp_path: pathlib.Path, kwargs: dict) -> None:
    with pytest.raises(InputError):
        write_animation(ds, tmp_path / "m.gif", **kwargs)


def test_animation_upright_z_down(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    """The head (z most negative = highest) is drawn near the top of the first frame."""
    out = write_animation(ds, tmp_path / "m.gif")
    with Image.open(out) as im:
        im.seek(0)
        rgb = np.asarray(im.convert("RGB"), dtype=int)
    red = (rgb[..., 0] > 150) & (rgb[..., 1] < 110) & (rgb[..., 2] < 110)
    rows = np.flatnonzero(red.any(axis=1))
    assert rows.size, "head CG dot (red) not found"
    # the head CG is the red dot; it must be in the upper third of the image (z inverted)
    assert rows.mean() < rgb.shape[0] / 3


def _without_attr(d: xr.Dataset, name: str) -> xr.Dataset:
    d.attrs = {k: v for k, v in d.attrs.items() if k != name}
    return d


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d.drop_vars("node_x_m"), "'node_x_m'"),
        (lambda d: d.drop_vars("node_z_m"), "'node_z_m'"),
        (lambda d: _without_attr(d, "stick_edges"), "'stick_edges'"),
        (lambda d: _without_attr(d, "seat_lines"), "'seat_lines'"),
        (lambda d: d.drop_vars("node"), "'node'"),
    ],
)
def test_animation_missing_stick_data(
    ds: xr.Dataset, tmp_path: pathlib.Path, mutate, needle: str
) -> None:
    broken = mutate(ds.copy())
    with pytest.raises(InputError, match=needle):
        write_animation(broken, tmp_path / "m.gif")
    with pytest.raises(InputError, match=needle):
        write_motion_strip(broken, tmp_path / "s.png")


def test_unknown_edge_node(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    broken = ds.copy()
    broken.attrs = dict(ds.attrs, stick_edges=json.dumps([["hip", "nowhere"]]))
    with pytest.raises(InputError, match="'nowhere'"):
        write_animation(broken, tmp_path / "m.gif")


def test_bad_seat_lines(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    broken = ds.copy()
    broken.attrs = dict(ds.attrs, seat_lines=json.dumps([{"name": "x", "x_m": [0.0]}]))
    with pytest.raises(InputError, match="seat_lines"):
        write_motion_strip(broken, tmp_path / "s.png")


def test_motion_strip(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    out = write_motion_strip(ds, tmp_path / "strip.png")
    im = _assert_png(out)
    w, h = im.size
    # seven instants in a 4-column grid (2 rows) at a size where 8-pt tick labels are
    # readable when the image is shown whole: not wider than 2000 px
    assert w <= 2000 and 1.2 < w / h < 3.0, im.size
    assert _red_blobs(np.asarray(im, dtype=int)) == 7 + 1  # and the legend's head-CG entry
    one = _assert_png(write_motion_strip(ds, tmp_path / "one.png", times_s=(0.1,)), min_size=(100, 100))
    assert one.size[0] < w
    row = _assert_png(write_motion_strip(ds, tmp_path / "row.png", ncols=7))
    assert row.size[0] > 2 * row.size[1], "seven panels side by side"


def test_motion_strip_bad_ncols(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    with pytest.raises(InputError, match="ncols"):
        write_motion_strip(ds, tmp_path / "s.png", ncols=0)


def test_motion_strip_time_outside_run(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    with pytest.raises(InputError, match=r"0\.5 s"):
        write_motion_strip(ds, tmp_path / "s.png", times_s=(0.0, 0.5))
    with pytest.raises(InputError):
        write_motion_strip(ds, tmp_path / "s.png", times_s=())


def test_netcdf_roundtrip_plots(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    """The dataset as read back from responses.nc (h5netcdf) is accepted too (h5py is a
    dependency of bmh through h5netcdf[h5py]: no skip)."""
    path = tmp_path / "responses.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    with xr.open_dataset(path, engine="h5netcdf") as back:
        back.load()
    write_motion_strip(back, tmp_path / "strip.png", times_s=(0.0, 0.3))
    with Image.open(write_animation(back, tmp_path / "m.gif", frame_interval_s=0.1)) as im:
        assert im.n_frames == 4


def _red_mask(rgb: np.ndarray) -> np.ndarray:
    return (rgb[..., 0] > 150) & (rgb[..., 1] < 110) & (rgb[..., 2] < 110)


def _red_blobs(rgb: np.ndarray) -> int:
    """Number of separate head-CG dots (red blobs of more than a few pixels)."""
    from scipy import ndimage

    lab, n = ndimage.label(_red_mask(rgb))
    sizes = ndimage.sum_labels(np.ones(lab.shape), lab, index=np.arange(1, n + 1))
    return int(np.sum(sizes > 8))


def test_motion_strip_upright(ds: xr.Dataset, tmp_path: pathlib.Path) -> None:
    """Head CG dots (red) of every instant are in the upper part of a one-row strip."""
    im = _assert_png(write_motion_strip(ds, tmp_path / "strip.png", ncols=7))
    rgb = np.asarray(im, dtype=int)
    rows = np.flatnonzero(_red_mask(rgb).any(axis=1))
    assert rows.size
    assert rows.max() < rgb.shape[0] / 2
    # seven separate head dots along x, and the legend's head-CG entry right of them
    cols = np.flatnonzero(_red_mask(rgb).any(axis=0))
    groups = 1 + int(np.sum(np.diff(cols) > 5))
    assert groups == 7 + 1


def test_decimate_keeps_peaks() -> None:
    from bmh.viz.figures import _decimate

    t = np.linspace(0.0, 0.3, 3001)
    y = np.sin(2 * np.pi * t / 0.3)
    y[1234] = 5.0  # one-sample spike
    y[2222] = -7.0
    tt, yy = _decimate(t, y, max_points=600)
    assert yy.size <= 610
    assert np.all(np.diff(tt) > 0)
    assert yy.max() == 5.0 and yy.min() == -7.0
    assert tt[0] == t[0] and tt[-1] == t[-1]
    # short curves are left alone
    t2, y2 = _decimate(t[:100], y[:100], max_points=600)
    assert t2.size == 100 and np.array_equal(y2, y[:100])


def test_time_label_resolution() -> None:
    from bmh.viz.scene import _time_label

    assert _time_label(0.12, 0.01) == "t = 120 ms"
    assert _time_label(0.1205, 0.0005) == "t = 120.5 ms"
    assert _time_label(0.12005, 0.00005) == "t = 120.05 ms"


def test_motion_strip_default_times_short_run(tmp_path: pathlib.Path) -> None:
    """The default instants are clipped to a run shorter than 300 ms (no error)."""
    short = make_synthetic_responses(duration_s=0.12)
    im = _assert_png(write_motion_strip(short, tmp_path / "strip.png"))
    assert _red_blobs(np.asarray(im, dtype=int)) == 4 + 1  # 0, 50, 100 ms, the end (120 ms), legend
    # explicit times outside the run are an error
    with pytest.raises(InputError, match=r"0\.3 s"):
        write_motion_strip(short, tmp_path / "s.png", times_s=(0.0, 0.3))
