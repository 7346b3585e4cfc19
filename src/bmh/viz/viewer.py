"""``viewer.html``: one self-contained page with a time slider (no server, no network).

The page holds its data as JSON (the scene of :mod:`bmh.viz.scene` at up to
``max_frames`` instants, and the main response curves thinned to ``max_points`` samples
with their peaks kept) and draws with inline SVG and JavaScript: moving the slider (or
pressing *play*) moves the occupant, the seat parts and a cursor on every curve together;
the values at the cursor are printed beside each curve. Nothing is loaded from anywhere.

Elements a test (or a user's script) can read: ``#slider`` (``input type=range``, value =
frame index), ``#time`` (``"t = 120.0 ms"``), ``#head-cg`` (SVG circle; ``cx``/``cy`` =
head CG x/z in mm), ``line.cursor`` (one per chart; ``x1`` = cursor abscissa in the
chart's pixels, ``data-t-ms`` = its time), ``body[data-frame]``, ``line.ref`` (a reference
value or event drawn on a chart; ``data-label``, ``data-crossed``), ``#references`` (the
table of reference values beside the model's: a JARI run, :mod:`bmh.viz.references`).
"""

from __future__ import annotations

import json
import math
import pathlib
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh.errors import InputError
from bmh.viz._common import _MM, _MS, SIGN_NOTE, _title
from bmh.viz.figures import _REF_PLACES, _decimate, _display, _fmt, _range_words
from bmh.viz.references import Reference, run_references
from bmh.viz.scene import scene, scene_json
from bmh.viz.stick import CAPTION

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr

__all__ = ["VIEWER_CHARTS", "write_viewer"]

#: charts of the viewer: (title, unit, [(channel, label, factor to the unit)]); a chart is
#: shown when at least one of its channels is in the dataset (the head-restraint and
#: seat-back charts only when not identically zero: environments without those parts
#: write zeros)
VIEWER_CHARTS: tuple[tuple[str, str, tuple[tuple[str, str, float], ...]], ...] = (
    ("head rotation relative to T1", "deg", (("head_rel_t1_rot_deg", "head rel. T1", 1.0),)),
    ("OC x relative to T1 (retraction < 0)", "mm", (("oc_rel_t1_x_m", "OC rel. T1 x", _MM),)),
    ("T1 x displacement", "mm", (("t1_x_m", "T1 x", _MM),)),
    ("x accelerations (NIC inputs)", "m/s²",
     (("head_accel_x_m_s2", "head CG x", 1.0), ("t1_accel_x_m_s2", "T1 x", 1.0))),
    ("upper neck forces", "N", (("upper_neck_fx_n", "Fx", 1.0), ("upper_neck_fz_n", "Fz (+ tension)", 1.0))),
    ("neck moments", "N·m", (("upper_neck_my_nm", "upper My", 1.0), ("lower_neck_my_nm", "lower My", 1.0))),
    ("head-restraint force", "N", (("head_restraint_force_n", "head restraint", 1.0),)),
    ("seat-back rotation (+ rearward)", "deg", (("seatback_rot_deg", "seat back", 1.0),)),
    ("seat contact forces", "N", (("seatback_force_n", "seat back", 1.0), ("seatpan_force_n", "seat pan", 1.0))),
)


_IF_NONZERO = frozenset({"head_restraint_force_n", "seatback_rot_deg"})


def _round(a: np.ndarray, decimals: int) -> list:
    return np.round(np.asarray(a, dtype=float), decimals).tolist()


def _chart_refs(channels: list[str], refs: list[Reference]) -> list[dict[str, Any]]:
    """The reference lines of a chart showing ``channels`` (display units: ms, mm, deg, g)."""
    out: list[dict[str, Any]] = []
    for ref in refs:
        for channel, how in _REF_PLACES.get(ref.quantity, ()):
            if channel not in channels or how == "text":
                continue
            if how == "range":
                lo, unit = _display(ref, ref.lower)
                hi, _ = _display(ref, ref.upper)
                for v in (lo, hi):
                    if v is not None:
                        out.append({"kind": "h", "value": v, "crossed": ref.crossed,
                                    "label": _range_words(lo, hi, unit)})
            elif ref.value is not None and ref.label.startswith("paper"):
                v, unit = _display(ref, ref.value)
                out.append({"kind": "v" if how == "vline" else "h", "value": v, "crossed": False,
                            "label": f"paper {_fmt(v)} {unit}"})
                m, _ = _display(ref, ref.model)
                if how == "vline" and m is not None:
                    out.append({"kind": "v", "value": m, "crossed": False, "model": True,
                                "label": f"model {_fmt(m)} {unit}"})
    seen: set[tuple[Any, ...]] = set()  # one line per value (the upper and lower neck share a chart)
    unique = []
    for r in out:
        key = (r["kind"], r["value"], r["label"])
        if key not in seen:
            seen.add(key)
            unique.append(r)
    return unique


