"""``report.html`` of a protocol run: one self-contained HTML file (images inline as PNG).

Sections: the honesty notes (first lines), the score table (``id="score-table"``), per
pulse the criteria against their limits with the colour bands, time histories with the
limits drawn, and the stick-figure strip.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bmh.errors import BmhError
from bmh.protocols import euroncap_whiplash as ew
from bmh.protocols.registry import get_protocol, resolve
from bmh.signal import cfc_filter, sample_interval_s
from bmh.units import G0

BAND_CSS = {"green": "#3cb44b", "yellow": "#ffe119", "orange": "#f58231", "brown": "#9a6324",
            "red": "#e6194b", None: "#dddddd"}
_FIG_DPI = 80

CSS = """
body { font-family: sans-serif; margin: 1.5em; max-width: 1200px; color: #222; }
.notice { border-left: 6px solid #e6194b; background: #fff4f4; padding: 0.6em 1em; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em 0; }
th, td { border: 1px solid #bbb; padding: 3px 8px; text-align: left; font-size: 0.92em; }
th { background: #eee; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
td.band { font-weight: bold; }
img { max-width: 100%; }
.small { font-size: 0.85em; color: #555; }
"""


def _esc(x: Any) -> str:
    return html.escape(str(x))


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "&ndash;"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v:.{digits}g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.3e}"
    return _esc(v)


#: the colour of a criterion at or above its capping limit whose band would say otherwise
#: (a coupled pair: T1 acceleration caps only together with T-HRC): never a passing colour
CAPPING_REACHED_CSS = "repeating-linear-gradient(135deg, #e6194b 0 6px, #f7b2c0 6px 12px)"


def _band_td(colour: str | None, text: str | None = None, *, capped: bool = False) -> str:
    """The colour cell of a criterion. ``capped`` (the value is at or above its capping
    limit): red, or -- when the band colour is another one (a coupled pair that caps only
    together) -- red hatching with the words "capping limit reached", never the passing colour."""
    if capped and colour != "red":
        words = "capping limit reached" + (f" (band alone: {colour})" if colour else "")
        return (f'<td class="band capping" data-colour="capping" data-band="{_esc(colour or "")}" '
                f'style="background:{CAPPING_REACHED_CSS};color:#000">'
                f'<span style="background:#fff;padding:0 3px">{_esc(words)}</span></td>')
    fg = "#fff" if colour in ("brown", "red", "green") else "#000"
    return (f'<td class="band" data-colour="{_esc(colour or "")}" style="background:'
            f'{BAND_CSS.get(colour, "#ddd")};color:{fg}">{_esc(text or colour or "not assessed")}</td>')


def _png(fig: Any) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_FIG_DPI)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _img(b64: str, alt: str) -> str:
    return f'<img alt="{_esc(alt)}" src="data:image/png;base64,{b64}">'


# ---------------------------------------------------------------------------------------
# time histories
# ---------------------------------------------------------------------------------------
def _filtered(ds: Any, name: str, cfc: int) -> np.ndarray:
    t = ds["time_s"].values
    return cfc_filter(np.asarray(ds[name].values, dtype=float), 1.0 / sample_interval_s(t), cfc)


def _nic_t(ds: Any) -> np.ndarray:
    t = ds["time_s"].values
    a_rel = _filtered(ds, "t1_accel_x_m_s2", 60) - _filtered(ds, "head_accel_x_m_s2", 60)
    v = np.concatenate([[0.0], np.cumsum(0.5 * (a_rel[1:] + a_rel[:-1]) * np.diff(t))])
    return 0.2 * a_rel + v ** 2


def _nkm_t(ds: Any) -> np.ndarray:
    fx = _filtered(ds, "upper_neck_fx_n", 1000)
    my = _filtered(ds, "upper_neck_my_nm", 600)
    return np.abs(fx) / 845.0 + np.abs(my) / np.where(my > 0, 88.1, 47.5)


def _fast_ticks(ax: Any, t_ms: np.ndarray) -> None:
    """Few, fixed ticks: tick layout is most of matplotlib's drawing time."""
    from matplotlib.ticker import FixedLocator, MaxNLocator

    step = 50.0 if t_ms[-1] > 150 else 25.0
    ax.xaxis.set_major_locator(FixedLocator(np.arange(0.0, t_ms[-1] + 1e-9, step).tolist()))
    ax.yaxis.set_major_locator(MaxNLocator(4))
    ax.tick_params(labelsize=8)


def _bands(ax: Any, lim: ew.Limit | None, scale: float = 1.0) -> None:
    """Shade the colour bands (HPL..LPL thirds) and draw the capping limit."""
    if lim is None:
        return
    if lim.scored:
        edges = [float(e) * scale for e in lim.thresholds()]
        lo_, hi_ = ax.get_ylim()
        top = max(hi_, edges[-1] * 1.05)
        prev = min(lo_, 0.0)
        for e, colour in zip([*edges, top], ["green", "yellow", "orange", "brown", "red"],
                             strict=True):
            ax.axhspan(prev, e, color=BAND_CSS[colour], alpha=0.18, lw=0)
            prev = e
    if lim.capping is not None:
        ax.axhline(lim.capping * scale, color="#e6194b", ls="--", lw=1.2, label="capping")


def _figure_euroncap(ds: Any, key: str, win: Mapping[str, Any]) -> str:
    from matplotlib.figure import Figure

    table = ew.load_limits()["pulses"][key]["criteria"]
    t_ms = ds["time_s"].values * 1e3
    panels = [
        ("NIC [m$^2$/s$^2$]", _nic_t(ds), table["NIC"], 1.0),
        ("Nkm [1]", _nkm_t(ds), table["Nkm"], 1.0),
        ("upper neck Fx [N]", _filtered(ds, "upper_neck_fx_n", 1000), table["upper_neck_fx_pos"], 1.0),
        ("upper neck Fz [N] (+ tension)", _filtered(ds, "upper_neck_fz_n", 1000), table["upper_neck_fz"], 1.0),
        ("T1 x-acceleration [g]", _filtered(ds, "t1_accel_x_m_s2", 60) / G0, table["t1_accel_x"], 1.0),
        ("upper neck My [N m] (+ flexion)", _filtered(ds, "upper_neck_my_nm", 600), table["upper_neck_my_flex"], 1.0),
    ]
    fig = Figure(figsize=(11, 6.2))
    axes = fig.subplots(2, 3, sharex=True)
    for ax, (label, y, lim, sc) in zip(axes.ravel(), panels, strict=True):
        ax.plot(t_ms, y, color="k", lw=1.2)
        if label.startswith("upper neck My"):
            ax.axhline(-table["upper_neck_my_ext"].capping, color="#e6194b", ls="--", lw=1.2)
        _bands(ax, lim, sc)
        if win.get("end_s") is not None:
            ax.axvline(win["end_s"] * 1e3, color="#4363d8", ls=":", lw=1.2, label="T-HRC(end)")
        if win.get("start_s") is not None:
            ax.axvline(win["start_s"] * 1e3, color="#4363d8", ls="-.", lw=1.0, label="T-HRC(start)")
        ax.set_title(label, fontsize=9)
        _fast_ticks(ax, t_ms)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [ms]", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{key}: time histories; shaded = colour bands (HPL..LPL thirds), dashed red = "
                 "capping, blue = head-restraint contact", fontsize=9)
    # fixed margins: tight_layout costs more than the drawing itself
    fig.subplots_adjust(left=0.06, right=0.99, top=0.91, bottom=0.08, wspace=0.22, hspace=0.28)
    return _png(fig)


def _figure_values(ds: Any, proto: str, win: Mapping[str, Any]) -> str:
    """The time histories of a values-only protocol (``proto``: ``iiwpg`` or ``fmvss``)."""
    from matplotlib.figure import Figure

    t_ms = ds["time_s"].values * 1e3
    if proto == "iiwpg":
        panels = [("T1 x-acceleration [g]", _filtered(ds, "t1_accel_x_m_s2", 60) / G0, [9.5]),
                  ("upper neck Fx [N]", _filtered(ds, "upper_neck_fx_n", 1000), [340.0, 730.0]),
                  ("upper neck Fz [N] (+ tension)", _filtered(ds, "upper_neck_fz_n", 1000), [475.0, 1130.0])]
        note = "dotted grey = UNVERIFIED thresholds (recollections)"
    else:
        ax_ = _filtered(ds, "head_accel_x_m_s2", 1000)
        az_ = _filtered(ds, "head_accel_z_m_s2", 1000)
        panels = [("head rotation rel. T1 [deg] (+ rearward)",
                   _filtered(ds, "head_rel_t1_rot_deg", 180), [12.0]),
                  ("resultant head acceleration [g] (HIC15 input)", np.hypot(ax_, az_) / G0, [])]
        note = "dashed red = FMVSS 202a limit"
    fig = Figure(figsize=(11, 3.4))
    axes = fig.subplots(1, len(panels))
    for ax, (label, y, limits) in zip(np.atleast_1d(axes), panels, strict=True):
        ax.plot(t_ms, y, color="k", lw=1.2)
        for v in limits:
            if proto == "iiwpg":
                ax.axhline(v, color="0.5", ls=":", lw=1.4)
            else:
                ax.axhline(v, color="#e6194b", ls="--", lw=1.2)
        if win.get("start_s") is not None:
            ax.axvline(win["start_s"] * 1e3, color="#4363d8", ls="-.", lw=1.0)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("time [ms]", fontsize=8)
        _fast_ticks(ax, t_ms)
        ax.grid(alpha=0.3)
    fig.suptitle(note, fontsize=9)
    fig.subplots_adjust(left=0.06, right=0.99, top=0.86, bottom=0.15, wspace=0.22)
    return _png(fig)


def _strip(ds: Any, path: Path) -> str | None:
    from bmh import plots

    try:
        plots.write_motion_strip(ds, path)
    except BmhError as exc:  # a missing stick figure must not lose the score
        return f"stick figure not drawn: {exc}"
    return base64.b64encode(path.read_bytes()).decode("ascii")


# ---------------------------------------------------------------------------------------
# HTML
# ---------------------------------------------------------------------------------------
def _score_table(score: Mapping[str, Any]) -> list[str]:
    out = ['<h2>Score</h2>', '<table id="score-table">',
           ("<tr><th>part</th><th>points</th><th>max points</th><th>capped</th>"
            "<th>band score before capping</th><th>remarks</th></tr>")]
    for key, p in score["pulses"].items():
        remark = p["head_restraint_contact"]["message"]
        if p.get("capped"):
            remark += "; capped by " + ", ".join(p["capped_by"])
        out.append(f'<tr data-part="{_esc(key)}"><td>{_esc(p["pulse"]["name"])} ({_esc(key)})</td>'
                   f'<td class="num points">{p["points"]:.4f}</td><td class="num">{p["max_points"]:g}</td>'
                   f'<td>{_fmt(p["capped"])}</td><td class="num">{p["neck_score_pct"]:.1f} %</td>'
                   f'<td>{_esc(remark)}</td></tr>')
    geo = score["geometry"]
    if geo["assessed"]:
        for seat, g in geo["seats"].items():
            out.append(f'<tr data-part="geometry-{_esc(seat)}"><td>static geometry, {_esc(seat.replace("_", " "))}</td>'
                       f'<td class="num points">{g["points"]:.4f}</td><td class="num">{g["max_points"]:g}</td>'
                       f'<td>&ndash;</td><td class="num">{g["score_pct"]:.1f} %</td><td>backset {geo["backset_mm"]:.1f} mm, effective height '
                       f'{geo["effective_height_mm"]:.1f} mm</td></tr>')
    else:
        out.append('<tr data-part="geometry"><td>static front-seat geometry</td>'
                   '<td class="num points">not assessed</td><td class="num">1</td><td>&ndash;</td><td>&ndash;</td>'
                   f'<td>{_esc(geo["reason"])}</td></tr>')
    tot = score["total"]
    out.append(f'<tr data-part="total"><th>total (front seat)</th><th class="num points">{tot["points"]:.4f}</th>'
               f'<th class="num">{tot["max_points"]:g}</th><th></th><th></th>'
               f'<th>not assessed: {_esc(", ".join(tot["not_assessed"]))}</th></tr>')
    out.append("</table>")
    return out


def _criteria_table(key: str, p: Mapping[str, Any]) -> list[str]:
    out = [f'<table class="criteria" id="criteria-{_esc(key)}">',
           ("<tr><th>criterion</th><th>value</th><th>unit</th><th>HPL</th><th>band edges</th>"
            "<th>LPL</th><th>capping</th><th>colour</th><th>score %</th><th>capped</th>"
            "<th>definition / notes</th></tr>")]
    for k, c in p["criteria"].items():
        th = c.get("thresholds")
        edges = ", ".join(f"{x:g}" for x in th[1:3]) if th else "&ndash;"
        notes = _esc(c.get("definition", ""))
        if c.get("note"):
            notes += f'<br><span class="small">{_esc(c["note"])}</span>'
        colour_text = c["colour"] if c["value"] is not None or c["colour"] else None
        out.append(f'<tr data-criterion="{_esc(k)}"><td>{_esc(k)}</td>'
                   f'<td class="num">{_fmt(c["value"], 4)}</td><td>{_esc(c["unit"])}</td>'
                   f'<td class="num">{_fmt(c["hpl"], 6)}</td><td class="num">{edges}</td>'
                   f'<td class="num">{_fmt(c["lpl"], 6)}</td><td class="num">{_fmt(c["capping_limit"], 6)}</td>'
                   f'{_band_td(c["colour"], colour_text, capped=bool(c["capped"]))}'
                   f'<td class="num">{_fmt(c["score_pct"])}</td>'
                   f'<td>{_fmt(c["capped"])}</td><td>{notes}</td></tr>')
    out.append("</table>")
    return out


def _values_table(key: str, p: Mapping[str, Any]) -> list[str]:
    out = [f'<table class="criteria" id="criteria-{_esc(key)}">',
           ("<tr><th>criterion</th><th>value</th><th>unit</th><th>limit / thresholds</th>"
            "<th>status</th><th>verdict</th><th>definition / notes</th></tr>")]
    for k, c in p["criteria"].items():
        if "limit" in c:
            lim, status = f'{c["limit"]:g}', _esc(c["limit_source"])
        elif "thresholds" in c:
            lim = ", ".join(f"{x:g}" for x in c["thresholds"]) + f' {_esc(c["threshold_unit"])}'
            status = _esc(c["threshold_status"])
        else:
            lim, status = "&ndash;", "no threshold"
        notes = _esc(c.get("definition", "")) + (f'<br><span class="small">{_esc(c["note"])}</span>'
                                                 if c.get("note") else "")
        out.append(f'<tr data-criterion="{_esc(k)}"><td>{_esc(k)}</td><td class="num">{_fmt(c["value"], 4)}</td>'
                   f'<td>{_esc(c["unit"])}</td><td>{lim}</td><td>{status}</td>'
                   f'<td>{_esc(c.get("verdict") or "no verdict")}</td><td>{notes}</td></tr>')
    out.append("</table>")
    return out


def write_report(path: Path, score: Mapping[str, Any], responses: Mapping[str, Any],
                 windows: Mapping[str, Any], run_root: Path) -> Path:
    """Write ``report.html`` for ``score`` (the score.json object); ``responses`` and
    ``windows`` per pulse key; the motion strips are written to ``run_root/<key>/motion.png``."""
    proto = get_protocol(score["protocol"])
    est = "".join(f"<li>{_esc(e)}</li>" for e in score["estimates"])
    body = [
        f'<p class="notice" id="occupant-note"><b>{_esc(score["occupant"]["note"])}</b></p>',
        f'<p class="notice" id="estimates-note">Estimates in this assessment:</p><ul>{est}</ul>',
        f"<h1>{_esc(score['title'])}</h1>",
        f'<p>Occupant model <b>{_esc(score["occupant"]["model"])}</b>, environment '
        f'<b>{_esc(score["environment"])}</b>'
        + (f', overrides {_esc(score["overrides"])}' if score["overrides"] else "") + ".</p>",
    ]
    if proto.report_head is not None:
        body += resolve(proto.report_head)(score)
    for key, p in score["pulses"].items():
        sled = p["pulse"]["sled"]
        body.append(f'<h2 id="pulse-{_esc(key)}">Pulse {_esc(key)}: {_esc(p["pulse"]["name"])}</h2>')
        body.append(f'<p>Sled: dV {sled["delta_v_kmh"]:.2f} km/h, peak {sled["peak_accel_g"]:.2f} g, '
                    f'mean {sled["mean_accel_g"]:.2f} g, duration {sled["duration_s"] * 1e3:.1f} ms '
                    f'({"built-in estimated pulse" if p["pulse"]["builtin"] else "user pulse " + _esc(p["pulse"]["file"])}). '
                    f'<b>{_esc(p["head_restraint_contact"]["message"].capitalize())}</b> '
                    f'({_esc(p["head_restraint_contact"]["source"])}).'
                    + (f' Points <b>{p["points"]:.4f}</b> of {p["max_points"]:g}' +
                       (" (capped)" if p["capped"] else "") + "." if p.get("points") is not None else "")
                    + "</p>")
        stops = p.get("end_stops_reached") or []
        body.append("<p>" + ("End stops reached (first time beyond the joint's range of motion): " + ", ".join(
            f'{_esc(e["joint"])} {e["t_s"] * 1e3:.1f} ms' for e in stops) + "; an end-stop impact shows as a "
            "sharp peak in T1 acceleration, NIC and neck shear." if stops else
            "No joint reaches its end stop.") + "</p>")
        if p.get("seatback_rotation_max_deg") is not None:  # every pulse (the limit: Rear-High only)
            body.append(f'<p id="seatback-rotation-{_esc(key)}">Largest seat-back rotation from its initial '
                        f'angle: <b>{p["seatback_rotation_max_deg"]:.1f} deg</b>.</p>')
        arts = p.get("end_stop_artefacts") or []
        if arts:
            body.append('<p class="notice artefact" id="artefacts-' + _esc(key) + '"><b>Possible model artefacts:</b> '
                        + ", ".join(f'{_esc(a["criterion"])} peaks at {a["t_s"] * 1e3:.1f} ms, {a["dt_ms"]:+.1f} ms from '
                                    f'the {_esc(a["joint"])} reaching its {_esc(a["side"])} end stop' for a in arts)
                        + ". A limb's stop impact, not the seat, may set these peaks (the occupant model's limbs "
                        "have end stops: stiff at the elbow and knee, soft tissue at the shoulder); read their points "
                        "with care.</p>")
        ds = responses[key]
        win = windows[key]
        body += resolve(proto.report_pulse)(key, p, ds, win)
        strip = _strip(ds, run_root / key / "motion.png")
        if strip is not None and strip.startswith("stick figure not drawn"):
            body.append(f"<p>{_esc(strip)}</p>")
        elif strip is not None:
            body.append(f"<h3>Stick figure, pulse {_esc(key)}</h3>" + _img(strip, f"stick figure {key}"))
    doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
           f"<title>{_esc(score['title'])} - bmh</title><style>{CSS}</style></head><body>\n"
           + "\n".join(body) + "\n</body></html>\n")
    path.write_text(doc, encoding="utf-8")
    return path


def head_euroncap(score: Mapping[str, Any]) -> list[str]:
    """Euro NCAP: the score table, how it is scored, and the static geometry."""
    body = _score_table(score)
    body.append(f'<p class="small">Limits: {_esc(score["limits_source"])}. Colour bands: '
                "thirds of LPL&minus;HPL, closed on the left, open on the right; green 100 %, "
                "yellow 80 %, orange 40 %, brown 20 %, red 0 %; a pulse scores the mean of the "
                "NIC, Fx(+) and Fz scores (the band score before capping) &times; 1.5 points, 0 if any criterion reaches its "
                "capping limit (T1 acceleration and T-HRC start only together). Sign "
                "conventions: docs/protocols.md.</p>")
    geo = score["geometry"]
    if geo["assessed"]:
        body.append("<h3>Static front-seat geometry (per seat)</h3>")
        body += _criteria_table("geometry", geo["seats"]["driver"])
        body.append('<p class="small">' + _esc("; ".join(geo["assumptions"])) + "</p>")
    return body


def pulse_euroncap(key: str, p: Mapping[str, Any], ds: Any, win: Mapping[str, Any]) -> list[str]:
    """Euro NCAP, one pulse: its criteria against the colour bands and their time histories."""
    return [*_criteria_table(key, p), _img(_figure_euroncap(ds, key, win), f"time histories {key}")]


def pulse_iiwpg(key: str, p: Mapping[str, Any], ds: Any, win: Mapping[str, Any]) -> list[str]:
    """IIHS/IIWPG, one pulse: the values (unverified thresholds) and their time histories."""
    return [*_values_table(key, p), _img(_figure_values(ds, "iiwpg", win), f"time histories {key}")]


def pulse_fmvss(key: str, p: Mapping[str, Any], ds: Any, win: Mapping[str, Any]) -> list[str]:
    """FMVSS 202a, one pulse: the values against the limits and their time histories."""
    return [*_values_table(key, p), _img(_figure_values(ds, "fmvss", win), f"time histories {key}")]


__all__ = ["head_euroncap", "pulse_euroncap", "pulse_fmvss", "pulse_iiwpg", "write_report"]
