"""Response figures of a run (the layout of Himmetoglu et al. 2009, section 4).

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

Display units: time in ms, displacements in mm, angles in deg, accelerations in m/s^2
(the sled pulse in g). Signs are those of the dataset (SAE J211: x forward, z down,
positive rotation = rearward rotation = extension).
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh.errors import InputError
from bmh.units import G0
from bmh.viz._common import (
    _MAX_LINE_POINTS,
    _MM,
    _MS,
    _NBINS,
    _PLOT_DPI,
    _TIME,
    SIGN_NOTE,
    _new_figure,
    _require_channels,
    _save_png,
    _time_s,
    _title,
)
from bmh.viz.references import Reference, run_references

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr
    from matplotlib.axes import Axes

__all__ = ["required_plot_channels", "write_plots"]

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
    optional
        ``(channel, label)`` pairs drawn after ``channels`` when the main run has them and
        they are not identically zero (e.g. the head-restraint force of an environment
        with a head restraint; a run with attribute ``has_head_restraint`` = 0 has none).
    """

    channels: tuple[str, ...]
    ylabel: str
    scale: float = 1.0
    labels: tuple[str, ...] = ()
    trajectory: bool = False
    xlabel: str = ""
    optional: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class _FigureSpec:
    filename: str
    title: str
    nrows: int
    ncols: int
    size_in: tuple[float, float]
    panels: tuple[_Panel, ...]
    #: right margin [in]: a single-panel figure writes its references' table and legend there
    right_in: float = 0.2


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
        (10.0, 5.0),
        (
            _Panel(
                tuple(f"ts{i}_rot_deg" for i in range(1, 6)),
                "torso-segment rotation [deg]",
                labels=tuple(f"TS{i}" for i in range(1, 6)),
            ),
        ),
        right_in=3.4,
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
                optional=(("head_restraint_force_n", "head restraint"),),
            ),
        ),
    ),
)

_OVERLAY_STYLES = ("--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)))

#: where a reference (:mod:`bmh.viz.references`, by its summary path) is drawn: the channel
#: of the panel that shows it and how -- "hline" (a value of the channel: a dashed line in
#: the channel's colour), "vline" (an event time), "range" (the bounds of a plausibility
#: range, the model's peak marked when outside), "text" (a line of text in the panel)
_REF_PLACES: dict[str, tuple[tuple[str, str], ...]] = {
    **{f"torso_max_rotation_deg.TS{i}": ((f"ts{i}_rot_deg", "hline"),) for i in range(1, 6)},
    "events.max_head_retraction_s": (("oc_rel_t1_x_m", "vline"), ("head_rel_t1_rot_deg", "vline")),
    "events.pelvis_seatback_separation_s": (("seatback_force_n", "vline"), ("ts1_rot_deg", "vline")),
    "peaks.head_rel_t1_rot_deg.max": (("head_rel_t1_rot_deg", "range"),),
    "peaks.t1_x_m.min": (("t1_x_m", "range"),),
    "ramping.t1_rise_m": (("t1_z_m", "text"),),
    "pulse.peak_accel_g": (("sled_accel_x_m_s2", "hline"), ("sled_accel_x_m_s2", "text")),
    "pulse.delta_v_kmh": (("sled_accel_x_m_s2", "text"),),
    "pulse.mean_accel_g": (("sled_accel_x_m_s2", "text"),),
    **{f"peaks.{w}_neck_my_nm.{e}": ((f"{w}_neck_my_nm", "range"),) for w in ("upper", "lower") for e in ("max", "min")},
}
#: short names of the events on the figures
_EVENT_WORDS = {"events.max_head_retraction_s": "max head retraction",
                "events.pelvis_seatback_separation_s": "pelvis leaves seat back"}
#: factor from a reference's unit to the unit the figures show
_DISPLAY = {"m": (_MM, "mm"), "s": (_MS, "ms")}
_LIMIT_COLOR = "#c0392b"


def _display(ref: Reference, v: float | None) -> tuple[float | None, str]:
    factor, unit = _DISPLAY.get(ref.unit, (1.0, ref.unit))
    return (None if v is None else v * factor), unit


def _range_words(lo: float | None, hi: float | None, unit: str) -> str:
    """``"plausible 15 to 60 deg"``; one-sided: ``"plausible <= 88.1 N*m"``, ``">= -47.5"``."""
    if lo is not None and hi is not None:
        return f"plausible {_fmt(lo)} to {_fmt(hi)} {unit}"
    return f"plausible <= {_fmt(hi)} {unit}" if hi is not None else f"plausible >= {_fmt(lo)} {unit}"


def _shown(ref: Reference, v: float) -> tuple[float, str]:
    """:func:`_display` of a number that is there."""
    factor, unit = _DISPLAY.get(ref.unit, (1.0, ref.unit))
    return v * factor, unit


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3g}"


