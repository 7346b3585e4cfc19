"""Plots and stick-figure animations of a responses dataset.

Everything here depends only on the responses dataset described in
``docs/conventions.md`` (dimension ``time_s``, one variable per channel, the stick-figure
variables ``node_x_m``/``node_z_m`` and the attributes ``stick_edges``/``seat_lines``); it
never imports the dynamics core.

The figures follow the layout of Himmetoglu et al. (2009), section 4:

========================  =====================================================
file                      content
========================  =====================================================
``fig11_t1.png``          T1 x/z displacement, rotation, x/z acceleration and the
                          T1 x-z trajectory (Fig. 11)
``fig12_head.png``        head rotation (sled, T1), OC relative to T1 x/z, head
                          x/z acceleration (Fig. 12)
``fig13_ic_spine.png``    IC x/z displacement and spine elongation (Fig. 13)
``fig15_torso.png``       rotations of the torso segments TS1..TS5 (Fig. 15(a))
``pulse.png``             sled acceleration [g] and seat contact forces
========================  =====================================================

:func:`write_animation` writes a GIF of the stick figure (Fig. 14) and
:func:`write_motion_strip` the stick figure at successive instants side by side.

Display units: time in ms, displacements in mm, angles in deg, accelerations in m/s^2
(the sled pulse in g). Signs are those of the dataset (SAE J211: x forward, z down,
positive rotation = rearward rotation = extension). Stick figures are drawn with x
forward to the right and the z axis (down) inverted so that the occupant stands upright.

Matplotlib is used through :class:`matplotlib.figure.Figure` and the Agg canvas only, so
no pyplot state or global backend is touched, and it is imported only when a function of
this module is called.
"""

from __future__ import annotations

import json
import math
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh.errors import InputError
from bmh.units import G0

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["SIGN_NOTE", "required_plot_channels", "write_animation", "write_motion_strip", "write_plots"]

SIGN_NOTE = "SAE J211: x forward, z down, + rotation = rearward/extension"
"""Caption line printed on every figure."""

_TIME = "time_s"
_MAX_LINE_POINTS = 1200  # per line, after peak-preserving decimation
_PLOT_DPI = 100
_ANIM_DPI = 80
_PNG_COMPRESS = 1  # zlib level: much faster than the default 6, files ~20 % larger
_NBINS = 5  # at most about 6 major ticks per axis
_HEAD_RGB = (214, 39, 40)
_HEAD_COLOR = tuple(c / 255 for c in _HEAD_RGB)
_HEAD_CG_NAMES = frozenset({"headcg", "hcg", "cghead", "headcog", "headcm"})

_MM = 1e3  # m -> mm
_MS = 1e3  # s -> ms


# --------------------------------------------------------------------------- layout


@dataclass(frozen=True)
class _Panel:
    """One axes of a figure.

    Parameters
    ----------
    channels
        Channels drawn as curves against time (or, for a trajectory, ``(x, z)``).
    ylabel
        Y-axis label including its unit.
    scale
        Factor from the channel's SI unit (deg for angles) to the displayed unit.
    labels
        Legend label of each channel (when there is more than one).
    trajectory
        Draw ``channels[1]`` against ``channels[0]`` (z down, inverted axis).
    xlabel
        X-axis label of a trajectory panel.
    """

    channels: tuple[str, ...]
    ylabel: str
    scale: float = 1.0
    labels: tuple[str, ...] = ()
    trajectory: bool = False
    xlabel: str = ""


@dataclass(frozen=True)
class _FigureSpec:
    filename: str
    title: str
    nrows: int
    ncols: int
    size_in: tuple[float, float]
    panels: tuple[_Panel, ...]


_ACC = "[m/s²]"

