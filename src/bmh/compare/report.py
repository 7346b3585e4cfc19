"""``report.html`` of a seat comparison: one self-contained page (no network).

Sections, in order: the honesty notes; the seats (``id="seats-table"``) with their recliner;
the scores side by side (``id="score-table"``); per pulse, every criterion side by side
against the limits (``id="criteria-<pulse>"``, the unit of each row in its first cell and
the limits in that unit), the key curves of all seats overlaid (one inline PNG), and the
seats' outline animations side by side (``div.anim-group[data-pulse]``: one
``iframe.viewer[data-seat]`` per seat holding that seat's ``viewer.html`` of
:func:`bmh.viz.viewer.write_viewer`, and one time control for all of them:
``button.play-all``, ``input.sync`` in ms; each iframe's ``data-frame`` mirrors the frame
its page shows). ``report.html#play`` starts playing on load.
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bmh.compare.curves import CURVES, curve
from bmh.protocols.report import BAND_CSS, CSS

__all__ = ["write_compare_report"]

#: one colour per seat (the curves and the swatches of the tables)
SEAT_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2")

_CSS_MORE = """
.swatch { display: inline-block; width: 0.9em; height: 0.9em; margin-right: 0.35em; vertical-align: -0.1em; }
.anim-row { display: flex; gap: 10px; overflow-x: auto; }
.anim-row figure { margin: 0; }
.anim-row figcaption { font-weight: bold; margin-bottom: 3px; }
iframe.viewer { width: 660px; height: 660px; border: 1px solid #bbb; }
.anim-controls { display: flex; gap: 10px; align-items: center; margin: 0.4em 0; }
.anim-controls input.sync { width: 600px; }
"""


def _esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _num(v: Any, digits: int = 4) -> str:
    if v is None:
        return "&ndash;"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        if not math.isfinite(v):
            return "&ndash;"
        return f"{v:.{digits}g}"
    return _esc(v)


def _swatch(i: int) -> str:
    return f'<span class="swatch" style="background:{SEAT_COLOURS[i % len(SEAT_COLOURS)]}"></span>'


def _png(fig: Any) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return base64.b64encode(buf.getvalue()).decode("ascii")


# ------------------------------------------------------------------------------ tables
def _seats_table(doc: Mapping[str, Any]) -> list[str]:
    out = ['<h2>Seats</h2>', '<table id="seats-table">',
           "<tr><th>seat</th><th>given as</th><th>description</th><th>recliner yield moment [N m]</th>"
           "<th>recliner stiffness [N m/deg]</th><th>post-yield stiffness [N m/deg]</th></tr>"]
    for i, s in enumerate(doc["seats"]):
        rec = s["recliner"]

        def q(key: str, factor: float, rec: Mapping[str, Any] = rec) -> str:
            p = rec.get(key)
            if p is None:
                return "&ndash; (rigid back)"
            return f'{p["value_si"] * factor:.4g} <span class="small">({_esc(p["source_class"])})</span>'

        out.append(f'<tr data-seat="{_esc(s["label"])}"><td>{_swatch(i)}{_esc(s["label"])}</td>'
                   f'<td>{_esc(s["environment"])}</td><td>{_esc(s["description"])}</td>'
                   f'<td class="num">{q("yield_moment", 1.0)}</td>'
                   f'<td class="num">{q("stiffness", math.pi / 180)}</td>'
                   f'<td class="num">{q("post_yield_stiffness", math.pi / 180)}</td></tr>')
    out.append("</table>")
    return out


def _score_table(doc: Mapping[str, Any]) -> list[str]:
    labels = doc["labels"]
    head = "".join(f"<th>{_swatch(i)}{_esc(lab)}</th>" for i, lab in enumerate(labels))
    out = ['<h2>Scores</h2>', '<table id="score-table">', f"<tr><th>part</th>{head}</tr>"]
    seats = doc["seats"]
    for key in doc["pulse_keys"]:
        cells = []
        for s in seats:
            p = s["pulses"][key]
            if p.get("points") is None:
                cells.append('<td class="points">not scored</td>')
                continue
            txt = f'{p["points"]:.3f} / {p["max_points"]:g}'
            if p.get("capped"):
                txt += f' <span class="small">capped by {_esc(", ".join(p["capped_by"]))}</span>'
            cells.append(f'<td class="num points" data-points="{p["points"]}">{txt}</td>')
        out.append(f'<tr data-part="{_esc(key)}"><td>pulse {_esc(key)} [points]</td>{"".join(cells)}</tr>')
    if all("total" in s for s in seats):
        cells = []
        for s in seats:
            g = s["geometry"]
            cells.append(f'<td class="num points">{g["points"]:.3f} / {g["max_points"]:g}</td>' if g["assessed"]
                         else '<td class="points">not assessed</td>')
        out.append(f'<tr data-part="geometry"><td>static front-seat geometry [points]</td>{"".join(cells)}</tr>')
        cells = [f'<th class="num points" data-points="{s["total"]["points"]}">{s["total"]["points"]:.3f} / '
                 f'{s["total"]["max_points"]:g}</th>' for s in seats]
        out.append(f'<tr data-part="total"><th>total [points]</th>{"".join(cells)}</tr>')
    out.append("</table>")
    return out


def _limit_cells(row: Mapping[str, Any]) -> str:
    if "hpl" in row or "lpl" in row or "capping_limit" in row:
        th = row.get("thresholds")
        edges = ", ".join(f"{x:g}" for x in th[1:3]) if th else "&ndash;"
        return (f'<td class="num">{_num(row.get("hpl"))}</td><td class="num">{edges}</td>'
                f'<td class="num">{_num(row.get("lpl"))}</td><td class="num">{_num(row.get("capping_limit"))}</td>')
    if "limit" in row:
        return f'<td colspan="4">limit {row["limit"]:g} ({_esc(row.get("limit_source", ""))})</td>'
    if "thresholds" in row:
        return (f'<td colspan="4">{_esc(", ".join(f"{x:g}" for x in row["thresholds"]))} '
                f'{_esc(row.get("threshold_unit", ""))} ({_esc(row.get("threshold_status", ""))})</td>')
    return '<td colspan="4">no limit</td>'


def _value_cell(v: Any, colour: str | None) -> str:
    if colour:
        fg = "#fff" if colour in ("brown", "red", "green") else "#000"
        return (f'<td class="num band" data-colour="{_esc(colour)}" style="background:{BAND_CSS.get(colour, "#ddd")};'
                f'color:{fg}">{_num(v)}</td>')
    return f'<td class="num">{_num(v)}</td>'


def _criteria_table(doc: Mapping[str, Any], key: str) -> list[str]:
    labels = doc["labels"]
    head = "".join(f"<th>{_swatch(i)}{_esc(lab)}</th>" for i, lab in enumerate(labels))
    out = [f'<table class="criteria" id="criteria-{_esc(key)}">',
           f"<tr><th>criterion [unit]</th><th>HPL</th><th>band edges</th><th>LPL</th><th>capping</th>{head}</tr>"]
    sb_note = ('<td colspan="4">no limit here (Euro NCAP limits it at Rear-High: the seatback_rotation row)</td>'
               if "seatback_rotation" in doc["criteria"][key] or doc["protocol"] == "euroncap-whiplash"
               else '<td colspan="4">no limit</td>')
    for name, row in doc["criteria"][key].items():
        cells = "".join(_value_cell(row["values"][lab], (row.get("colours") or {}).get(lab)) for lab in labels)
        out.append(f'<tr data-criterion="{_esc(name)}"><td>{_esc(name)} [{_esc(row.get("unit") or "")}]</td>'
                   f"{_limit_cells(row) if name != 'seatback_rotation_max' else sb_note}"
                   f"{cells}</tr>")
    seats = doc["seats"]
    hrc = []
    stops = []
    for s in seats:
        p = s["pulses"][key]
        a, b = p.get("head_restraint_contact_start_s"), p.get("head_restraint_contact_end_s")
        hrc.append(f'<td class="num">{a * 1e3:.1f}&ndash;{b * 1e3:.1f}</td>' if a is not None and b is not None
                   else "<td>no contact</td>")
        es = p.get("end_stops_reached") or []
        stops.append("<td>" + (_esc(", ".join(f'{e["joint"]} {e["t_s"] * 1e3:.0f}' for e in es)) if es else "none") + "</td>")
    out.append(f'<tr data-criterion="head_restraint_contact"><td>head-restraint contact [ms]</td>'
               f'<td colspan="4">start&ndash;end</td>{"".join(hrc)}</tr>')
    arts = []
    for s in seats:
        a = s["pulses"][key].get("end_stop_artefacts") or []
        arts.append("<td>" + (_esc(", ".join(f'{x["criterion"]} ({x["joint"]} {x["dt_ms"]:+.1f})' for x in a))
                              if a else "none") + "</td>")
    out.append('<tr data-criterion="end_stop_artefacts"><td>possible model artefacts [criterion (limb, ms from its '
               'end stop)]</td><td colspan="4">a criterion peaking within a few ms of a limb reaching its end '
               f'stop: the limb\'s stop impact, not the seat, may set it</td>{"".join(arts)}</tr>')
    out.append(f'<tr data-criterion="end_stops"><td>end stops reached [joint, first time in ms]</td>'
               f'<td colspan="4">an end-stop impact drives sharp peaks of T1 acceleration, NIC and neck loads</td>'
               f'{"".join(stops)}</tr>')
    out.append("</table>")
    return out


# ------------------------------------------------------------------------------ curves
def _figure(results: Mapping[str, Any], key: str, ncap_key: str | None, test: Any = None) -> str:
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    table = None
    if ncap_key is not None:
        from bmh.protocols import euroncap_whiplash as ew

        table = ew.load_limits()["pulses"][ncap_key]["criteria"]
    fig = Figure(figsize=(12, 8.4))
    axes = fig.subplots(3, 3, sharex=True)
    for ax, (title, unit, channel, cfc, lim_key) in zip(axes.ravel(), CURVES, strict=True):
        for i, (lab, r) in enumerate(results.items()):
            ds = r.responses[key]
            t_ms = np.asarray(ds["time_s"].values, dtype=float) * 1e3
            ax.plot(t_ms, curve(ds, channel, cfc), color=SEAT_COLOURS[i % len(SEAT_COLOURS)], lw=1.2, label=lab)
        if test is not None:
            from bmh.compare.test_data import test_curve

            tc = test_curve(test, channel, cfc)
            if tc is not None:
                ax.plot(tc[0] * 1e3, tc[1], color="k", ls="--", lw=1.2, label=f"test {test.test_number}")
        if table is not None and lim_key is not None and lim_key in table and table[lim_key].capping is not None:
            ax.axhline(table[lim_key].capping, color="#e6194b", ls="--", lw=1.0, label="capping")
            if lim_key == "lower_neck_fx_abs":
                ax.axhline(-table[lim_key].capping, color="#e6194b", ls="--", lw=1.0)
        ax.set_title(f"{title} [{unit}]", fontsize=9)
        ax.yaxis.set_major_locator(MaxNLocator(5))
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[2]:
        ax.set_xlabel("time [ms]", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"pulse {key}: every seat overlaid" + ("; dashed red = Euro NCAP capping limit" if table else ""),
                 fontsize=9)
    fig.subplots_adjust(left=0.06, right=0.99, top=0.93, bottom=0.07, wspace=0.22, hspace=0.3)
    return _png(fig)


# -------------------------------------------------------------------------- animations
def _animations(doc: Mapping[str, Any], results: Mapping[str, Any], key: str, root: Path, single: bool) -> list[str]:
    t_end = 0.0
    figs = []
    for i, (lab, r) in enumerate(results.items()):
        path = root / lab / "viewer.html" if single else root / lab / key / "viewer.html"
        page = path.read_text(encoding="utf-8")
        t_end = max(t_end, float(r.responses[key]["time_s"].values[-1]) * 1e3)
        figs.append(f'<figure><figcaption>{_swatch(i)}{_esc(lab)}</figcaption>'
                    f'<iframe class="viewer" data-seat="{_esc(lab)}" title="{_esc(lab)}, pulse {_esc(key)}" '
                    f'srcdoc="{html.escape(page, quote=True)}"></iframe></figure>')
    return [f'<div class="anim-group" data-pulse="{_esc(key)}" data-t-ms="0">',
            '<div class="anim-controls"><button type="button" class="play-all">play all</button>'
            f'<input class="sync" type="range" min="0" max="{t_end:.1f}" step="0.5" value="0" '
            f'aria-label="time of every seat, pulse {_esc(key)}">'
            '<span class="sync-time">t = 0.0 ms</span>'
            '<span class="small">one time for every seat; each animation also has its own slider</span></div>',
            '<div class="anim-row">', *figs, "</div></div>"]


_SCRIPT = r"""<script>
"use strict";
(function () {
  document.querySelectorAll(".anim-group").forEach(function (g) {
    const frames = Array.from(g.querySelectorAll("iframe.viewer"));
    const sync = g.querySelector("input.sync"), label = g.querySelector(".sync-time");
    const btn = g.querySelector("button.play-all");
    function times(f) {
      if (!f._bmhT) {
        const d = f.contentDocument, el = d && d.getElementById("bmh-data");
        if (!el) return null;
        f._bmhT = JSON.parse(el.textContent).frames.t_ms;
      }
      return f._bmhT;
    }
    function setTime(t) {
      label.textContent = "t = " + t.toFixed(1) + " ms";
      g.dataset.tMs = t.toFixed(1);
      frames.forEach(function (f) {
        const ts = times(f);
        if (!ts) return;
        let k = 0;
        while (k + 1 < ts.length && ts[k + 1] <= t + 1e-9) k++;
        const s = f.contentDocument.getElementById("slider");
        s.value = k;
        s.dispatchEvent(new Event("input", {bubbles: true}));
        f.dataset.frame = f.contentDocument.body.dataset.frame;  // the frame that seat's page shows
      });
    }
    sync.addEventListener("input", function () { setTime(+sync.value); });
    let timer = null;
    btn.addEventListener("click", function () {
      if (timer) { clearInterval(timer); timer = null; btn.textContent = "play all"; return; }
      if (+sync.value >= +sync.max) sync.value = 0;
      btn.textContent = "pause";
      timer = setInterval(function () {
        const t = Math.min(+sync.value + 2, +sync.max);
        sync.value = t;
        setTime(t);
        if (t >= +sync.max) { clearInterval(timer); timer = null; btn.textContent = "play all"; }
      }, 40);
    });
    if (location.hash === "#play") btn.click();  // report.html#play starts every animation
  });
})();
</script>"""


# ------------------------------------------------------------------------------- page
def _rating_table(doc: Mapping[str, Any]) -> list[str]:
    t = doc["test"]
    labels = doc["labels"]
    head = "".join(f"<th>{_swatch(i)}{_esc(lab)}</th>" for i, lab in enumerate(labels))
    out = [f'<h3>ISO/TS 18571 rating against test {_esc(t["test_number"])}</h3>',
           f'<p class="small">Test folder {_esc(t["folder"])}, pulse {_esc(t["pulse"])}. Reference = the test, '
           "comparison = each seat's simulation, on their common time span, both filtered with the curve's CFC. "
           "Overall rating R = 0.4 corridor + 0.2 (phase + magnitude + slope), 1 = identical. Channels used "
           "(ISO-MME code, unit in the file): "
           + _esc(", ".join(f'{n} = {c["code"]} [{c["unit_in_file"]}]' for n, c in t["channels"].items()))
           + (f'; not used: {_esc(", ".join(t["not_used"]))}' if t["not_used"] else "") + ".</p>",
           '<table id="rating-table">', f"<tr><th>channel</th>{head}</tr>"]
    for ch in t["channels"]:
        cells = []
        for lab in labels:
            r = t["ratings"][lab].get(ch)
            if r is None or r.get("overall") is None:
                cells.append(f'<td>{_esc((r or {}).get("reason", "not rated"))}</td>')
            else:
                cells.append(f'<td class="num" data-overall="{r["overall"]:.6f}"><b>{r["overall"]:.3f}</b> '
                             f'<span class="small">Z {r["corridor"]:.2f} E<sub>P</sub> {r["phase"]:.2f} '
                             f'E<sub>M</sub> {r["magnitude"]:.2f} E<sub>S</sub> {r["slope"]:.2f}</span></td>')
        out.append(f'<tr data-channel="{_esc(ch)}"><td>{_esc(ch)}</td>{"".join(cells)}</tr>')
    out.append("</table>")
    return out


def write_compare_report(path: Path, doc: Mapping[str, Any], results: Mapping[str, Any], root: Path,
                         test: Any = None) -> Path:
    """Write the comparison page ``path`` from ``doc`` (compare.json), the seats' results
    (:class:`bmh.compare.runner.SeatResult` by label, with their responses), ``root``, the
    folder holding each seat's ``viewer.html`` files, and the test overlaid (a
    :class:`bmh.compare.test_data.TestData`, or None)."""
    single = doc["pulse"] is not None
    est = "".join(f"<li>{_esc(e)}</li>" for e in doc["estimates"])
    body = [
        f'<p class="notice" id="occupant-note"><b>{_esc(doc["occupant"]["note"])}</b></p>',
        (f'<p class="notice" id="estimates-note">Estimates in this assessment:</p><ul>{est}</ul>' if est else ""),
        f"<h1>Seat comparison: {_esc(doc['what'])}</h1>",
        f'<p>Occupant model <b>{_esc(doc["occupant"]["model"])}</b> in every seat'
        + (f', overrides {_esc(doc["overrides"])}' if doc["overrides"] else "")
        + (f'; pulse file {_esc(doc["pulse"]["file"])}' if single else "")
        + (". The pulse is not a Euro NCAP pulse: criterion values only, no limits." if single and not doc["pulse"]["euroncap_pulse"] else ".")
        + " Each seat's own results are in <code>seats/&lt;seat&gt;/</code>.</p>",
    ]
    body += _seats_table(doc)
    body += _score_table(doc)
    for key in doc["pulse_keys"]:
        ncap = doc["pulse"]["euroncap_pulse"] if single else (key if doc["protocol"] == "euroncap-whiplash" else None)
        body.append(f'<h2 id="pulse-{_esc(key)}">Pulse {_esc(key)}: criteria side by side</h2>')
        body += _criteria_table(doc, key)
        body.append(f"<h3>Key curves, pulse {_esc(key)}</h3>")
        with_test = test if doc.get("test") and doc["test"]["pulse"] == key else None
        body.append(f'<img alt="curves {_esc(key)}" src="data:image/png;base64,{_figure(results, key, ncap, with_test)}">')
        if with_test is not None:
            body += _rating_table(doc)
        body.append(f"<h3>Outline animations, pulse {_esc(key)}</h3>")
        body += _animations(doc, results, key, root, single)
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>Seat comparison - bmh</title><style>{CSS}{_CSS_MORE}</style></head><body>\n"
            + "\n".join(b for b in body if b) + "\n" + _SCRIPT + "\n</body></html>\n")
    path.write_text(page, encoding="utf-8")
    return path