#: short names of the quantities in a panel's text (the panel's label says the rest)
_SHORT = {"pulse.delta_v_kmh": "dV", "pulse.peak_accel_g": "peak", "pulse.mean_accel_g": "mean",
          "ramping.t1_rise_m": "T1 rise in the seat back", "peaks.head_rel_t1_rot_deg.max": "peak",
          "peaks.t1_x_m.min": "largest rearward"}


def _ref_line(ref: Reference) -> str:
    """One line of a panel's reference text: reference and model value in display units."""
    name = _SHORT.get(ref.quantity, ref.name)
    if ref.kind == "range":
        lo, unit = _display(ref, ref.lower)
        hi, _ = _display(ref, ref.upper)
        m, _ = _display(ref, ref.model)
        out = f"{name}: model {_fmt(m)} {unit}, {_range_words(lo, hi, unit)}"
        return out + (" -- LIMIT CROSSED" if ref.crossed else "")
    v, unit = _display(ref, ref.value)
    m, _ = _display(ref, ref.model)
    who = ref.label.split(" (")[0]  # "paper", "volunteer"
    return f"{name}: model {_fmt(m)} {unit}, {who} {_fmt(v)} {unit}"


def _value_table(panel: _Panel, rows: dict[str, dict[int, float | None]], model: dict[int, float | None],
                 unit: str) -> str:
    """A small text table: one column per channel of ``panel``, a row per reference set and the model."""
    names = panel.labels or panel.channels
    cols = sorted({j for r in rows.values() for j in r} | set(model))
    width = max(len(k) for k in [*rows, "model"])
    head = f"{'[' + unit + ']':<{width}}" + "".join(f"{names[j]:>7}" for j in cols)
    body = [f"{label:<{width}}" + "".join(f"{_fmt(r.get(j)):>7}" for j in cols) for label, r in [*rows.items(),
                                                                                              ("model", model)]]
    return "\n".join([head, *body])


def _draw_references(ax: Axes, panel: _Panel, refs: Sequence[Reference], *, beside: bool = False) -> bool:
    """Draw the references placed on ``panel`` (``_REF_PLACES``); True if any was drawn.

    Their text goes above the axes (``beside``: right of it, in the figure's right margin)."""
    if panel.trajectory or not refs:
        return False
    lines: list[str] = []
    table: dict[str, dict[int, float | None]] = {}
    table_model: dict[int, float | None] = {}
    table_unit = ""
    drawn = False
    multi = len(panel.channels) > 1
    for ref in refs:
        for channel, how in _REF_PLACES.get(ref.quantity, ()):
            if channel not in panel.channels:
                continue
            j = panel.channels.index(channel)
            color = f"C{j % 10}" if multi else "0.25"
            drawn = True
            if how == "text":
                lines.append(_ref_line(ref))
            elif how == "hline" and ref.value is not None:
                v, unit = _shown(ref, ref.value)
                paper = ref.label.startswith("paper")
                if paper:
                    ax.axhline(v, color=color, linestyle=(0, (4, 2)), linewidth=0.9,
                               label=f"{ref.label}{' (dashed)' if multi else f': {_fmt(v)} {unit}'}"
                               if not multi or j == 0 else None)
                if multi:  # several channels: their values in a table
                    table.setdefault(ref.label, {})[j] = v
                    table_model[j] = _display(ref, ref.model)[0]
                    table_unit = unit
            elif how == "vline" and ref.value is not None:
                word = _EVENT_WORDS.get(ref.quantity, ref.name)
                v, unit = _shown(ref, ref.value)
                m, _ = _display(ref, ref.model)
                ax.axvline(v, color="0.3", linestyle=(0, (4, 2)), linewidth=0.9,
                           label=f"{ref.label}: {word} {_fmt(v)} {unit}")
                if m is not None:
                    ax.axvline(m, color=_LIMIT_COLOR, linestyle=":", linewidth=1.1,
                               label=f"model: {word} {_fmt(m)} {unit}")
                else:
                    lines.append(f"model: no {word}")
            elif how == "range":
                lo, unit = _display(ref, ref.lower)
                hi, _ = _display(ref, ref.upper)
                color = _LIMIT_COLOR if ref.crossed else "0.45"
                for k, b in enumerate((lo, hi)):
                    if b is not None:
                        ax.axhline(b, color=color, linestyle=(0, (2, 2)), linewidth=0.9,
                                   label=_range_words(lo, hi, unit) if k == 0 else None)
                m, _ = _display(ref, ref.model)
                if ref.crossed and m is not None and ref.model_time_s is not None:
                    ax.plot([ref.model_time_s * _MS], [m], marker="X", color=_LIMIT_COLOR, markersize=9,
                            linestyle="none", label=f"limit crossed: {_fmt(m)} {unit}")
                lines.append(_ref_line(ref))
    unique = list(dict.fromkeys(lines))
    text = "; ".join(unique) if len("; ".join(unique)) <= 100 else "\n".join(unique)
    if table:
        text = "\n".join(t for t in (_value_table(panel, table, table_model, table_unit), text) if t)
    if text and beside:
        ax.text(1.02, 1.0, text, transform=ax.transAxes, fontsize=7, va="top", ha="left", color="0.1",
                family="monospace")
    elif text:
        ax.text(0.0, 1.015, text, transform=ax.transAxes, fontsize=6.5, va="bottom", ha="left", color="0.1")
    return drawn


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