_FIGURES: tuple[_FigureSpec, ...] = (
    _FigureSpec(
        "fig11_t1.png",
        "T1 responses (Fig. 11)",
        2,
        3,
        (12.0, 7.0),
        (
            _Panel(("t1_x_m",), "T1 x displacement [mm]", _MM),
            _Panel(("t1_z_m",), "T1 z displacement [mm]", _MM),
            _Panel(("t1_rot_deg",), "T1 rotation [deg]"),
            _Panel(("t1_accel_x_m_s2",), f"T1 x acceleration {_ACC}"),
            _Panel(("t1_accel_z_m_s2",), f"T1 z acceleration {_ACC}"),
            _Panel(
                ("t1_x_m", "t1_z_m"),
                "T1 z displacement [mm] (down)",
                _MM,
                trajectory=True,
                xlabel="T1 x displacement [mm] (forward)",
            ),
        ),
    ),
    _FigureSpec(
        "fig12_head.png",
        "Head responses (Fig. 12)",
        2,
        3,
        (12.0, 7.0),
        (
            _Panel(("head_rot_deg",), "head rotation (sled) [deg]"),
            _Panel(("head_rel_t1_rot_deg",), "head rotation relative to T1 [deg]"),
            _Panel(("oc_rel_t1_x_m",), "OC x relative to T1 [mm]", _MM),
            _Panel(("oc_rel_t1_z_m",), "OC z relative to T1 [mm]", _MM),
            _Panel(("head_accel_x_m_s2",), f"head CG x acceleration {_ACC}"),
            _Panel(("head_accel_z_m_s2",), f"head CG z acceleration {_ACC}"),
        ),
    ),
    _FigureSpec(
        "fig13_ic_spine.png",
        "IC displacements and spine elongation (Fig. 13)",
        1,
        3,
        (12.0, 4.0),
        (
            _Panel(("ic_x_m",), "IC x displacement [mm]", _MM),
            _Panel(("ic_z_m",), "IC z displacement [mm]", _MM),
            _Panel(("spine_elongation_m",), "spine elongation (IC-T1) [mm]", _MM),
        ),
    ),
    _FigureSpec(
        "fig15_torso.png",
        "Torso-segment rotations (Fig. 15(a))",
        1,
        1,
        (7.0, 5.0),
        (
            _Panel(
                tuple(f"ts{i}_rot_deg" for i in range(1, 6)),
                "torso-segment rotation [deg]",
                labels=tuple(f"TS{i}" for i in range(1, 6)),
            ),
        ),
    ),
    _FigureSpec(
        "pulse.png",
        "Sled pulse and seat contact forces",
        1,
        2,
        (11.0, 4.5),
        (
            _Panel(("sled_accel_x_m_s2",), "sled x acceleration [g]", 1.0 / G0),
            _Panel(
                ("seatback_force_n", "seatpan_force_n", "pelvis_seatback_force_n"),
                "normal contact force [N]",
                labels=("seat back (total)", "seat pan", "seat back on pelvis (TS5)"),
            ),
        ),
    ),
)