def _source_words(source: str) -> str:
    """A target's source as a reader can look it up: the seed paper by name (docs/references.md)."""
    if source.upper().startswith("SEED:"):
        return "Himmetoglu et al. 2009," + source[5:]
    return source


def _references_table(refs: list[Reference]) -> str:
    """The HTML table of the references (empty string without any)."""
    if not refs:
        return ""
    rows = []
    for r in refs:
        if r.kind == "range":
            lo, unit = _display(r, r.lower)
            hi, _ = _display(r, r.upper)
            ref_text = _range_words(lo, hi, "").removeprefix("plausible ").strip()
        else:
            v, unit = _display(r, r.value)
            ref_text = _fmt(v)
        m, _ = _display(r, r.model)
        status = "limit crossed" if r.crossed else ("inside" if r.kind == "range" else "")
        cls = ' class="crossed"' if r.crossed else ""
        rows.append(f"<tr{cls}><td>{_html_escape(r.name)}</td><td>{_html_escape(r.label)}</td>"
                    f"<td>{ref_text}</td><td>{_fmt(m)}</td><td>{_html_escape(unit)}</td>"
                    f"<td>{status}</td><td>{_html_escape(_source_words(r.source))}</td></tr>")
    return ('<table id="references"><caption>References of this run beside the model\'s values</caption>'
            "<thead><tr><th>quantity</th><th>reference</th><th>reference value</th><th>model</th>"
            "<th>unit</th><th>range</th><th>source</th></tr></thead><tbody>" + "".join(rows) + "</tbody></table>")


def _viewer_data(ds: xr.Dataset, max_frames: int, max_points: int,
                 refs: list[Reference] | None = None) -> dict:
    sc = scene(ds, "the viewer")
    nt = sc.t_s.size
    step = max(1, math.ceil(nt / max_frames))
    fidx = np.arange(0, nt, step)
    if fidx[-1] != nt - 1:
        fidx = np.append(fidx, nt - 1)
    t_ms = sc.t_s * _MS
    frames = {
        "t_ms": _round(t_ms[fidx], 3),
        "x": _round(sc.x_mm[fidx], 1),
        "z": _round(sc.z_mm[fidx], 1),
        "seat_rot": None if sc.seat_rot_rad is None else _round(sc.seat_rot_rad[fidx], 6),
    }
    charts = []
    for title, unit, series in VIEWER_CHARTS:
        out: list[dict[str, Any]] = []
        for ch, label, factor in series:
            if ch not in ds.variables or ds[ch].dims != ("time_s",):
                continue
            if ch in _IF_NONZERO and not np.any(np.asarray(ds[ch].values) != 0.0):
                continue
            y = np.asarray(ds[ch].values, dtype=float) * factor
            if not np.all(np.isfinite(y)):
                raise InputError(f"channel '{ch}' holds non-finite values (needed for the viewer)")
            tt, yy = _decimate(t_ms, y, max_points=max_points)
            out.append({"label": label, "channel": ch, "t": _round(tt, 3), "y": _round(yy, 4),
                        "v": _round(y[fidx], 4)})
        if out:
            charts.append({"title": title, "unit": unit, "series": out,
                           "refs": _chart_refs([str(o["channel"]) for o in out], refs or [])})
    return {"scene": json.loads(scene_json(sc)), "frames": frames, "charts": charts}


