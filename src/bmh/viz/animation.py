"""GIF animation of the occupant and seat (the motion of Fig. 14)."""

from __future__ import annotations

import math
import pathlib
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh.errors import InputError
from bmh.viz._common import _ANIM_DPI, _HEAD_COLOR, SIGN_NOTE, _agg_canvas, _new_figure, _title
from bmh.viz.scene import _nearest_indices, _time_label, scene
from bmh.viz.stick import CAPTION, SceneArtists, legend_handles, stick_axes

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr

__all__ = ["write_animation"]


def _palette() -> Any:
    """A fixed 256-colour palette for the animation.

    The frames hold white, black, greys (axes, text, grid), the drawing's own colours
    (:mod:`bmh.viz.stick`) and the antialiasing blends of each of them towards white, so a
    palette made of those ramps maps every frame faithfully and needs no per-run colour
    quantisation (and keeps each drawing colour exact, whatever the run).
    """
    from matplotlib.colors import to_rgb
    from PIL import Image

    from bmh.viz import stick

    base: list[str | tuple[float, float, float]] = [stick._BODY_FILL, stick._BODY_EDGE, stick._FAR_FILL, stick._FAR_EDGE, stick._NECK_FILL,
            stick._SURF, stick._SEAT_DEFAULT, stick._SEAT_EDGE, *stick._SEAT_FILL.values(), "#5d6d7e",
            "#1b2631", _HEAD_COLOR]
    rgb = [np.array(to_rgb(c)) * 255.0 for c in dict.fromkeys(base)]
    cols = [np.linspace(0, 255, 64)[:, None] * np.ones(3)]  # grey ramp black -> white
    steps = (256 - 64) // len(rgb)
    s = np.linspace(0.0, 1.0, steps, endpoint=False)[:, None]
    cols += [c + s * (255.0 - c) for c in rgb]  # each colour -> white
    pal = np.rint(np.concatenate(cols)).clip(0, 255).astype(np.uint8)[:256]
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
    """Write a GIF animation of the occupant (the motion of Fig. 14).

    One frame every ``frame_interval_s`` of simulated time from the first to the last
    sample (31 frames for a 0.3 s run with the default), each showing the body outlines,
    contact surfaces, labelled landmarks, the head CG as a red dot (the node named
    ``head_cg``, ``head CG`` or similar, else ``head``), the seat parts (the seat back
    turning when the dataset has ``seatback_rot_deg``) and the time in ms. Datasets
    without outlines are drawn as a stick figure. The axis limits cover the whole motion,
    with equal aspect, x forward to the right and z (down) inverted so the figure stands
    upright.

    Parameters
    ----------
    ds
        Responses dataset with ``node_x_m``, ``node_z_m``, ``node`` and the attributes
        ``stick_edges`` and ``seat_lines`` (see :mod:`bmh.viz.scene`).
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
    One figure is drawn once (axes, ticks, legend); every frame restores that background
    and draws only the moving artists (blitting on the Agg canvas), and the frames are
    mapped to a fixed palette of the drawing's colours and assembled with Pillow.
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
    sc = scene(ds, "the animation")
    t = sc.t_s
    n_frames = math.floor((t[-1] - t[0]) / frame_interval_s + 1e-6) + 1
    frame_times = t[0] + frame_interval_s * np.arange(n_frames)
    idx = _nearest_indices(t, frame_times)

    x0, x1, z0, z1 = sc.limits
    box_h = 5.6
    box_w = min(max(box_h * (x1 - x0) / (z1 - z0), 3.0), 9.0)
    margin_l, margin_r, margin_b, margin_t = 0.8, 0.2, 1.0, 0.45
    size = (box_w + margin_l + margin_r, box_h + margin_b + margin_t)
    fig = _new_figure(size, _ANIM_DPI)
    rect = (margin_l / size[0], margin_b / size[1], box_w / size[0], box_h / size[1])
    ax = stick_axes(fig, rect, sc.limits, labelsize=8)
    ax.grid(True, linewidth=0.4, color="0.9", zorder=0)
    ax.set_xlabel("x [mm] (forward)", fontsize=8)
    ax.set_ylabel("z [mm] (down)", fontsize=8)
    ax.legend(handles=legend_handles(sc), loc="upper right", fontsize=6.5, frameon=True, framealpha=0.9)
    fig.suptitle(_title(ds, "Motion (Fig. 14)"), fontsize=8)
    fig.text(0.01, 0.035, "\n".join(_wrap(CAPTION, 95)), fontsize=6, color="0.3", va="bottom")
    fig.text(0.01, 0.008, SIGN_NOTE, fontsize=6, color="0.3")
    art = SceneArtists(ax, sc, int(idx[0]), animated=True)
    label = ax.text(0.03, 0.97, "", transform=ax.transAxes, ha="left", va="top", fontsize=9, animated=True)
    canvas = _agg_canvas(fig)
    canvas.draw()  # static background: axes, ticks, legend, titles
    background = canvas.copy_from_bbox(fig.bbox)

    frames = []
    for i, tf in zip(idx.tolist(), frame_times.tolist(), strict=True):
        canvas.restore_region(background)
        art.update(i)
        for a in art.artists():
            ax.draw_artist(a)
        label.set_text(_time_label(tf, frame_interval_s))
        ax.draw_artist(label)
        rgba = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        frames.append(rgba.convert("RGB"))
    palette = _palette()
    images = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]

    out = pathlib.Path(path)
    duration_ms = max(10, round(100.0 / fps) * 10)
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


def _wrap(text: str, width: int) -> list[str]:
    import textwrap

    return textwrap.wrap(text, width)