_OVERLAY_STYLES = ("--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)))


def required_plot_channels() -> list[str]:
    """Channels that :func:`write_plots` needs, in figure order.

    Returns
    -------
    list of str
        Channel names (each once).
    """
    out: list[str] = []
    for spec in _FIGURES:
        for panel in spec.panels:
            out.extend(c for c in panel.channels if c not in out)
    return out


# --------------------------------------------------------------------------- helpers


def _mpl() -> tuple[Any, Any]:
    """Import matplotlib lazily; return ``(Figure, FigureCanvasAgg)``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return Figure, FigureCanvasAgg


def _new_figure(size_in: tuple[float, float], dpi: int) -> Figure:
    """Create a figure attached to its own Agg canvas (no pyplot, no global backend)."""
    figure_cls, canvas_cls = _mpl()
    fig = figure_cls(figsize=size_in, dpi=dpi)
    canvas_cls(fig)
    return fig


def _save_png(fig: Figure, path: pathlib.Path) -> pathlib.Path:
    """Draw ``fig`` on its Agg canvas and write it as an RGB PNG.

    Encoding RGB (not RGBA, the figure is opaque) at a low zlib level is about twice as
    fast as ``savefig``'s default.
    """
    from PIL import Image

    canvas = fig.canvas
    canvas.draw()
    rgba = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    rgba.convert("RGB").save(path, format="PNG", compress_level=_PNG_COMPRESS)
    return path


def _time_s(ds: xr.Dataset, what: str) -> np.ndarray:
    if _TIME not in ds.variables:
        raise InputError(f"responses dataset has no '{_TIME}' coordinate (needed for {what})")
    t = np.asarray(ds[_TIME].values, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise InputError(
            f"'{_TIME}' of the responses dataset must be 1-D and non-empty (needed for {what})"
        )
    return t


def _require_channels(ds: xr.Dataset, names: Sequence[str], what: str) -> None:
    """Raise :class:`InputError` naming every channel of ``names`` that ``ds`` lacks."""
    missing = [n for n in names if n not in ds.variables]
    if missing:
        listed = ", ".join(f"'{n}'" for n in missing)
        word = "channel" if len(missing) == 1 else "channels"
        raise InputError(f"responses dataset lacks {word} {listed} needed for {what}")
    for n in names:
        if ds[n].dims != (_TIME,):
            raise InputError(
                f"channel '{n}' must have the single dimension '{_TIME}' (needed for {what}), "
                f"got dims {ds[n].dims}"
            )


def _title(ds: xr.Dataset, what: str) -> str:
    model = str(ds.attrs.get("model_name", "unnamed model"))
    env = str(ds.attrs.get("environment_name", "unnamed environment"))
    return f"{what} - model {model}, environment {env}"


def _decimate(x: np.ndarray, *ys: np.ndarray, max_points: int = _MAX_LINE_POINTS) -> list[np.ndarray]:
    """Thin curves for plotting while keeping their peaks.

    The samples are split in buckets; each bucket keeps the samples holding the minimum
    and the maximum of the first of ``ys`` (in time order), so that no peak is lost at
    screen resolution. Nothing is done when there are at most ``max_points`` samples.

    Parameters
    ----------
    x
        Abscissa (time), 1-D.
    *ys
        Ordinates of the same length; the first one chooses the kept samples.
    max_points
        Upper bound of the returned length.

    Returns
    -------
    list of numpy.ndarray
        ``[x, *ys]`` thinned with the same indices.
    """
    n = x.size
    if n <= max_points or not ys:
        return [x, *ys]
    per_bucket = math.ceil(2 * n / max_points)
    nb = n // per_bucket
    head = nb * per_bucket
    ref = np.where(np.isfinite(ys[0]), ys[0], 0.0)
    block = ref[:head].reshape(nb, per_bucket)
    base = np.arange(nb) * per_bucket
    i_min = base + np.argmin(block, axis=1)
    i_max = base + np.argmax(block, axis=1)
    idx = np.sort(np.stack([i_min, i_max], axis=1), axis=1).ravel()
    idx = np.concatenate([[0], idx, np.arange(head, n), [n - 1]])
    idx = np.unique(idx)
    return [x[idx], *(y[idx] for y in ys)]


def _channel(ds: xr.Dataset, name: str) -> np.ndarray:
    return np.asarray(ds[name].values, dtype=float)


def _overlay_has(ds: xr.Dataset, names: Sequence[str]) -> bool:
    return _TIME in ds.variables and all(n in ds.variables and ds[n].dims == (_TIME,) for n in names)


def _draw_panel(
    ax: Axes,
    panel: _Panel,
    runs: Sequence[tuple[str, xr.Dataset]],
) -> None:
    """Draw one panel for the main run (first of ``runs``) and the overlays."""
    nlines = 0
    for k, (label, run) in enumerate(runs):
        if k > 0 and not _overlay_has(run, panel.channels):
            continue
        style = "-" if k == 0 else _OVERLAY_STYLES[(k - 1) % len(_OVERLAY_STYLES)]
        t_ms = np.asarray(run[_TIME].values, dtype=float) * _MS
        if panel.trajectory:
            x = _channel(run, panel.channels[0]) * panel.scale
            z = _channel(run, panel.channels[1]) * panel.scale
            stride = max(1, math.ceil(x.size / _MAX_LINE_POINTS))
            x, z = np.append(x[::stride], x[-1]), np.append(z[::stride], z[-1])
            color = "C0" if k == 0 else f"C{k % 10}"
            ax.plot(x, z, linestyle=style, color=color, linewidth=1.3, label=label)
            if k == 0 and x.size:
                ax.plot(x[:1], z[:1], "o", color=color, markersize=4)
            nlines += 1
            continue
        multi = len(panel.channels) > 1
        for j, ch in enumerate(panel.channels):
            y = _channel(run, ch) * panel.scale
            tt, yy = _decimate(t_ms, y)
            if multi:  # colour = channel, line style = run
                color = f"C{j % 10}"
                lab = (panel.labels[j] if panel.labels else ch) if k == 0 else None
            else:  # colour and line style = run
                color = "C0" if k == 0 else f"C{k % 10}"
                lab = label
            ax.plot(tt, yy, linestyle=style, color=color, linewidth=1.3, label=lab)
            nlines += 1
        if multi and len(runs) > 1:
            # one legend entry per run, in grey with the run's line style
            ax.plot([], [], linestyle=style, color="0.35", linewidth=1.3, label=label)
    if panel.trajectory:
        ax.yaxis.set_inverted(True)  # z is down: draw it downwards
        ax.set_xlabel(panel.xlabel)
    else:
        ax.set_xlabel("time [ms]")
        ax.axhline(0.0, color="0.6", linewidth=0.6, zorder=0)
    ax.set_ylabel(panel.ylabel)
    if nlines > 1:
        ax.legend(fontsize=7, loc="best", frameon=False)


def _grid_rects(
    nrows: int, ncols: int, size_in: tuple[float, float]
) -> list[tuple[float, float, float, float]]:
    """Axes rectangles (figure fraction) of a row-major grid with fixed margins in inches.

    Fixed margins are much faster than tight or constrained layout.
    """
    w_in, h_in = size_in
    left, right = 0.8 / w_in, 1.0 - 0.2 / w_in
    bottom, top = 0.75 / h_in, 1.0 - 0.45 / h_in
    wgap, hgap = 0.85 / w_in, 0.75 / h_in
    cw = (right - left - (ncols - 1) * wgap) / ncols
    rh = (top - bottom - (nrows - 1) * hgap) / nrows
    return [
        (left + c * (cw + wgap), top - (r + 1) * rh - r * hgap, cw, rh)
        for r in range(nrows)
        for c in range(ncols)
    ]


def _clear_axes(ax: Axes) -> None:
    """Remove the curves, legend and axis inversion of a reused axes (keep its ticks)."""
    for artist in [*ax.lines, *ax.collections, *ax.texts, *ax.patches]:
        artist.remove()
    legend = ax.get_legend()
    if legend is not None:
        legend.remove()
    ax.yaxis.set_inverted(False)
    ax.set_autoscale_on(True)


def _normalise_overlays(
    ds: xr.Dataset, overlays: Mapping[str, xr.Dataset] | None
) -> list[tuple[str, xr.Dataset]]:
    main_label = str(ds.attrs.get("model_name", "model"))
    runs: list[tuple[str, xr.Dataset]] = [(main_label, ds)]
    if overlays:
        for label, other in overlays.items():
            if _TIME not in getattr(other, "variables", {}):
                raise InputError(f"overlay '{label}' has no '{_TIME}' coordinate")
            runs.append((str(label), other))
    return runs


# --------------------------------------------------------------------------- response plots


def write_plots(
    ds: xr.Dataset,
    outdir: str | pathlib.Path,
    *,
    overlays: Mapping[str, xr.Dataset] | None = None,
) -> list[pathlib.Path]:
    """Write the response figures of a run as PNG files.

    Parameters
    ----------
    ds
        Responses dataset (schema in ``docs/conventions.md``). The channels listed by
        :func:`required_plot_channels` must be present; the attributes ``model_name``
        and ``environment_name`` name the figures.
    outdir
        Directory to write into (created if missing). The files are ``fig11_t1.png``,
        ``fig12_head.png``, ``fig13_ic_spine.png``, ``fig15_torso.png`` and ``pulse.png``;
        existing files are overwritten.
    overlays
        Optional mapping ``label -> dataset`` of other runs or reference curves drawn on
        the same axes with dashed/dotted lines. An overlay needs ``time_s`` and may hold
        any subset of the channels; panels whose channels it lacks are left without it.

    Returns
    -------
    list of pathlib.Path
        The written files, in the order above.

    Raises
    ------
    bmh.errors.InputError
        If ``ds`` lacks ``time_s`` or a needed channel (the message names every missing
        channel); nothing is written in that case.
    """
    from matplotlib.ticker import MaxNLocator

    _time_s(ds, "the response plots")
    _require_channels(ds, required_plot_channels(), "the response plots")
    runs = _normalise_overlays(ds, overlays)
    out = pathlib.Path(outdir)
    out.mkdir(parents=True, exist_ok=True)

    # One figure and one pool of axes serve all five files: creating axes and their tick
    # artists is the dominant cost of a matplotlib figure, so they are reused (moved,
    # cleared and redrawn) instead of being created again for every file.
    fig = _new_figure(_FIGURES[0].size_in, _PLOT_DPI)
    pool = [fig.add_axes((0.1, 0.1, 0.2, 0.2)) for _ in range(max(len(s.panels) for s in _FIGURES))]
    for ax in pool:
        ax.grid(True, linewidth=0.4, color="0.85")
        # a few ticks are enough to read the curves, and tick labels are the costliest
        # artists to draw
        ax.xaxis.set_major_locator(MaxNLocator(nbins=_NBINS, steps=[1, 2, 2.5, 5, 10]))
        ax.yaxis.set_major_locator(MaxNLocator(nbins=_NBINS, steps=[1, 2, 2.5, 5, 10]))
    fig.text(0.005, 0.005, f"Sign convention {SIGN_NOTE}", fontsize=7, color="0.3")
    written: list[pathlib.Path] = []
    for spec in _FIGURES:
        fig.set_size_inches(spec.size_in)
        rects = _grid_rects(spec.nrows, spec.ncols, spec.size_in)
        for k, ax in enumerate(pool):
            _clear_axes(ax)
            ax.set_visible(k < len(spec.panels))
            if k < len(spec.panels):
                ax.set_position(rects[k])
                _draw_panel(ax, spec.panels[k], runs)
                ax.relim()
                ax.autoscale_view()
        fig.suptitle(_title(ds, spec.title), fontsize=11)
        written.append(_save_png(fig, out / spec.filename))
    return written


# --------------------------------------------------------------------------- stick figure


@dataclass(frozen=True)
class _Stick:
    """Stick-figure data of a dataset, in display units (ms, mm)."""

    t_s: np.ndarray  # (nt,)
    x_mm: np.ndarray  # (nt, nnode)
    z_mm: np.ndarray  # (nt, nnode)
    edges: np.ndarray  # (nedge, 2) node indices
    seats: list[tuple[str, np.ndarray, np.ndarray]]  # (name, x_mm[2], z_mm[2])
    head: int | None  # index of the head CG node
    limits: tuple[float, float, float, float]  # x0, x1, z0, z1 (mm)


def _json_attr(ds: xr.Dataset, name: str, what: str) -> Any:
    if name not in ds.attrs:
        raise InputError(f"responses dataset lacks attribute '{name}' needed for {what}")
    raw = ds.attrs[name]
    if isinstance(raw, bytes):
        raw = raw.decode()
    if not isinstance(raw, str):
        return raw
    try:
        return json.loads(raw)
    except json.JSONDecodeError as exc:
        raise InputError(f"attribute '{name}' is not valid JSON ({exc.msg} at char {exc.pos})") from exc


def _norm_name(name: str) -> str:
    return "".join(ch for ch in name.lower() if ch.isalnum())


def _stick(ds: xr.Dataset, what: str) -> _Stick:
    """Extract and check the stick-figure data of ``ds``."""
    t = _time_s(ds, what)
    for var in ("node_x_m", "node_z_m"):
        if var not in ds.variables:
            raise InputError(f"responses dataset lacks variable '{var}' needed for {what}")
        if set(ds[var].dims) != {_TIME, "node"}:
            raise InputError(f"'{var}' must have dims ('{_TIME}', 'node'), got {ds[var].dims}")
    if "node" not in ds.coords:
        raise InputError(f"responses dataset has no 'node' coordinate (node names) needed for {what}")
    raw_nodes = np.asarray(ds["node"].values).tolist()
    nodes = [n.decode() if isinstance(n, bytes) else str(n) for n in raw_nodes]
    index = {n: i for i, n in enumerate(nodes)}
    x = np.asarray(ds["node_x_m"].transpose(_TIME, "node").values, dtype=float) * _MM
    z = np.asarray(ds["node_z_m"].transpose(_TIME, "node").values, dtype=float) * _MM

    edges_raw = _json_attr(ds, "stick_edges", what)
    if not isinstance(edges_raw, list):
        raise InputError("attribute 'stick_edges' must be a JSON list of [node_a, node_b] pairs")
    edges: list[tuple[int, int]] = []
    for pair in edges_raw:
        if not (isinstance(pair, list | tuple) and len(pair) == 2):
            raise InputError(f"attribute 'stick_edges': entry {pair!r} is not a [node_a, node_b] pair")
        for n in pair:
            if str(n) not in index:
                raise InputError(
                    f"attribute 'stick_edges' names node '{n}', which is not in the 'node' "
                    f"coordinate ({', '.join(nodes)})"
                )
        edges.append((index[str(pair[0])], index[str(pair[1])]))

    seats_raw = _json_attr(ds, "seat_lines", what)
    if not isinstance(seats_raw, list):
        raise InputError("attribute 'seat_lines' must be a JSON list of {name, x_m, z_m} objects")
    seats: list[tuple[str, np.ndarray, np.ndarray]] = []
    for k, seg in enumerate(seats_raw):
        try:
            sx = np.asarray(seg["x_m"], dtype=float) * _MM
            sz = np.asarray(seg["z_m"], dtype=float) * _MM
        except (TypeError, KeyError, ValueError) as exc:
            raise InputError(
                f"attribute 'seat_lines': entry {k} must have numeric 'x_m' and 'z_m' lists"
            ) from exc
        if sx.shape != (2,) or sz.shape != (2,):
            raise InputError(
                f"attribute 'seat_lines': entry {k} must have 2 values in 'x_m' and in 'z_m'"
            )
        seats.append((str(seg.get("name", f"seat{k}")), sx, sz))

    normed = [_norm_name(n) for n in nodes]
    head = next((i for i, n in enumerate(normed) if n in _HEAD_CG_NAMES), None)
    if head is None:
        head = next((i for i, n in enumerate(normed) if n == "head"), None)

    allx = np.concatenate([x.ravel(), *(s[1] for s in seats)])
    allz = np.concatenate([z.ravel(), *(s[2] for s in seats)])
    allx, allz = allx[np.isfinite(allx)], allz[np.isfinite(allz)]
    if allx.size == 0 or allz.size == 0:
        raise InputError(f"'node_x_m'/'node_z_m' hold no finite position (needed for {what})")
    x0, x1, z0, z1 = float(allx.min()), float(allx.max()), float(allz.min()), float(allz.max())
    pad = 0.06 * max(x1 - x0, z1 - z0, 100.0)
    limits = (x0 - pad, x1 + pad, z0 - pad, z1 + pad)
    return _Stick(t, x, z, np.asarray(edges, dtype=int).reshape(-1, 2), seats, head, limits)


def _nearest_indices(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the sample of ``t`` (sorted) nearest to each of ``times``."""
    if t.size == 1:
        return np.zeros(times.shape, dtype=int)
    i = np.clip(np.searchsorted(t, times), 1, t.size - 1)
    return np.where(np.abs(times - t[i - 1]) <= np.abs(t[i] - times), i - 1, i)


def _segments(st: _Stick, i: int, dx: float = 0.0) -> np.ndarray:
    """Line segments ``(nedge, 2, 2)`` of the stick figure at sample ``i``, shifted by ``dx``."""
    a, b = st.edges[:, 0], st.edges[:, 1]
    seg = np.empty((st.edges.shape[0], 2, 2))
    seg[:, 0, 0], seg[:, 0, 1] = st.x_mm[i, a] + dx, st.z_mm[i, a]
    seg[:, 1, 0], seg[:, 1, 1] = st.x_mm[i, b] + dx, st.z_mm[i, b]
    return seg


def _fit_box(
    limits: tuple[float, float, float, float], box_w_in: float, box_h_in: float
) -> tuple[float, float, float, float]:
    """Widen ``limits`` (x0, x1, z0, z1) about their centre to the aspect of a box.

    With the returned limits one data unit has the same length along x and z on a box of
    ``box_w_in`` x ``box_h_in`` inches (equal aspect without matplotlib moving limits).
    """
    x0, x1, z0, z1 = limits
    box_ratio = box_w_in / max(box_h_in, 1e-9)
    dx, dz = x1 - x0, z1 - z0
    if dx / dz < box_ratio:
        grow = 0.5 * (box_ratio * dz - dx)
        x0, x1 = x0 - grow, x1 + grow
    else:
        grow = 0.5 * (dx / box_ratio - dz)
        z0, z1 = z0 - grow, z1 + grow
    return x0, x1, z0, z1


def _stick_axes(
    fig: Figure, rect: tuple[float, float, float, float], limits: tuple[float, float, float, float]
) -> Axes:
    """Axes at ``rect`` with equal aspect over ``limits``, x to the right, z (down) inverted."""
    ax = fig.add_axes(rect)
    w_in, h_in = fig.get_size_inches()
    x0, x1, z0, z1 = _fit_box(limits, rect[2] * w_in, rect[3] * h_in)
    ax.set_xlim(x0, x1)
    ax.set_ylim(z1, z0)  # inverted: z (down) grows downwards on the page -> upright figure
    ax.set_aspect("equal", adjustable="box")  # the limits already fit the box: no change
    ax.set_ylabel("z [mm] (down)")
    ax.tick_params(labelsize=7)
    return ax


def _draw_seats(ax: Axes, st: _Stick, dx: float = 0.0) -> None:
    for _, sx, sz in st.seats:
        ax.plot(sx + dx, sz, color="0.6", linewidth=5, solid_capstyle="round", zorder=1)


def _stick_artists(
    ax: Axes, st: _Stick, i: int, *, animated: bool, dx: float = 0.0
) -> tuple[Any, Any, Any]:
    """Add the edges, node dots and head-CG dot of sample ``i``; return the three artists."""
    from matplotlib.collections import LineCollection

    lines = LineCollection(_segments(st, i, dx), colors="k", linewidths=1.6, zorder=3, animated=animated)
    ax.add_collection(lines, autolim=False)
    (dots,) = ax.plot(
        st.x_mm[i] + dx,
        st.z_mm[i],
        "o",
        color="k",
        markersize=2.5,
        linestyle="none",
        zorder=4,
        animated=animated,
    )
    head = None
    if st.head is not None:
        (head,) = ax.plot(
            st.x_mm[i, st.head : st.head + 1] + dx,
            st.z_mm[i, st.head : st.head + 1],
            "o",
            color=_HEAD_COLOR,
            markersize=8,
            linestyle="none",
            zorder=5,
            animated=animated,
        )
    return lines, dots, head


def _time_label(t_s: float, step_s: float) -> str:
    """``"t = 120 ms"``, with enough decimals that successive frames differ."""
    step_ms = step_s * _MS
    decimals = 0 if step_ms >= 1.0 - 1e-9 else min(6, math.ceil(-math.log10(step_ms) - 1e-9))
    return f"t = {t_s * _MS:.{decimals}f} ms"


def _gif_palette() -> Any:
    """A fixed 256-colour palette image for the animation.

    The frames contain only white, black, greys (seat, captions), the head-CG red and the
    antialiasing blends between them, so a fixed palette made of those ramps maps every
    frame faithfully and needs no per-run colour quantisation.
    """
    from PIL import Image

    red = np.array(_HEAD_RGB, dtype=float)
    cols = [np.linspace(0, 255, 160)[:, None] * np.ones(3)]  # grey ramp black -> white
    s = np.linspace(0.0, 1.0, 32)[:, None]
    cols.append(red + s * (255.0 - red))  # red -> white
    cols.append(red * (1.0 - s))  # red -> black
    cols.append(red + s * (153.0 - red))  # red -> seat grey
    pal = np.rint(np.concatenate(cols)).clip(0, 255).astype(np.uint8)
    pal = np.concatenate([pal, np.zeros((256 - pal.shape[0], 3), np.uint8)])
    img = Image.new("P", (1, 1))
    img.putpalette(pal.ravel().tolist())
    return img


def write_animation(
    ds: xr.Dataset,
    path: str | pathlib.Path,
    *,
    frame_interval_s: float = 0.01,
    fps: float = 10,
) -> pathlib.Path:
    """Write a GIF animation of the stick figure (the motion of Fig. 14).

    One frame every ``frame_interval_s`` of simulated time from the first to the last
    sample (31 frames for a 0.3 s run with the default), each showing the
    ``stick_edges`` lines, the nodes as dots, the head CG as a larger red dot (the node
    named ``head_cg``, ``head CG`` or similar, else ``head``), the seat lines in thick
    grey and the time in ms. The axis limits cover the whole motion, with equal aspect,
    x forward to the right and z (down) inverted so the figure stands upright.

    Parameters
    ----------
    ds
        Responses dataset with ``node_x_m``, ``node_z_m``, ``node`` and the attributes
        ``stick_edges`` and ``seat_lines`` (see ``docs/conventions.md``).
    path
        GIF file to write (overwritten).
    frame_interval_s
        Simulated time between frames [s]; each frame shows the nearest sample.
    fps
        Playback frames per second (GIF delays are whole multiples of 10 ms).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    bmh.errors.InputError
        If the stick-figure data are missing or inconsistent, or if ``frame_interval_s``
        or ``fps`` is not positive.

    Notes
    -----
    One figure is drawn once (axes, ticks, seat); every frame restores that background and
    draws only the moving artists (blitting on the Agg canvas), and the frames are mapped
    to a fixed palette and assembled with Pillow.
    """
    from PIL import Image

    if not (
        isinstance(frame_interval_s, int | float)
        and math.isfinite(frame_interval_s)
        and frame_interval_s > 0
    ):
        raise InputError(f"frame_interval_s must be > 0 s, got {frame_interval_s!r}")
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be > 0, got {fps!r}")
    st = _stick(ds, "the animation")
    t = st.t_s
    n_frames = int(math.floor((t[-1] - t[0]) / frame_interval_s + 1e-6)) + 1
    frame_times = t[0] + frame_interval_s * np.arange(n_frames)
    idx = _nearest_indices(t, frame_times)

    x0, x1, z0, z1 = st.limits
    box_h = 4.6
    box_w = min(max(box_h * (x1 - x0) / (z1 - z0), 2.5), 8.0)
    margin_l, margin_r, margin_b, margin_t = 0.75, 0.15, 0.55, 0.4
    size = (box_w + margin_l + margin_r, box_h + margin_b + margin_t)
    fig = _new_figure(size, _ANIM_DPI)
    rect = (margin_l / size[0], margin_b / size[1], box_w / size[0], box_h / size[1])
    ax = _stick_axes(fig, rect, st.limits)
    ax.set_xlabel("x [mm] (forward)")
    _draw_seats(ax, st)
    fig.suptitle(_title(ds, "Motion (Fig. 14)"), fontsize=8)
    fig.text(0.005, 0.005, SIGN_NOTE, fontsize=6, color="0.3")
    lines, dots, head = _stick_artists(ax, st, int(idx[0]), animated=True)
    label = ax.text(
        0.03, 0.97, "", transform=ax.transAxes, ha="left", va="top", fontsize=9, animated=True
    )
    canvas = fig.canvas
    canvas.draw()  # static background: axes, ticks, seat, titles
    background = canvas.copy_from_bbox(fig.bbox)

    palette = _gif_palette()
    images = []
    for i, tf in zip(idx.tolist(), frame_times.tolist(), strict=True):
        canvas.restore_region(background)
        lines.set_segments(_segments(st, i))
        dots.set_data(st.x_mm[i], st.z_mm[i])
        ax.draw_artist(lines)
        ax.draw_artist(dots)
        if head is not None:
            head.set_data(st.x_mm[i, st.head : st.head + 1], st.z_mm[i, st.head : st.head + 1])
            ax.draw_artist(head)
        label.set_text(_time_label(tf, frame_interval_s))
        ax.draw_artist(label)
        rgba = Image.frombuffer(
            "RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1
        )
        images.append(rgba.convert("RGB").quantize(palette=palette, dither=Image.Dither.NONE))

    out = pathlib.Path(path)
    duration_ms = max(10, int(round(100.0 / fps)) * 10)
    images[0].save(
        out,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=duration_ms,
        loop=0,
        optimize=False,
    )
    return out


_STRIP_TIMES_S: tuple[float, ...] = (0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
"""Default instants of the motion strip [s] (those of the paper's Fig. 14)."""


def write_motion_strip(
    ds: xr.Dataset,
    path: str | pathlib.Path,
    times_s: Sequence[float] = _STRIP_TIMES_S,
) -> pathlib.Path:
    """Write one PNG with the stick figure at successive instants side by side (Fig. 14).

    The instants are drawn left to right at the same scale, each with the seat, its time
    in ms above it and its own x tick labels (x forward to the right, z down on an
    inverted axis so the figure stands upright, equal aspect).

    Parameters
    ----------
    ds
        Responses dataset with the stick-figure data (see :func:`write_animation`).
    path
        PNG file to write (overwritten).
    times_s
        Instants to show [s]; each is drawn at the nearest sample. Each must lie within
        the run (half a sample of tolerance at the ends). With the default (0 to 300 ms
        every 50 ms) the instants after the end of a shorter run are left out instead, and
        the last sample is added if it is not among them.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    bmh.errors.InputError
        If the stick-figure data are missing or inconsistent, ``times_s`` is empty, or a
        time lies outside the run.
    """
    from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator

    st = _stick(ds, "the motion strip")
    times = np.asarray(list(times_s), dtype=float)
    if times.ndim != 1 or times.size == 0:
        raise InputError("times_s of the motion strip must be a non-empty list of times [s]")
    t = st.t_s
    tol = 0.5 * (float(np.median(np.diff(t))) if t.size > 1 else 0.0) + 1e-9
    if times_s is _STRIP_TIMES_S:
        times = times[(times >= t[0] - tol) & (times <= t[-1] + tol)]
        if times.size == 0 or times[-1] < t[-1] - tol:
            times = np.append(times, t[-1])
    bad = [float(v) for v in times if not (np.isfinite(v) and t[0] - tol <= v <= t[-1] + tol)]
    if bad:
        raise InputError(
            f"motion-strip time(s) {', '.join(f'{v:g} s' for v in bad)} outside the run "
            f"({t[0]:g} s to {t[-1]:g} s)"
        )
    idx = _nearest_indices(t, times)
    n = times.size

    # all instants in one axes (one set of ticks: much faster than n axes), shifted by
    # a panel pitch along x; the tick labels show each panel's own x
    x0, x1, z0, z1 = st.limits
    width = x1 - x0
    pitch = 1.08 * width
    strip = (x0, x0 + (n - 1) * pitch + width, z0, z1)
    box_h = 3.6
    box_w = box_h * (strip[1] - strip[0]) / (z1 - z0)
    margin_l, margin_r, margin_b, margin_t = 0.75, 0.15, 0.7, 0.75
    size = (box_w + margin_l + margin_r, box_h + margin_b + margin_t)
    fig = _new_figure(size, _PLOT_DPI)
    rect = (margin_l / size[0], margin_b / size[1], box_w / size[0], box_h / size[1])
    ax = _stick_axes(fig, rect, strip)
    local = [v for v in MaxNLocator(nbins=3, steps=[1, 2, 5, 10]).tick_values(x0, x1) if x0 <= v <= x1]
    ax.xaxis.set_major_locator(FixedLocator([v + k * pitch for k in range(n) for v in local]))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{_local_x(v, x0, pitch):g}"))
    ax.set_xlabel("x [mm] (forward), each instant in its own frame")
    for k, (i, tv) in enumerate(zip(idx.tolist(), times.tolist(), strict=True)):
        dx = k * pitch
        _draw_seats(ax, st, dx)
        _stick_artists(ax, st, i, animated=False, dx=dx)
        ax.text(x0 + dx + 0.5 * width, z0, f"{tv * _MS:g} ms", ha="center", va="bottom", fontsize=9)
        if k:
            ax.axvline(x0 + dx - 0.04 * width, color="0.85", linewidth=0.8, zorder=0)
    fig.suptitle(_title(ds, "Motion of the model (Fig. 14)"), fontsize=10)
    fig.text(0.005, 0.005, f"Sign convention {SIGN_NOTE}", fontsize=7, color="0.3")
    return _save_png(fig, pathlib.Path(path))


def _local_x(v: float, x0: float, pitch: float) -> float:
    """Sled-frame x of a strip abscissa ``v`` (undo the panel shift), rounded to 0.1 mm."""
    k = math.floor((v - x0) / pitch + 1e-9)
    return round(v - k * pitch, 1) + 0.0