def write_viewer(
    ds: xr.Dataset,
    path: str | pathlib.Path,
    *,
    max_frames: int = 301,
    max_points: int = 800,
    summary: Mapping[str, Any] | None = None,
) -> pathlib.Path:
    """Write ``viewer.html``: the occupant and the main curves with one time slider.

    Parameters
    ----------
    ds
        Responses dataset with the stick-figure data (see :mod:`bmh.viz.scene`); the
        charts of :data:`VIEWER_CHARTS` whose channels it holds are shown.
    path
        HTML file to write (overwritten).
    max_frames
        Most instants the slider steps through (every k-th sample, and the last one).
    max_points
        Most samples per curve (peak-preserving thinning).
    summary
        The run's summary: with it a JARI run's page draws the references of
        :mod:`bmh.viz.references` on its charts and lists them beside the model's values.
        The title names the model, the seat, the pulse and the overrides (the attributes
        of the run's dataset).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    bmh.errors.InputError
        If the stick-figure data are missing or inconsistent, or the limits are not >= 2.
    """
    for name, v in (("max_frames", max_frames), ("max_points", max_points)):
        if not (isinstance(v, int) and v >= 2):
            raise InputError(f"{name} of the viewer must be an integer >= 2, got {v!r}")
    refs = run_references(str(ds.attrs.get("environment_name", "")), summary)
    data = _viewer_data(ds, max_frames, max_points, refs)
    title = _title(ds, "Motion and responses", max_override_chars=None)
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    html = (
        _TEMPLATE.replace("%%TITLE%%", _html_escape(title))
        .replace("%%CAPTION%%", _html_escape(f"{CAPTION} {SIGN_NOTE}."))
        .replace("%%REFS%%", _references_table(refs))
        .replace("%%DATA%%", payload)
    )
    out = pathlib.Path(path)
    out.write_text(html, encoding="utf-8")
    return out


def _html_escape(s: str) -> str:
    import html

    return html.escape(s, quote=True)


