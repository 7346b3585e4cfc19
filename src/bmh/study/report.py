"""Outputs of a study: the table (Parquet, CSV), the spec copy, ``report.html``, best runs.

The output folder holds the journal while the study runs; the result files are written at
the end, each into a temporary file renamed into place (a reader never sees half a file).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bmh.units import shown_unit


def output_folder(out: Path, *, overwrite: bool = False) -> Any:
    """The study's output folder (:func:`bmh.fsutil.output_directory`, kind ``study``),
    checked now, before any run: new, empty, or written by ``bmh study`` (the journal and
    its lock are the study's own files, kept while the results are replaced)."""
    from bmh.fsutil import output_directory
    from bmh.study.journal import LOCK_NAME

    # the study's journal takes the folder lock (bmh.study.journal.Journal), not this
    return output_directory(out, overwrite=overwrite, kind="study", preserve=("journal.jsonl", LOCK_NAME),
                            lock=False)


def units_of(spec: Any, summary: Mapping[str, Any] | None = None) -> dict[str, str]:
    """Column -> unit of a study table (:class:`bmh.study.study.StudySpec`): the factors'
    units and the responses' units read from ``summary``."""
    from bmh.summary_paths import unit_of

    u = {"run": "", "status": "", "error": ""}
    for f in spec.factors:
        u[f.name] = f.unit
    for r in spec.responses:
        u[r] = unit_of(summary or {}, r)
    return u


def write_table(table: Any, units: Mapping[str, str], out: Path) -> None:
    """``runs.parquet`` (units in the schema metadata), ``runs.csv`` and ``runs_units.csv``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pa.Table.from_pandas(table, preserve_index=False)
    meta = dict(t.schema.metadata or {})
    meta[b"bmh.units"] = json.dumps({c: units.get(c, "") for c in table.columns}).encode()
    t = t.replace_schema_metadata(meta)
    pq.write_table(t, out / "runs.parquet")
    (out / "runs.csv").write_text(table.to_csv(index=False, float_format="%.10g"), encoding="utf-8")
    cols = list(table.columns)
    (out / "runs_units.csv").write_text(",".join(cols) + "\n" + ",".join(units.get(c, "") for c in cols) + "\n",
                                        encoding="utf-8")


def best_runs(spec: Any, table: Any) -> Any:
    ok = table[(table["status"] == "ok") & np.isfinite(table[spec.rank_by])]
    return ok.sort_values([spec.rank_by, "run"], ascending=[spec.minimize, True]).head(spec.best)


def write_outputs(spec: Any, table: Any, records: Sequence[Mapping[str, Any]], out: Path, *,
                  base_summary: Mapping[str, Any], report: bool = True, elapsed_s: float = 0.0) -> None:
    """Write the results into ``out`` (the temporary folder of :func:`output_folder`)."""
    units = units_of(spec, base_summary)
    table.attrs["units"] = units
    write_table(table, units, out)
    if spec.source_text:
        (out / "study.toml").write_text(spec.source_text, encoding="utf-8")
    else:
        import tomlkit

        (out / "study.toml").write_text(tomlkit.dumps(_plain(spec.raw)), encoding="utf-8")
    if not report:
        return
    best = best_runs(spec, table)
    best_dirs = []
    if spec.best > 0 and len(best):
        from bmh.run import run_case

        (out / "best").mkdir(exist_ok=True)
        for _, row in best.iterrows():
            rid = int(row["run"])
            over = {f.path: f.file_value(float(row[f.name])) for f in spec.factors}
            scale = over.pop("pulse_scale", spec.case.pulse_scale)
            d = out / "best" / f"{rid:06d}"
            run_case(d, spec.case.model, spec.case.environment, overrides={**dict(spec.case.overrides), **over},
                     pulse=spec.case.pulse, pulse_scale=scale, duration_s=spec.case.duration_s,
                     plots=True, animation=False)
            best_dirs.append((rid, d))
    page = render_html(spec, table, units, best, best_dirs, elapsed_s=elapsed_s,
                       timing=_timing(records))
    (out / "report.html").write_text(page, encoding="utf-8")


def _plain(o: Any) -> Any:
    if isinstance(o, Mapping):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    return o


def _timing(records: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, float]]:
    """Mean wall and CPU time per run and phase [ms] (the runs computed in any call)."""
    keys = ("setup", "equilibrium", "integrate", "responses")
    out: dict[str, dict[str, float]] = {}
    for field, label in (("timing_ms", "wall"), ("cpu_ms", "CPU")):
        vals = {k: [r.get(field, {}).get(k) for r in records] for k in keys}
        got = {k: float(np.mean([x for x in v if x is not None])) for k, v in vals.items()
               if any(x is not None for x in v)}
        if got:
            out[label] = got
    return out


# --------------------------------------------------------------------------- figures
def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _figure(w: float, h: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=90)
    FigureCanvasAgg(fig)
    return fig


def _log_axis(ax: Any) -> None:
    """A log x axis with at most a few labelled ticks (1, 2, 5 x 10^k) and no minor labels:
    matplotlib labels the minor ticks of a range under a decade, and they overlap."""
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    ax.set_xscale("log")
    ax.xaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0), numticks=4))
    fmt = ScalarFormatter()
    fmt.set_scientific(False)
    ax.xaxis.set_major_formatter(fmt)
    ax.xaxis.set_minor_formatter(NullFormatter())


def _wrap(name: str, width: int = 14) -> str:
    """A column name on lines of about ``width`` characters, broken after a dot or underscore."""
    lines, cur = [], ""
    for part in name.replace(".", ".\0").replace("_", "_\0").split("\0"):
        if cur and len(cur) + len(part) > width:
            lines.append(cur)
            cur = ""
        cur += part
    return "\n".join([*lines, cur])


def main_effects_figure(spec: Any, table: Any, units: Mapping[str, str]) -> str:
    """One panel per (response, factor): the runs and the mean response per factor bin
    (a PNG data URI; :func:`main_effects_plot` draws it)."""
    return _png(main_effects_plot(spec, table, units))


def main_effects_plot(spec: Any, table: Any, units: Mapping[str, str]) -> Any:
    """The matplotlib figure of :func:`main_effects_figure`."""
    ok = table[table["status"] == "ok"]
    facs, resps = [f for f in spec.factors], list(spec.responses)[:6]
    fig = _figure(2.6 * len(facs) + 0.6, 2.1 * len(resps) + 0.6)
    for i, r in enumerate(resps):
        for j, f in enumerate(facs):
            ax = fig.add_subplot(len(resps), len(facs), i * len(facs) + j + 1)
            x, y = ok[f.name].to_numpy(float), ok[r].to_numpy(float)
            good = np.isfinite(y)
            x, y = x[good], y[good]
            ax.plot(x, y, ".", ms=2, color="0.7")
            if x.size:
                if f.levels is not None:
                    lv = np.array(sorted(set(f.levels)))
                    m = [np.mean(y[x == v]) if np.any(x == v) else np.nan for v in lv]
                    ax.plot(lv, m, "o-", color="tab:blue")
                else:
                    edges = np.quantile(x, np.linspace(0, 1, min(8, max(2, x.size // 5)) + 1))
                    edges = np.unique(edges)
                    if edges.size > 1:
                        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
                        cx = [(edges[k] + edges[k + 1]) / 2 for k in range(edges.size - 1) if np.any(idx == k)]
                        cy = [np.mean(y[idx == k]) for k in range(edges.size - 1) if np.any(idx == k)]
                        ax.plot(cx, cy, "o-", color="tab:blue", ms=3)
                if f.log:
                    _log_axis(ax)
            ax.tick_params(labelsize=6)
            if i == len(resps) - 1:
                ax.set_xlabel(f"{f.name} [{units.get(f.name, f.unit)}]", fontsize=7)
            if j == 0:
                ax.set_ylabel(f"{r} [{units.get(r, '')}]", fontsize=6)
    fig.suptitle("main effects: runs (grey) and mean per factor bin (blue)", fontsize=9)
    fig.tight_layout()
    return fig


def _axis_label(name: str, units: Mapping[str, str]) -> str:
    unit = units.get(name, "")
    return _wrap(name) + (f"\n[{unit}]" if unit else "")


def scatter_matrix_figure(spec: Any, table: Any, units: Mapping[str, str] | None = None) -> str:
    """Every pair of (up to 5) factors and (up to 4) responses; the diagonal: histograms.
    Names label the first column and the last row, wrapped, with their units."""
    units = units or {}
    cols = [f.name for f in spec.factors][:5] + list(spec.responses)[:4]
    ok = table[table["status"] == "ok"][cols].astype(float)
    n = len(cols)
    fig = _figure(1.7 * n + 0.9, 1.7 * n + 0.9)
    data = ok.to_numpy()
    for i in range(n):
        for j in range(n):
            ax = fig.add_subplot(n, n, i * n + j + 1)
            if i == j:
                v = data[:, i][np.isfinite(data[:, i])]
                if v.size:
                    ax.hist(v, bins=15, color="tab:blue")
            else:
                ax.plot(data[:, j], data[:, i], ".", ms=1.5, color="tab:blue")
            ax.set_xticks([])
            ax.set_yticks([])
            if i == n - 1:
                ax.set_xlabel(_axis_label(cols[j], units), fontsize=7)
            if j == 0:
                ax.set_ylabel(_axis_label(cols[i], units), fontsize=7)
    fig.subplots_adjust(left=0.9 / (1.7 * n + 0.9) + 0.02, bottom=0.9 / (1.7 * n + 0.9) + 0.02, right=0.99,
                        top=0.99, wspace=0.08, hspace=0.08)
    return _png(fig)


def sensitivity(spec: Any, table: Any) -> dict[str, Any] | None:
    """SALib indices where the design supports them: Morris (mu*, sigma) or Saltelli
    (Sobol' S1, ST). Failed runs' values are replaced by the response mean (counted)."""
    m = spec.design["method"]
    if m not in ("morris", "saltelli"):
        return None
    from bmh.study.designs import design_points, unit_problem

    X = design_points(spec)
    k = len(spec.factors)
    prob = unit_problem(k)
    prob["names"] = [f.name for f in spec.factors]
    out: dict[str, Any] = {"method": m, "responses": {}}
    for r in spec.responses:
        y = table[r].to_numpy(float).copy()
        ok = np.isfinite(y)
        if not ok.any() or np.ptp(y[ok]) == 0:
            out["responses"][r] = None
            continue
        missing = int((~ok).sum())
        y[~ok] = float(np.mean(y[ok]))
        if m == "morris":
            from SALib.analyze import morris

            si = morris.analyze(prob, X, y, num_levels=spec.design["num_levels"], seed=spec.seed, print_to_console=False)
            out["responses"][r] = {"missing": missing, "mu_star": dict(zip(prob["names"], map(float, si["mu_star"]))),
                                   "sigma": dict(zip(prob["names"], map(float, si["sigma"]))),
                                   "mu_star_conf": dict(zip(prob["names"], map(float, si["mu_star_conf"])))}
        else:
            from SALib.analyze import sobol

            si = sobol.analyze(prob, y, calc_second_order=spec.design["second_order"], seed=spec.seed,
                               print_to_console=False)
            out["responses"][r] = {"missing": missing, "S1": dict(zip(prob["names"], map(float, si["S1"]))),
                                   "ST": dict(zip(prob["names"], map(float, si["ST"]))),
                                   "S1_conf": dict(zip(prob["names"], map(float, si["S1_conf"]))),
                                   "ST_conf": dict(zip(prob["names"], map(float, si["ST_conf"])))}
    return out


#: values smaller than this fraction of the largest magnitude of their row or column are
#: float noise (e.g. a Morris index of 5e-15 deg for a factor without effect) and shown as 0
_NOISE = 1e-9


def _header(name: str, unit: str) -> str:
    """A table header naming its unit: ``NIC [m^2/s^2]``."""
    return f"{html.escape(name)} [{html.escape(unit)}]"


def _num(v: Any, scale: float = 0.0) -> str:
    """A number with 4 significant digits, plain notation between 1e-3 and 1e6; 0 when below
    :data:`_NOISE` times ``scale`` (the largest magnitude of its row or column); "" if absent."""
    if v is None or isinstance(v, bool):
        return "" if v is None else str(v)
    if not isinstance(v, (int, float, np.integer, np.floating)):
        return html.escape(str(v))
    x = float(v)
    if not math.isfinite(x):
        return ""
    if x == 0 or abs(x) < _NOISE * scale:
        return "0"
    if 1e-3 <= abs(x) < 1e6:
        digits = max(0, 3 - math.floor(math.log10(abs(x))))
        return f"{x:.{digits}f}"
    return f"{x:.3g}"


def _fmt(v: Any) -> str:
    return _num(v)


def _scale(values: Any) -> float:
    a = np.asarray([float(x) for x in values if isinstance(x, (int, float, np.integer, np.floating))], dtype=float)
    a = a[np.isfinite(a)]
    return float(np.max(np.abs(a))) if a.size else 0.0


# --------------------------------------------------------------------------- multi-modality
#: fewest runs for the multi-modality check; share of the runs each mode must hold; the
#: density between two modes at most this fraction of the lower one
MODES_MIN_RUNS = 10
MODES_MIN_SHARE = 0.10
MODES_MAX_VALLEY = 0.5


def modes(values: Any) -> list[dict[str, float]]:
    """The modes of a response over a study's runs (empty when fewer than
    :data:`MODES_MIN_RUNS` finite values or no spread).

    Method: a Gaussian kernel density estimate with Silverman's rule-of-thumb bandwidth
    (h = 0.9 min(sd, IQR/1.34) n^(-1/5); Silverman 1986, *Density Estimation*, eq. 3.31),
    which over-smooths a mixture rather than invent modes, on 512 points over the range
    +- 3 h. Its local maxima are merged until each holds at least
    :data:`MODES_MIN_SHARE` of the runs (between the minima either side) and the
    density at the minimum between two neighbours is at most :data:`MODES_MAX_VALLEY`
    times the lower of their peaks (a shallow dip is one mode). Each mode:
    ``{"at": x of the peak, "share": fraction of runs, "lower": .., "upper": ..}``.
    """
    x = np.asarray(values, dtype=float)
    x = np.sort(x[np.isfinite(x)])
    n = x.size
    if n < MODES_MIN_RUNS or np.ptp(x) == 0:
        return []
    sd = float(np.std(x, ddof=1))
    iqr = float(np.subtract(*np.percentile(x, [75, 25])))
    spread = min(sd, iqr / 1.34) if iqr > 0 else sd
    h = 0.9 * spread * n ** -0.2
    if h <= 0:
        return []
    grid = np.linspace(x[0] - 3 * h, x[-1] + 3 * h, 512)
    dens = np.exp(-0.5 * ((grid[:, None] - x[None, :]) / h) ** 2).sum(axis=1)
    peaks = [i for i in range(1, grid.size - 1) if dens[i] >= dens[i - 1] and dens[i] > dens[i + 1]]
    # segments: [(peak index, left edge index, right edge index)] split at the lowest point between peaks
    segs: list[list[int]] = []
    for k, i in enumerate(peaks):
        lo = 0 if k == 0 else segs[-1][2]
        hi = grid.size - 1 if k == len(peaks) - 1 else i + int(np.argmin(dens[i:peaks[k + 1] + 1]))
        segs.append([i, lo, hi])

    def share(seg: list[int]) -> float:
        a, b = grid[seg[1]], grid[seg[2]]
        return float(np.count_nonzero((x >= a) & (x <= b))) / n

    merged = True
    while merged and len(segs) > 1:
        merged = False
        for k in range(len(segs) - 1):
            a, b = segs[k], segs[k + 1]
            valley = dens[a[2]]
            small = share(a) < MODES_MIN_SHARE or share(b) < MODES_MIN_SHARE
            if small or valley > MODES_MAX_VALLEY * min(dens[a[0]], dens[b[0]]):
                top = a[0] if dens[a[0]] >= dens[b[0]] else b[0]
                segs[k:k + 2] = [[top, a[1], b[2]]]
                merged = True
                break
    return [{"at": float(grid[sg[0]]), "share": share(sg), "lower": float(grid[sg[1]]),
             "upper": float(grid[sg[2]])} for sg in segs]


def _shown_table(spec: Any, table: Any, units: Mapping[str, str]) -> tuple[Any, dict[str, str]]:
    """The table with the responses in the report's units (:func:`shown_unit`) and the
    shown unit of every column (factors: their own, ``*`` written as a space)."""
    shown = table.copy()
    out: dict[str, str] = {}
    for f in spec.factors:
        out[f.name] = shown_unit(f.unit)[1]
    for r in spec.responses:
        factor, unit = shown_unit(units.get(r, ""))
        if r in shown.columns and factor != 1.0:
            shown[r] = shown[r].astype(float) * factor
        out[r] = unit
    return shown, out


def multimodal_responses(spec: Any, table: Any) -> dict[str, list[dict[str, float]]]:
    """Responses whose values over the successful runs have more than one mode (:func:`modes`)."""
    ok = table[table["status"] == "ok"] if "status" in table.columns else table
    out = {}
    for r in spec.responses:
        if r in ok.columns:
            m = modes(ok[r].to_numpy(float))
            if len(m) > 1:
                out[r] = m
    return out


_CSS = ("body{font-family:sans-serif;margin:1.5em;max-width:1200px}table{border-collapse:collapse;margin:0.4em 0 1em 0}"
        "td,th{border:1px solid #ccc;padding:2px 6px;font-size:12px;text-align:left}th{background:#eee}"
        "td.num{text-align:right;font-variant-numeric:tabular-nums}img{max-width:100%}.small{font-size:0.85em;color:#555}"
        ".notice{border-left:6px solid #e6194b;background:#fff4f4;padding:0.5em 1em}")


def _sensitivity_tables(spec: Any, sens: Mapping[str, Any], units: Mapping[str, str],
                        shown_units: Mapping[str, str]) -> list[str]:
    """One table per response: a row per factor, the indices with their unit in the header."""
    e = html.escape
    morris = sens["method"] == "morris"
    keys = (("mu_star", "mu*"), ("sigma", "sigma"), ("mu_star_conf", "mu* 95 % conf.")) if morris else \
        (("S1", "S1"), ("ST", "ST"), ("S1_conf", "S1 95 % conf."), ("ST_conf", "ST 95 % conf."))
    parts = [f"<h2>Sensitivity indices ({'Morris, SALib' if morris else 'Sobol, SALib'})</h2>"]
    for r, res in sens["responses"].items():
        parts.append(f"<h3>{e(r)}</h3>")
        if res is None:
            parts.append("<p>No variation over the runs (or no successful run): no index.</p>")
            continue
        # Morris: the response's change over a factor's full range, in the response's unit;
        # Sobol': shares of the variance (1)
        unit = shown_units.get(r, "1") if morris else "1"
        factor = shown_unit(units.get(r, ""))[0] if morris else 1.0
        vals = {k: {f.name: res[k][f.name] * factor for f in spec.factors} for k, _ in keys}
        scale = _scale(v for k, _ in keys for v in vals[k].values())
        parts.append("<table class='study-table' data-table='sensitivity'><tr><th>factor</th>"
                     + "".join(f"<th>{_header(label, unit)}</th>" for _, label in keys) + "</tr>")
        for f in spec.factors:
            parts.append(f"<tr><td>{e(f.name)}</td>"
                         + "".join(f"<td class='num'>{_num(vals[k][f.name], scale)}</td>" for k, _ in keys) + "</tr>")
        parts.append("</table>" + (f"<p>{res['missing']} failed run(s) replaced by the response mean.</p>"
                                   if res.get("missing") else ""))
    if morris:
        parts.append("<p>Morris indices: the response's change over a factor's full range (unit cube), in the "
                     "response's unit; values below 1e-9 of the largest index of the table are float noise, "
                     "shown as 0.</p>")
    return parts


def render_html(spec: Any, table: Any, units: Mapping[str, str], best: Any, best_dirs: Sequence[tuple[int, Path]],
                *, elapsed_s: float, timing: Mapping[str, Mapping[str, float]]) -> str:
    """The study's report.html: the base case, the factors, notices (failed runs, responses
    with more than one mode), main effects, scatter matrix, sensitivity indices, best runs
    and failed runs. Numbers in the report's units (ms, mm, g, deg, N, N m: :func:`shown_unit`),
    each table header with its unit."""
    n = len(table)
    failed = table[table["status"] != "ok"]
    e = html.escape
    shown, su = _shown_table(spec, table, units)
    shown_best = shown.loc[best.index] if len(best) else best
    multi = multimodal_responses(spec, shown)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>bmh study {e(spec.name)}</title>",
             f"<style>{_CSS}</style></head><body>",
             f"<h1>Study {e(spec.name)}</h1><p>{e(spec.description)}</p>",
             f"<p>Base case: model <code>{e(spec.case.model)}</code>, environment <code>{e(spec.case.environment)}</code>"
             f"{', pulse ' + e(str(spec.case.pulse)) if spec.case.pulse else ''}, pulse scale {spec.case.pulse_scale:g}. "
             f"Design: <b>{e(spec.design['method'])}</b>, seed {spec.seed}. {n} runs, {len(failed)} failed. "
             f"Time {elapsed_s:.1f} s.</p>"]
    if len(failed):
        parts.append(f"<p class='notice' id='failed-note'><b>{len(failed)} of {n} runs failed</b>: they are left out "
                     "of the figures and the best runs (the sensitivity indices replace them by the response mean); "
                     "their messages are under <a href='#failed-runs'>Failed runs</a>.</p>")
    if multi:
        items = []
        for r, ms in multi.items():
            items.append(f"<li><b>{e(r)}</b>: " + ", ".join(
                f"{_num(m['at'])} {e(su.get(r, ''))} ({100 * m['share']:.0f} % of the runs)" for m in ms) + "</li>")
        parts.append("<div class='notice' id='multimodal-note'><p><b>Responses with more than one mode</b> "
                     "(the runs split into separate groups: a mean or a sensitivity index describes neither "
                     "group; look at the scatter matrix for the factor that separates them):</p><ul>"
                     + "".join(items) + "</ul><p class='small'>Method: a Gaussian kernel density of the response "
                     "over the successful runs with Silverman's rule-of-thumb bandwidth; a mode holds at least "
                     f"{100 * MODES_MIN_SHARE:.0f} % of the runs and the density between two modes is at most "
                     f"{100 * MODES_MAX_VALLEY:.0f} % of the lower peak (bmh.study.report.modes).</p></div>")
    parts.append("<h2>Factors</h2><table class='study-table' data-table='factors'><tr><th>name</th><th>path</th>"
                 "<th>range / levels (in the unit of the next column)</th><th>unit</th><th>scale</th></tr>")
    for f in spec.factors:
        rl = f"{f.range[0]:g} to {f.range[1]:g}" if f.range is not None else ", ".join(f"{v:g}" for v in f.levels)
        parts.append(f"<tr><td>{e(f.name)}</td><td>{e(f.path)}</td><td>{rl}</td><td>{e(su[f.name])}</td>"
                     f"<td>{'log' if f.log else 'linear'}</td></tr>")
    parts.append("</table>")
    for label, tm in timing.items():
        parts.append(f"<p>Mean {label} time per run [ms] (in the worker): "
                     + ", ".join(f"{k} {v:.2f}" for k, v in tm.items()) + "</p>")
    if n and len(table) > len(failed):
        parts.append(f"<h2>Main effects</h2><img src='{main_effects_figure(spec, shown, su)}' alt='main effects'>")
        parts.append(f"<h2>Scatter matrix</h2><img src='{scatter_matrix_figure(spec, shown, su)}' alt='scatter matrix'>")
    sens = sensitivity(spec, table)
    if sens is not None:
        parts += _sensitivity_tables(spec, sens, units, su)
    parts.append(f"<h2>Best runs (by {e(spec.rank_by)}, {'lowest' if spec.minimize else 'highest'} first)</h2>")
    cols = [*[f.name for f in spec.factors], *spec.responses]
    parts.append("<table class='study-table' data-table='best'><tr><th>run</th>"
                 + "".join(f"<th>{_header(c, su.get(c, ''))}</th>" for c in cols) + "<th>run folder</th></tr>")
    dirs = dict(best_dirs)
    scales = {c: _scale(shown[c]) for c in cols if c in shown.columns}
    for _, row in shown_best.iterrows():
        d = dirs.get(int(row["run"]))
        link = f"<a href='best/{d.name}/summary.json'>best/{d.name}/</a>" if d is not None else ""
        parts.append(f"<tr><td>{int(row['run'])}</td>"
                     + "".join(f"<td class='num'>{_num(row[c], scales.get(c, 0.0))}</td>" for c in cols)
                     + f"<td>{link}</td></tr>")
    parts.append("</table>")
    if len(failed):
        parts.append(f"<h2 id='failed-runs'>Failed runs ({len(failed)})</h2><table class='study-table' "
                     "data-table='failed'><tr><th>run</th><th>message</th></tr>")
        for _, row in failed.head(50).iterrows():
            parts.append(f"<tr><td>{int(row['run'])}</td><td>{e(str(row['error']))}</td></tr>")
        parts.append("</table>" + (f"<p>{len(failed) - 50} more in runs.csv.</p>" if len(failed) > 50 else ""))
    parts.append("<p>Table: <a href='runs.csv'>runs.csv</a> (in the summary's SI units, listed in runs_units.csv), "
                 "runs.parquet; journal: journal.jsonl; spec: study.toml.</p></body></html>")
    return "\n".join(parts)
