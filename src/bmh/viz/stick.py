"""The occupant and seat drawn at one instant (Fig. 14 style), and the motion strip.

Bodies are drawn as outlines (:mod:`bmh.viz.geometry`): torso segments with their contact
surfaces (orange), the neck, the head contour, limbs with thickness; landmarks labelled;
seat parts as solids. The arms are a lighter layer: in 3-D they hang beside the torso and
the seat back, and the sagittal projection draws them over it. Contact surfaces are drawn
undeformed, so where they overlap a seat part the overlap is the contact law's
penetration (tissue, clothing and shoe compression), not a drawing error.

x forward to the right, z (down) on an inverted axis so that the occupant stands upright,
equal aspect.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh.errors import InputError
from bmh.viz._common import (
    _HEAD_COLOR,
    _MS,
    _PLOT_DPI,
    SIGN_NOTE,
    _new_figure,
    _save_png,
    _title,
)
from bmh.viz.scene import Scene, _nearest_indices, scene

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["CAPTION", "SceneArtists", "write_motion_strip"]

CAPTION = (
    "Sagittal projection. Arms (lighter) are beside the torso and seat back in 3-D. Contact surfaces "
    "(orange) are drawn undeformed: an overlap with a seat part is the contact penetration."
)

_BODY_FILL = "#d5dfe9"
_BODY_EDGE = "#2c3e50"
_FAR_FILL = "#eef1f4"
_NECK_FILL = "#c3d0dc"
_FAR_EDGE = "#a9b4bf"
_SURF = "#e67e00"
_SEAT_FILL = {"head_restraint": "#6f6f6f", "floor": "#d0d0d0"}
_SEAT_DEFAULT = "#a6a6a6"
_SEAT_EDGE = "#505050"
# label offsets (points) and alignment of the landmarks, by label
_LABEL_POS: dict[str, tuple[float, float, str]] = {
    "T1": (-5.0, 3.0, "right"),
    "OC": (6.0, -7.0, "left"),
    "head CG": (7.0, 3.0, "left"),
    "IC": (-5.0, 3.0, "right"),
    "hip (H-point)": (5.0, -10.0, "left"),
}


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


def stick_axes(
    fig: Figure, rect: tuple[float, float, float, float], limits: tuple[float, float, float, float],
    *, labelsize: float = 8,
) -> Axes:
    """Axes at ``rect`` with equal aspect over ``limits``, x to the right, z (down) inverted."""
    from matplotlib.ticker import MaxNLocator

    ax = fig.add_axes(rect)
    w_in, h_in = fig.get_size_inches()
    x0, x1, z0, z1 = _fit_box(limits, rect[2] * w_in, rect[3] * h_in)
    ax.set_xlim(x0, x1)
    ax.set_ylim(z1, z0)  # inverted: z (down) grows downwards on the page -> upright figure
    ax.set_aspect("equal", adjustable="box")  # the limits already fit the box: no change
    ax.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 5, 10]))
    ax.yaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 5, 10]))
    ax.tick_params(labelsize=labelsize)
    return ax


class SceneArtists:
    """The artists of one instant of a scene; :meth:`update` moves them to another sample.

    Parameters
    ----------
    ax
        Axes to draw on (see :func:`stick_axes`).
    sc
        The scene.
    i
        Sample index.
    animated
        Create the artists animated (for blitting: drawn only by ``ax.draw_artist``).
    offset
        ``(dx, dz)`` shift of the drawing in data units [mm] (panels of one axes).
    labels
        Label the landmarks.
    """

    def __init__(self, ax: Axes, sc: Scene, i: int, *, animated: bool,
                 offset: tuple[float, float] = (0.0, 0.0), labels: bool = True) -> None:
        from matplotlib.collections import LineCollection, PolyCollection
        from matplotlib.transforms import Affine2D

        self.ax, self.sc = ax, sc
        tr = Affine2D().translate(*offset) + ax.transData
        kw: dict[str, Any] = {"animated": animated, "transform": tr}
        seat_pts = sc.seat_points(i)
        self._poly_idx = [k for k, p in enumerate(sc.seats) if p.kind == "polygon"]
        self._line_idx = [k for k, p in enumerate(sc.seats) if p.kind == "line"]
        self.seat_poly = PolyCollection(
            [seat_pts[k] for k in self._poly_idx],
            facecolors=[_SEAT_FILL.get(sc.seats[k].role, _SEAT_DEFAULT) for k in self._poly_idx],
            edgecolors=_SEAT_EDGE, linewidths=0.8, zorder=1, **kw)
        self.seat_line = LineCollection(
            [seat_pts[k] for k in self._line_idx],
            colors=[_SEAT_FILL.get(sc.seats[k].role, _SEAT_DEFAULT) for k in self._line_idx],
            linewidths=5, capstyle="round", zorder=1, **kw)
        self._far = [c for c in sc.shapes if c.layer == "far"]
        order = {"limb": 0, "neck": 1, "torso": 2, "head": 3}
        self._near = sorted((c for c in sc.shapes if c.layer != "far"), key=lambda c: order.get(c.kind, 0))
        self.far = PolyCollection(sc.carried(self._far, i), facecolors=_FAR_FILL, edgecolors=_FAR_EDGE,
                                  linewidths=0.8, alpha=0.85, zorder=2, **kw)
        near_edge = [_NECK_FILL if c.kind == "neck" else _BODY_EDGE for c in self._near]
        near_fill = [_NECK_FILL if c.kind == "neck" else _BODY_FILL for c in self._near]
        self.near = PolyCollection(sc.carried(self._near, i), facecolors=near_fill, edgecolors=near_edge,
                                   linewidths=1.0, zorder=3, **kw)
        self.surf = LineCollection(sc.carried(sc.surfaces, i), colors=_SURF, linewidths=2.4,
                                   capstyle="butt", zorder=4, **kw)
        plain = not sc.shapes  # no outlines: the stick figure is the drawing
        self.bones = LineCollection(list(sc.segments(i)), colors="k" if plain else "#5d6d7e",
                                    linewidths=1.6 if plain else 0.7, zorder=5, **kw)
        (self.dots,) = ax.plot([], [], "o", color="k", markersize=2.5,
                               linestyle="none", zorder=6, **kw)
        self.head = None
        if sc.head is not None:
            (self.head,) = ax.plot([], [], "o", color=_HEAD_COLOR, markersize=7, linestyle="none", zorder=7, **kw)
        # landmark labels as text outlines in one path collection offset to the nodes:
        # drawn like any other collection (no glyph rendering per frame of the animation)
        self.labels = None
        self._label_nodes = [n for _, n in sc.landmarks] if labels else []
        if self._label_nodes:
            from matplotlib.collections import PathCollection
            from matplotlib.textpath import TextPath

            paths = []
            for lab, _n in sc.landmarks:
                ox, oy, ha = _LABEL_POS.get(lab, (5.0, 3.0, "left"))
                tp = TextPath((0.0, 0.0), lab, size=7.0)
                ext = tp.get_extents()
                dx = ox - (ext.x1 if ha == "right" else ext.x0)
                paths.append(tp.transformed(Affine2D().translate(dx, oy - 0.5 * (ext.y0 + ext.y1))))
            self.labels = PathCollection(paths, offsets=np.zeros((len(paths), 2)), offset_transform=tr,
                                         transform=Affine2D().scale(ax.figure.dpi / 72.0),
                                         facecolors="#1b2631", edgecolors="none", zorder=8, animated=animated)
        for a in (self.seat_poly, self.seat_line, self.far, self.near, self.surf, self.bones, self.labels):
            if a is not None:
                ax.add_collection(a, autolim=False)
        self.update(i)

    def artists(self) -> list[Any]:
        """Artists in drawing order."""
        out = [self.seat_poly, self.seat_line, self.far, self.near, self.surf, self.bones, self.dots]
        if self.head is not None:
            out.append(self.head)
        return out + ([self.labels] if self.labels is not None else [])

    def update(self, i: int) -> None:
        """Move every artist to sample ``i``."""
        sc = self.sc
        if sc.seat_rot_rad is not None:
            pts = sc.seat_points(i)
            self.seat_poly.set_verts([pts[k] for k in self._poly_idx])
            self.seat_line.set_segments([pts[k] for k in self._line_idx])
        self.far.set_verts(sc.carried(self._far, i))
        self.near.set_verts(sc.carried(self._near, i))
        self.surf.set_segments(sc.carried(sc.surfaces, i))
        self.bones.set_segments(list(sc.segments(i)))
        if sc.shapes:
            idx = [n for _, n in sc.landmarks if n != sc.head]
            self.dots.set_data(sc.x_mm[i, idx], sc.z_mm[i, idx])
        else:
            self.dots.set_data(sc.x_mm[i], sc.z_mm[i])
        if self.head is not None and sc.head is not None:
            h = sc.head
            self.head.set_data(sc.x_mm[i, h : h + 1], sc.z_mm[i, h : h + 1])
        if self.labels is not None:
            k = self._label_nodes
            self.labels.set_offsets(np.column_stack([sc.x_mm[i, k], sc.z_mm[i, k]]))


def legend_handles(sc: Scene) -> list[Any]:
    """Legend entries of the drawing elements present in ``sc``."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    out: list[Any] = []
    if sc.shapes:
        out.append(Patch(facecolor=_BODY_FILL, edgecolor=_BODY_EDGE, label="body segment (display outline)"))
        if any(c.layer == "far" for c in sc.shapes):
            out.append(Patch(facecolor=_FAR_FILL, edgecolor=_FAR_EDGE, label="arm (beside torso and seat back)"))
    if sc.surfaces:
        out.append(Line2D([], [], color=_SURF, linewidth=2.4, label="contact surface (undeformed)"))
    roles = []
    for p in sc.seats:
        if p.role not in roles:
            roles.append(p.role)
    for r in roles:
        moving = any(p.role == r and p.frame == "seat_back" for p in sc.seats) and sc.seat_rot_rad is not None
        frozen = any(p.role == r and p.frame not in ("sled", "seat_back") for p in sc.seats)
        note = " (turns with the seat back)" if moving else " (drawn at its t = 0 position)" if frozen else ""
        out.append(Patch(facecolor=_SEAT_FILL.get(r, _SEAT_DEFAULT), edgecolor=_SEAT_EDGE,
                         label=r.replace("_", " ") + note))
    if sc.head is not None:
        out.append(Line2D([], [], color=_HEAD_COLOR, marker="o", linestyle="none", label="head CG"))
    return out