_TEMPLATE = r"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>%%TITLE%%</title>
<style>
body { font-family: system-ui, sans-serif; margin: 12px; color: #1b2631; }
h1 { font-size: 16px; margin: 0 0 8px 0; }
#controls { display: flex; align-items: center; gap: 10px; margin-bottom: 8px; }
#slider { flex: 1; max-width: 900px; }
#time { font-variant-numeric: tabular-nums; min-width: 110px; }
#main { display: flex; flex-wrap: wrap; gap: 12px; align-items: flex-start; }
#scene { width: 620px; height: 560px; border: 1px solid #ccc; background: #fff; }
#charts { display: grid; grid-template-columns: repeat(2, 380px); gap: 6px; }
.chart { border: 1px solid #ddd; }
.chart text { font-size: 10px; fill: #333; }
.chart .title { font-size: 11px; font-weight: 600; }
.cursor { stroke: #c0392b; stroke-width: 1.2; }
.caption { font-size: 12px; color: #555; max-width: 1400px; }
.lm { fill: #1b2631; }
.ticks { fill: #555; }
.ref { stroke: #555; stroke-width: 1; stroke-dasharray: 4 2; }
.ref.model { stroke: #c0392b; stroke-dasharray: 1 2; }
.ref.crossed { stroke: #c0392b; stroke-width: 1.5; }
#references { border-collapse: collapse; font-size: 12px; margin: 10px 0; }
#references td, #references th { border: 1px solid #ddd; padding: 2px 6px; text-align: left; }
#references tr.crossed td { color: #c0392b; font-weight: 600; }
</style>
</head>
<body data-frame="0">
<h1>%%TITLE%%</h1>
<div id="controls">
<button id="play" type="button">play</button>
<input id="slider" type="range" min="0" max="0" value="0" step="1" aria-label="time">
<span id="time">t = 0 ms</span>
</div>
<div id="main">
<svg id="scene" xmlns="http://www.w3.org/2000/svg"></svg>
<div id="charts"></div>
</div>
<p class="caption">%%CAPTION%% Body outlines are display estimates; curves thinned for display (peaks kept); the
figure steps through the recorded samples shown by the slider.</p>
%%REFS%%
<script id="bmh-data" type="application/json">%%DATA%%</script>
<script>
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("bmh-data").textContent);
  const S = D.scene, F = D.frames, NS = "http://www.w3.org/2000/svg";
  const nf = F.t_ms.length;
  const el = (tag, attrs, parent) => {
    const e = document.createElementNS(NS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  };
  const fmt = (v) => (Math.abs(v) >= 100 ? v.toFixed(0) : Math.abs(v) >= 10 ? v.toFixed(1) : v.toFixed(2));
  const pts = (a) => a.map((p) => p[0].toFixed(1) + "," + p[1].toFixed(1)).join(" ");

  // ---------------------------------------------------------------- scene
  const svg = document.getElementById("scene");
  const [x0, x1, z0, z1] = S.limits;
  const vb = [x0 - 0.09 * (x1 - x0), z0 - 0.05 * (z1 - z0), 1.1 * (x1 - x0), 1.12 * (z1 - z0)];
  svg.setAttribute("viewBox", vb.join(" "));
  const u = Math.max(vb[2] / 620, vb[3] / 560);  // mm per screen pixel
  svg.style.fontSize = (11 * u).toFixed(1) + "px";
  const grid = el("g", {}, svg);
  const step = 250;
  for (let v = Math.ceil(x0 / step) * step; v <= x1; v += step) {
    el("line", {x1: v, y1: z0, x2: v, y2: z1, stroke: "#eee", "vector-effect": "non-scaling-stroke"}, grid);
    el("text", {x: v, y: z1 + 14 * u, "text-anchor": "middle", class: "ticks"}, grid).textContent = v;
  }
  for (let v = Math.ceil(z0 / step) * step; v <= z1; v += step) {
    el("line", {x1: x0, y1: v, x2: x1, y2: v, stroke: "#eee", "vector-effect": "non-scaling-stroke"}, grid);
    el("text", {x: x0 - 4 * u, y: v + 4 * u, "text-anchor": "end", class: "ticks"}, grid).textContent = v;
  }
  el("text", {x: x1, y: z1 + 28 * u, "text-anchor": "end", class: "ticks"}, grid).textContent =
    "x [mm] (forward), z [mm] (down), sled frame";
  const fill = {head_restraint: "#6f6f6f", floor: "#d0d0d0"};
  const seatEls = S.seats.map((p) => p.kind === "polygon"
    ? el("polygon", {fill: fill[p.role] || "#a6a6a6", stroke: "#505050", "stroke-width": 0.8,
                     "vector-effect": "non-scaling-stroke", "data-role": p.role}, svg)
    : el("polyline", {fill: "none", stroke: fill[p.role] || "#a6a6a6", "stroke-width": 12,
                      "stroke-linecap": "round", "data-role": p.role}, svg));
  const order = {limb: 0, neck: 1, torso: 2, head: 3};
  const far = S.shapes.filter((c) => c.layer === "far");
  const near = S.shapes.filter((c) => c.layer !== "far").sort((a, b) => (order[a.kind] || 0) - (order[b.kind] || 0));
  const shapeEl = (c, farLayer) => el("polygon", {
    fill: farLayer ? "#eef1f4" : c.kind === "neck" ? "#c3d0dc" : "#d5dfe9",
    stroke: farLayer ? "#a9b4bf" : c.kind === "neck" ? "#c3d0dc" : "#2c3e50",
    "stroke-width": 1, "vector-effect": "non-scaling-stroke", "fill-opacity": farLayer ? 0.85 : 1,
    "data-body": c.name}, svg);
  const farEls = far.map((c) => shapeEl(c, true));
  const nearEls = near.map((c) => shapeEl(c, false));
  const surfEls = S.surfaces.map((c) => el("polyline", {fill: "none", stroke: "#e67e00", "stroke-width": 2.5,
    "vector-effect": "non-scaling-stroke", "data-surface": c.name}, svg));
  const plain = S.shapes.length === 0;
  const bones = el("path", {fill: "none", stroke: plain ? "#000" : "#5d6d7e", "stroke-width": plain ? 1.6 : 0.7,
    "vector-effect": "non-scaling-stroke"}, svg);
  const lmEls = S.landmarks.filter((l) => l[1] !== S.head).map((l) => [
    el("circle", {r: 2.5 * u, fill: "#000", id: "lm-" + l[0].replace(/[^A-Za-z0-9]+/g, "_")}, svg),
    el("text", {class: "lm", dx: (l[0] === "T1" || l[0] === "IC" ? -6 : 6) * u, dy: 4 * u,
                "text-anchor": l[0] === "T1" || l[0] === "IC" ? "end" : "start"}, svg), l]);
  lmEls.forEach((e) => { e[1].textContent = e[2][0]; });
  let headEl = null, headLabel = null;
  if (S.head !== null) {
    headEl = el("circle", {r: 5 * u, fill: "#d62728", id: "head-cg"}, svg);
    const hl = S.landmarks.find((l) => l[1] === S.head);
    if (hl) { headLabel = el("text", {class: "lm", dx: 8 * u, dy: 4 * u}, svg); headLabel.textContent = hl[0]; }
  }
  const timeLabel = el("text", {x: x0, y: z0 - 4 * u, class: "lm", "font-size": (15 * u).toFixed(1) + "px"}, svg);

  function carried(c, X, Z) {
    const ax = X[c.a], az = Z[c.a];
    const th = Math.atan2(Z[c.b] - az, X[c.b] - ax) - Math.atan2(c.ref[1][1] - c.ref[0][1], c.ref[1][0] - c.ref[0][0]);
    const cs = Math.cos(th), sn = Math.sin(th);
    return c.pts.map((p) => {
      const rx = p[0] - c.ref[0][0], rz = p[1] - c.ref[0][1];
      return [ax + cs * rx - sn * rz, az + sn * rx + cs * rz];
    });
  }
  function seatPts(p, phi) {
    if (p.frame !== "seat_back" || !S.pivot || !phi) return p.pts;
    const c = Math.cos(phi), s = Math.sin(phi), [px, pz] = S.pivot;
    return p.pts.map((q) => {
      const rx = q[0] - px, rz = q[1] - pz;
      return [px + rx * c + rz * s, pz - rx * s + rz * c];
    });
  }

  // ---------------------------------------------------------------- charts
  const W = 380, H = 180, L = 52, R = 10, T = 34, B = 24;
  const charts = D.charts.map((ch) => {
    let lo = Infinity, hi = -Infinity, t0 = Infinity, t1 = -Infinity;
    ch.series.forEach((s) => { s.y.forEach((v) => { lo = Math.min(lo, v); hi = Math.max(hi, v); });
                               t0 = Math.min(t0, s.t[0]); t1 = Math.max(t1, s.t[s.t.length - 1]); });
    const refs = ch.refs || [];
    // a reference value near the curves widens the chart; one far off it (more than the
    // curves' own span beyond them) is named at the chart's edge instead of squashing them
    const span0 = Math.max(hi - lo, 1e-9);
    refs.forEach((r) => {
      r.off = r.kind === "h" && (r.value > hi + span0 || r.value < lo - span0) ? (r.value > hi ? 1 : -1) : 0;
      if (r.kind === "h" && !r.off) { lo = Math.min(lo, r.value); hi = Math.max(hi, r.value); }
    });
    if (lo === hi) { lo -= 1; hi += 1; }
    const pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
    const sx = (t) => L + (W - L - R) * (t - t0) / Math.max(t1 - t0, 1e-9);
    const sy = (v) => T + (H - T - B) * (hi - v) / (hi - lo);
    const box = document.createElement("div"); box.className = "chart";
    document.getElementById("charts").appendChild(box);
    const g = el("svg", {width: W, height: H, "data-title": ch.title}, box);
    el("text", {x: L, y: 13, class: "title"}, g).textContent = ch.title + " [" + ch.unit + "]";
    const nice = (span) => { const m = Math.pow(10, Math.floor(Math.log10(span / 4)));
      return [1, 2, 2.5, 5, 10].map((k) => k * m).find((d) => span / d <= 5); };
    const dy = nice(hi - lo), dt = nice(t1 - t0);
    for (let v = Math.ceil(lo / dy) * dy; v <= hi; v += dy) {
      el("line", {x1: L, x2: W - R, y1: sy(v), y2: sy(v), stroke: Math.abs(v) < 1e-9 ? "#999" : "#eee"}, g);
      el("text", {x: L - 4, y: sy(v) + 3, "text-anchor": "end"}, g).textContent = +v.toFixed(6);
    }
    for (let v = Math.ceil(t0 / dt) * dt; v <= t1 + 1e-9; v += dt) {
      el("text", {x: sx(v), y: H - 8, "text-anchor": "middle"}, g).textContent = +v.toFixed(3);
    }
    el("text", {x: L - 8, y: H - 8, "text-anchor": "end"}, g).textContent = "t [ms]";
    const colors = ["#1f77b4", "#ff7f0e", "#2ca02c"];
    const vals = [];
    const readout = el("text", {x: L, y: 27}, g);
    ch.series.forEach((s, k) => {
      el("polyline", {fill: "none", stroke: colors[k % 3], "stroke-width": 1.3,
        points: s.t.map((t, i) => sx(t).toFixed(1) + "," + sy(s.y[i]).toFixed(1)).join(" ")}, g);
      const v = el("tspan", {fill: colors[k % 3], dx: k ? 14 : 0, "data-channel": s.channel}, readout);
      vals.push([v, s]);
    });
    refs.forEach((r) => {
      const cls = "ref" + (r.model ? " model" : "") + (r.crossed ? " crossed" : "");
      if (r.kind === "h" && r.off) {
        el("text", {x: W - R - 2, y: r.off > 0 ? T + 9 : H - B - 3, "text-anchor": "end", class: "ref-off",
                    fill: r.crossed ? "#c0392b" : "#555", "data-label": r.label, "data-crossed": r.crossed ? "1" : "0"},
           g).textContent = (r.off > 0 ? "\u2191 " : "\u2193 ") + fmt(r.value) + " (" + r.label + ", off the chart)";
      } else if (r.kind === "h") {
        el("line", {class: cls, x1: L, x2: W - R, y1: sy(r.value), y2: sy(r.value), "data-label": r.label,
                    "data-crossed": r.crossed ? "1" : "0"}, g);
      } else if (r.value >= t0 && r.value <= t1) {
        el("line", {class: cls, x1: sx(r.value), x2: sx(r.value), y1: T, y2: H - B, "data-label": r.label,
                    "data-crossed": "0"}, g);
        el("text", {x: sx(r.value) + 2, y: T + 8 + (r.model ? 10 : 0), fill: r.model ? "#c0392b" : "#555"}, g)
          .textContent = r.label;
      }
    });
    const cursor = el("line", {class: "cursor", y1: T, y2: H - B}, g);
    return {sx, cursor, vals};
  });

  // ---------------------------------------------------------------- update
  const slider = document.getElementById("slider"), timeText = document.getElementById("time");
  slider.max = nf - 1;
  function update(k) {
    k = Math.max(0, Math.min(nf - 1, k | 0));
    const X = F.x[k], Z = F.z[k], phi = F.seat_rot ? F.seat_rot[k] : 0;
    S.seats.forEach((p, j) => {
      const q = seatPts(p, phi);
      seatEls[j].setAttribute("points", pts(q));
    });
    far.forEach((c, j) => farEls[j].setAttribute("points", pts(carried(c, X, Z))));
    near.forEach((c, j) => nearEls[j].setAttribute("points", pts(carried(c, X, Z))));
    S.surfaces.forEach((c, j) => surfEls[j].setAttribute("points", pts(carried(c, X, Z))));
    bones.setAttribute("d", S.edges.map((e) => "M" + X[e[0]].toFixed(1) + "," + Z[e[0]].toFixed(1)
      + "L" + X[e[1]].toFixed(1) + "," + Z[e[1]].toFixed(1)).join(""));
    lmEls.forEach(([c, t, l]) => {
      c.setAttribute("cx", X[l[1]]); c.setAttribute("cy", Z[l[1]]);
      t.setAttribute("x", X[l[1]]); t.setAttribute("y", Z[l[1]]);
    });
    if (headEl) {
      headEl.setAttribute("cx", X[S.head]); headEl.setAttribute("cy", Z[S.head]);
      if (headLabel) { headLabel.setAttribute("x", X[S.head]); headLabel.setAttribute("y", Z[S.head]); }
    }
    const tm = F.t_ms[k];
    const label = "t = " + tm.toFixed(1) + " ms";
    timeText.textContent = label; timeLabel.textContent = label;
    charts.forEach((c) => {
      const x = c.sx(tm).toFixed(1);
      c.cursor.setAttribute("x1", x); c.cursor.setAttribute("x2", x); c.cursor.setAttribute("data-t-ms", tm);
      c.vals.forEach(([v, s]) => { v.textContent = s.label + ": " + fmt(s.v[k]); });
    });
    document.body.dataset.frame = k;
    if (+slider.value !== k) slider.value = k;
  }
  slider.addEventListener("input", () => update(+slider.value));
  let playing = null;
  const play = document.getElementById("play");
  play.addEventListener("click", () => {
    if (playing) { clearInterval(playing); playing = null; play.textContent = "play"; return; }
    if (+slider.value >= nf - 1) update(0);
    play.textContent = "pause";
    playing = setInterval(() => {
      const k = +slider.value + 1;
      if (k >= nf) { clearInterval(playing); playing = null; play.textContent = "play"; return; }
      update(k);
    }, 40);
  });
  update(0);
})();
</script>
</body>
</html>
"""
