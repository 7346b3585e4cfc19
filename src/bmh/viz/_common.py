"""Helpers shared by the figure, stick-figure, animation and viewer modules.

Matplotlib is used through :class:`matplotlib.figure.Figure` and the Agg canvas only, so
no pyplot state or global backend is touched, and it is imported only when a drawing
function is called.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

SIGN_NOTE = "SAE J211: x forward, z down, + rotation = rearward/extension"
"""Caption line printed on every figure."""

_TIME = "time_s"
_MAX_LINE_POINTS = 1200  # per line, after peak-preserving decimation
_PLOT_DPI = 100
_ANIM_DPI = 80
_PNG_COMPRESS = 1  # zlib level: much faster than the default 6, files ~20 % larger
_NBINS = 5  # at most about 6 major ticks per axis
_HEAD_RGB = (214, 39, 40)
_HEAD_COLOR = (_HEAD_RGB[0] / 255, _HEAD_RGB[1] / 255, _HEAD_RGB[2] / 255)
_HEAD_CG_NAMES = frozenset({"headcg", "hcg", "cghead", "headcog", "headcm"})

_MM = 1e3  # m -> mm
_MS = 1e3  # s -> ms

def _mpl() -> tuple[Any, Any]:
    """Import matplotlib lazily; return ``(Figure, FigureCanvasAgg)``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return Figure, FigureCanvasAgg


def _agg_canvas(fig: Figure) -> FigureCanvasAgg:
    """The Agg canvas :func:`_new_figure` attached (its pixel buffer and blitting)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        raise TypeError(f"figure drawn on a {type(canvas).__name__}, expected the Agg canvas of _new_figure")
    return canvas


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

    canvas = _agg_canvas(fig)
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


def _overrides_text(ds: xr.Dataset, max_chars: int | None = None) -> str:
    """The run's overrides (attribute ``overrides``, JSON) as ``"key=value, ..."``; "none"
    without any. ``max_chars``: cut after that many characters, saying how many are left out."""
    raw = ds.attrs.get("overrides")
    try:
        items = json.loads(raw) if isinstance(raw, str) else {}
    except json.JSONDecodeError:
        items = {}
    if not isinstance(items, dict) or not items:
        return "none"
    parts = [f"{k}={json.dumps(v) if not isinstance(v, str) else v}" for k, v in items.items()]
    if max_chars is None:
        return ", ".join(parts)
    out: list[str] = []
    for k, part in enumerate(parts):
        if out and len(", ".join([*out, part])) > max_chars:
            return ", ".join(out) + f" (+{len(parts) - k} more)"
        out.append(part)
    return ", ".join(out)


def _title(ds: xr.Dataset, what: str, *, max_override_chars: int | None = 70, sep: str = " - ") -> str:
    """``"<what> - model M, seat E, pulse P, overrides: k=v"``: the variant a figure shows
    (pulse and overrides from the attributes ``pulse`` and ``overrides`` of a run); ``sep``
    between ``what`` and the rest (a figure's two-line title: a newline)."""
    model = str(ds.attrs.get("model_name", "unnamed model"))
    env = str(ds.attrs.get("environment_name", "unnamed environment"))
    out = f"{what}{sep}model {model}, seat {env}"
    if "pulse" in ds.attrs:
        out += f", pulse {ds.attrs['pulse']}"
    if "overrides" in ds.attrs:
        out += f", overrides: {_overrides_text(ds, max_override_chars)}"
    return out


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