def _optional_present(ds: xr.Dataset, name: str) -> bool:
    """An optional channel is drawn when present and not identically zero."""
    if not _overlay_has(ds, [name]):
        return False
    if name.startswith("head_restraint") and not int(ds.attrs.get("has_head_restraint", 1)):
        return False
    return bool(np.any(np.asarray(ds[name].values) != 0.0))


def _draw_panel(
    ax: Axes,
    panel: _Panel,
    runs: Sequence[tuple[str, xr.Dataset]],
) -> None:
    """Draw one panel for the main run (first of ``runs``) and the overlays."""
    nlines = 0
    extra = [(c, lab) for c, lab in panel.optional if _optional_present(runs[0][1], c)]
    channels = (*panel.channels, *(c for c, _ in extra))
    labels = (*panel.labels, *(lab for _, lab in extra)) if panel.labels else ()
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
        multi = len(channels) > 1
        for j, ch in enumerate(channels):
            if k > 0 and not _overlay_has(run, [ch]):
                continue  # an optional channel the overlay lacks
            y = _channel(run, ch) * panel.scale
            tt, yy = _decimate(t_ms, y)
            if multi:  # colour = channel, line style = run
                color = f"C{j % 10}"
                lab = (labels[j] if labels else ch) if k == 0 else None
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
    nrows: int, ncols: int, size_in: tuple[float, float], right_in: float = 0.2
) -> list[tuple[float, float, float, float]]:
    """Axes rectangles (figure fraction) of a row-major grid with fixed margins in inches.

    Fixed margins are much faster than tight or constrained layout.
    """
    w_in, h_in = size_in
    left, right = 0.8 / w_in, 1.0 - right_in / w_in
    bottom, top = 0.75 / h_in, 1.0 - 0.7 / h_in  # room for a two-line title and a line of references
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
    summary: Mapping[str, Any] | None = None,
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
    summary
        The run's summary (``summary.json``). With it, a JARI run's figures draw the
        references of :mod:`bmh.viz.references` -- the paper's Table 4 values, the section 4
        events (89 ms, 175 ms), the pulse, the plausibility ranges -- each with the model's
        value beside it, and mark a crossed range.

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
    refs = run_references(str(ds.attrs.get("environment_name", "")), summary)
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
        rects = _grid_rects(spec.nrows, spec.ncols, spec.size_in, spec.right_in)
        for k, ax in enumerate(pool):
            _clear_axes(ax)
            ax.set_visible(k < len(spec.panels))
            if k < len(spec.panels):
                ax.set_position(rects[k])
                _draw_panel(ax, spec.panels[k], runs)
                beside = len(spec.panels) == 1 and spec.right_in > 1.0
                if (_draw_references(ax, spec.panels[k], refs, beside=beside)
                        and len(ax.get_legend_handles_labels()[0]) > 1):
                    if beside:
                        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 0.6), frameon=False)
                    else:
                        ax.legend(fontsize=6.5, loc="best", framealpha=0.8, edgecolor="0.8")
                ax.relim()
                ax.autoscale_view()
        fig.suptitle(_title(ds, spec.title, sep="\n"), fontsize=10)
        written.append(_save_png(fig, out / spec.filename))
    return written