_STRIP_TIMES_S: tuple[float, ...] = (0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
"""Default instants of the motion strip [s] (those of the paper's Fig. 14)."""


def write_motion_strip(
    ds: xr.Dataset,
    path: str | pathlib.Path,
    times_s: Sequence[float] = _STRIP_TIMES_S,
    *,
    ncols: int = 4,
) -> pathlib.Path:
    """Write one PNG with the occupant at successive instants (Fig. 14).

    The instants are drawn left to right, top to bottom, at the same scale, each in its own
    panel with its time in ms and its own tick labels; the first panel labels the landmarks,
    a free panel (or the space beside the last row) holds the legend.

    Parameters
    ----------
    ds
        Responses dataset with the stick-figure data (see :mod:`bmh.viz.scene`).
    path
        PNG file to write (overwritten).
    times_s
        Instants to show [s]; each is drawn at the nearest sample. Each must lie within
        the run (half a sample of tolerance at the ends). With the default (0 to 300 ms
        every 50 ms) the instants after the end of a shorter run are left out instead, and
        the last sample is added if it is not among them.
    ncols
        Panels per row.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    bmh.errors.InputError
        If the stick-figure data are missing or inconsistent, ``times_s`` is empty, a
        time lies outside the run, or ``ncols`` < 1.
    """
    sc = scene(ds, "the motion strip")
    if not (isinstance(ncols, int) and ncols >= 1):
        raise InputError(f"ncols of the motion strip must be an integer >= 1, got {ncols!r}")
    times = np.asarray(list(times_s), dtype=float)
    if times.ndim != 1 or times.size == 0:
        raise InputError("times_s of the motion strip must be a non-empty list of times [s]")
    t = sc.t_s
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
    cols = min(ncols, n)
    rows = math.ceil(n / cols)

    # all panels in one axes (one set of ticks: much faster than one axes per panel),
    # shifted by a panel pitch; the tick labels show each panel's own x and z, which are
    # the same for every column / row (shared axes)
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle
    from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator

    x0, x1, z0, z1 = sc.limits
    wx, wz = x1 - x0, z1 - z0
    px, pz = 1.1 * wx, 1.13 * wz  # panel pitch [mm]
    cells = cols + (0 if rows * cols > n else 1)  # a free cell, else a column, for the legend
    grid = (x0, x0 + (cells - 1) * px + wx, z0, z0 + (rows - 1) * pz + wz)
    box_h = 3.3 * rows + 0.45 * (rows - 1)
    box_w = box_h * (grid[1] - grid[0]) / (grid[3] - grid[2])
    margin_l, margin_r, margin_b, margin_t = 0.75, 0.2, 1.0, 0.65
    size = (box_w + margin_l + margin_r, box_h + margin_b + margin_t)
    fig = _new_figure(size, _PLOT_DPI)
    rect = (margin_l / size[0], margin_b / size[1], box_w / size[0], box_h / size[1])
    m = 0.004 * (grid[1] - grid[0])
    ax = stick_axes(fig, rect, (grid[0] - m, grid[1] + m, grid[2] - m, grid[3] + m))
    for side in ("top", "right", "left", "bottom"):
        ax.spines[side].set_visible(False)
    loc = MaxNLocator(nbins=4, steps=[1, 2, 5, 10])
    xt = [v for v in loc.tick_values(x0, x1) if x0 <= v <= x1]
    zt = [v for v in loc.tick_values(z0, z1) if z0 <= v <= z1]
    last_row = n - (rows - 1) * cols  # panels in the bottom row: x tick labels only under them
    ax.xaxis.set_major_locator(FixedLocator([v + c * px for c in range(last_row) for v in xt]))
    ax.yaxis.set_major_locator(FixedLocator([v + r * pz for r in range(rows) for v in zt]))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{_local(v, x0, px):g}"))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{_local(v, z0, pz):g}"))
    ax.tick_params(length=3)
    ax.set_xlabel("x [mm] (forward), each panel in the sled frame", fontsize=8)
    ax.set_ylabel("z [mm] (down)", fontsize=8)
    grid_lines = []
    for k, (i, tv) in enumerate(zip(idx.tolist(), times.tolist(), strict=True)):
        r, c = divmod(k, cols)
        dx, dz = c * px, r * pz
        ax.add_patch(Rectangle((x0 + dx, z0 + dz), wx, wz, fill=False, edgecolor="0.35", linewidth=0.8, zorder=0))
        grid_lines += [[(v + dx, z0 + dz), (v + dx, z1 + dz)] for v in xt]
        grid_lines += [[(x0 + dx, v + dz), (x1 + dx, v + dz)] for v in zt]
        SceneArtists(ax, sc, i, animated=False, offset=(dx, dz), labels=(k == 0))
        ax.text(x0 + dx + 0.5 * wx, z0 + dz - 0.012 * wz, f"{tv * _MS:g} ms", ha="center", va="bottom", fontsize=10)
    ax.add_collection(LineCollection(grid_lines, colors="0.9", linewidths=0.4, zorder=0), autolim=False)
    # legend in the first free cell (or a column to the right of the last row)
    r, c = divmod(n, cols) if rows * cols > n else (rows - 1, cols)
    lx, lz = x0 + c * px, z0 + r * pz  # top-left corner of the legend cell (data units)
    fx, fz = fig.transFigure.inverted().transform(ax.transData.transform((lx, lz)))
    fig.legend(handles=legend_handles(sc), loc="upper left", fontsize=8, frameon=False,
               bbox_to_anchor=(fx, fz))
    fig.suptitle(_title(ds, "Motion of the model (Fig. 14)"), fontsize=11)
    fig.text(0.005, 0.03, CAPTION, fontsize=8, color="0.25")
    fig.text(0.005, 0.008, f"Sign convention {SIGN_NOTE}; positions in the sled frame",
             fontsize=7, color="0.3")
    return _save_png(fig, pathlib.Path(path))


def _local(v: float, v0: float, pitch: float) -> float:
    """Panel coordinate of a grid abscissa/ordinate ``v`` (undo the panel shift), 0.1 mm."""
    k = math.floor((v - v0) / pitch + 1e-9)
    return round(v - k * pitch, 1) + 0.0
