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


def main_effects_figure(spec: Any, table: Any, units: Mapping[str, str]) -> str:
    """One panel per (response, factor): the runs and the mean response per factor bin."""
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
                    ax.set_xscale("log")
            ax.tick_params(labelsize=6)
            if i == len(resps) - 1:
                ax.set_xlabel(f"{f.name} [{f.unit}]", fontsize=7)
            if j == 0:
                ax.set_ylabel(f"{r} [{units.get(r, '')}]", fontsize=6)
    fig.suptitle("main effects: runs (grey) and mean per factor bin (blue)", fontsize=9)
    fig.tight_layout()
    return _png(fig)


def scatter_matrix_figure(spec: Any, table: Any) -> str:
    cols = [f.name for f in spec.factors][:5] + list(spec.responses)[:4]
    ok = table[table["status"] == "ok"][cols].astype(float)
    n = len(cols)
    fig = _figure(1.6 * n + 0.5, 1.6 * n + 0.5)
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
                ax.set_xlabel(cols[j], fontsize=5, rotation=20)
            if j == 0:
                ax.set_ylabel(cols[i], fontsize=5, rotation=70)
    fig.tight_layout(pad=0.2)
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


def _fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(v) else f"{v:.5g}"
    return html.escape(str(v))


def render_html(spec: Any, table: Any, units: Mapping[str, str], best: Any, best_dirs: Sequence[tuple[int, Path]],
                *, elapsed_s: float, timing: Mapping[str, Mapping[str, float]]) -> str:
    n = len(table)
    failed = table[table["status"] != "ok"]
    e = html.escape
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>bmh study {e(spec.name)}</title>",
             "<style>body{font-family:sans-serif;margin:1.5em;max-width:1200px}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:2px 6px;font-size:12px;text-align:right}th{background:#eee}"
             "img{max-width:100%}</style></head><body>",
             f"<h1>Study {e(spec.name)}</h1><p>{e(spec.description)}</p>",
             f"<p>Base case: model <code>{e(spec.case.model)}</code>, environment <code>{e(spec.case.environment)}</code>"
             f"{', pulse ' + e(str(spec.case.pulse)) if spec.case.pulse else ''}, pulse scale {spec.case.pulse_scale:g}. "
             f"Design: <b>{e(spec.design['method'])}</b>, seed {spec.seed}. {n} runs, {len(failed)} failed. "
             f"Time {elapsed_s:.1f} s.</p>",
             "<h2>Factors</h2><table><tr><th>name</th><th>path</th><th>range / levels</th><th>unit</th><th>scale</th></tr>"]
    for f in spec.factors:
        rl = f"[{f.range[0]:g}, {f.range[1]:g}]" if f.range is not None else ", ".join(f"{v:g}" for v in f.levels)
        parts.append(f"<tr><td>{e(f.name)}</td><td>{e(f.path)}</td><td>{rl}</td><td>{e(f.unit)}</td>"
                     f"<td>{'log' if f.log else 'linear'}</td></tr>")
    parts.append("</table>")
    for label, tm in timing.items():
        parts.append(f"<p>Mean {label} time per run [ms] (in the worker): "
                     + ", ".join(f"{k} {v:.2f}" for k, v in tm.items()) + "</p>")
    if n and len(table) > len(failed):
        parts.append(f"<h2>Main effects</h2><img src='{main_effects_figure(spec, table, units)}' alt='main effects'>")
        parts.append(f"<h2>Scatter matrix</h2><img src='{scatter_matrix_figure(spec, table)}' alt='scatter matrix'>")
    sens = sensitivity(spec, table)
    if sens is not None:
        keys = ("mu_star", "sigma") if sens["method"] == "morris" else ("S1", "ST")
        parts.append(f"<h2>Sensitivity indices ({'Morris, SALib' if sens['method'] == 'morris' else 'Sobol, SALib'})</h2>")
        parts.append("<table><tr><th>response</th><th>index</th>" + "".join(f"<th>{e(f.name)}</th>" for f in spec.factors) + "</tr>")
        for r, res in sens["responses"].items():
            if res is None:
                parts.append(f"<tr><td>{e(r)}</td><td colspan='{len(spec.factors) + 1}'>no variation</td></tr>")
                continue
            for key in keys:
                parts.append(f"<tr><td>{e(r)}</td><td>{key}</td>" + "".join(f"<td>{_fmt(res[key][f.name])}</td>" for f in spec.factors) + "</tr>")
        parts.append("</table><p>Morris indices in the response's unit per full factor range (unit cube); "
                     "failed runs are replaced by the response mean.</p>")
    parts.append(f"<h2>Best runs (by {e(spec.rank_by)}, {'lowest' if spec.minimize else 'highest'} first)</h2>")
    cols = ["run", *[f.name for f in spec.factors], *spec.responses]
    parts.append("<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in cols) + "<th>run folder</th></tr>")
    dirs = dict(best_dirs)
    for _, row in best.iterrows():
        d = dirs.get(int(row["run"]))
        link = f"<a href='best/{d.name}/summary.json'>best/{d.name}/</a>" if d is not None else ""
        parts.append("<tr>" + "".join(f"<td>{_fmt(row[c])}</td>" for c in cols) + f"<td>{link}</td></tr>")
    parts.append("</table>")
    if len(failed):
        parts.append(f"<h2>Failed runs ({len(failed)})</h2><table><tr><th>run</th><th>message</th></tr>")
        for _, row in failed.head(50).iterrows():
            parts.append(f"<tr><td>{int(row['run'])}</td><td style='text-align:left'>{e(str(row['error']))}</td></tr>")
        parts.append("</table>")
    parts.append("<p>Table: <a href='runs.csv'>runs.csv</a> (units: runs_units.csv), runs.parquet; "
                 "journal: journal.jsonl; spec: study.toml.</p></body></html>")
    return "\n".join(parts)
