"""Rendering of the validation report: ``report.md`` (Markdown tables and images) and the
Morris design CSV, from what the checks and the orchestration (:mod:`bmh.validation.report`)
found. No model runs here."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bmh.calibration.targets import TargetSet

if TYPE_CHECKING:
    from bmh.validation.report import ValidationReport

__all__ = ["SENSITIVITY_FAILED_WARN", "report_md", "version", "write_design_csv"]

SENSITIVITY_FAILED_WARN = 0.2
"""Fraction of failed Morris runs above which the report warns that the indices are unreliable."""


def _md(text: Any) -> str:
    """Text for a Markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _num(v: Any, digits: int = 4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_num(x, digits) for x in v) + "]"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return _md(v)
    if not math.isfinite(v):
        return str(v)
    if v == 0:
        return "0"
    return f"{v:.{digits}g}"


def _range_error(row: Mapping[str, Any]) -> float | None:
    v = row["model"]
    if v is None:
        return None
    if v < row["lower"]:
        return v - row["lower"]
    if v > row["upper"]:
        return v - row["upper"]
    return 0.0


def _pf(ok: bool) -> str:
    return "PASS" if ok else "**FAIL**"


def _targets_md(ts: TargetSet, rows: list[dict[str, Any]], objective: float, counts_to_verdict: bool) -> list[str]:
    n_pass = sum(r["pass"] for r in rows)
    role = "counts for the overall verdict" if counts_to_verdict else "for comparison, not part of the overall verdict"
    out = [f"### Target set `{ts.name}`", "",
           f"{_md(ts.description)} ({role}). {n_pass} of {len(rows)} targets pass; objective "
           f"(sum of squared normalised errors) {_num(objective)}. File: `{ts.source_path}`.", "",
           "| target | quantity | model | target value | error | tolerance / range | unit | result | source |",
           "|---|---|---:|---:|---:|---|---|---|---|"]
    from bmh.units import shown_unit

    for r in rows:
        # shown in the units of the edges (ms, mm, g, deg: bmh.units.shown_unit); an error
        # below 1e-6 of its tolerance is float noise, shown as 0
        f, unit = shown_unit(r["unit"] or "")

        def n(v: Any, f: float = f) -> str:
            return _num(v * f if isinstance(v, (int, float)) and not isinstance(v, bool) else v)

        if r["kind"] == "value":
            e = r["error"]
            if isinstance(e, (int, float)) and r["tolerance"] and abs(e) < 1e-6 * r["tolerance"]:
                e = 0.0
            tv, err, tol = n(r["target"]), n(e), f"± {n(r['tolerance'])}"
        else:
            tv, err, tol = "—", n(_range_error(r)), f"[{n(r['lower'])}, {n(r['upper'])}]"
        out.append(f"| {_md(r['name'])} | `{r['quantity']}` | {n(r['model'])} | {tv} | {err} | {tol} | "
                   f"{_md(unit if r['unit'] else '')} | {_pf(r['pass'])} | {_md(r['source'])} |")
    out.append("")
    return out


def _high_severity_md(hs: Mapping[str, Any], have_motion: bool) -> list[str]:
    out = ["## 3. High-severity check", "",
           f"The same model under the environment's pulse scaled by {hs['pulse_scale']:.4f} "
           f"(ΔV {hs['delta_v_kmh_requested']:g} km/h requested). Himmetoglu et al. 2009, §3.3: the model was "
           "subjected to pulses up to ΔV = 35 km/h 'to ensure that the stiffness functions do not bottom out'. "
           "The check passes when the run has no numerical failure and no checked joint rotates more than "
           f"**{hs['end_stop_margin_deg']:g} deg** beyond its ROM limit (end stop); reasoning in docs/validation.md.", ""]
    if hs["numerical_failure"]:
        out += [f"Result: **FAIL** — numerical failure: {_md(hs['error'])}", ""]
        return out
    scope = "all joints" if hs["checked_joints"] is None else ", ".join(hs["checked_joints"])
    out += [f"Result: {_pf(hs['pass'])} — achieved ΔV {_num(hs['delta_v_kmh'])} km/h, peak "
            f"{_num(hs['peak_accel_g'])} g; no numerical failure; largest excursion "
            f"{_num(hs['max_excursion_deg'], 3)} deg at `{hs['worst_joint']}`; checked: {scope}"
            + (f"; beyond the margin: {', '.join(f'`{j}`' for j in hs['failed_joints'])}." if hs["failed_joints"] else "."),
            "",
            "Joint deflections are measured from the initial posture (+ = extension); the excursion is the largest "
            "rotation beyond the ROM limit on either side (0 = stayed inside its ROM).", "",
            "| joint | ROM flexion limit [deg] | ROM extension limit [deg] | min deflection [deg] | max deflection [deg] "
            "| excursion beyond ROM [deg] | side | at [ms] | result |",
            "|---|---:|---:|---:|---:|---:|---|---:|---|"]
    for r in hs["joints"]:
        at = "—" if r["t_excursion_s"] is None else f"{r['t_excursion_s'] * 1e3:.1f}"
        res = _pf(r["pass"]) if r["checked"] else "not checked"
        out.append(f"| `{r['joint']}` | {r['rom_lower_deg']:.1f} | {r['rom_upper_deg']:.1f} | {r['min_deflection_deg']:.2f} "
                   f"| {r['max_deflection_deg']:.2f} | {r['excursion_deg']:.2f} | {r['side']} | {at} | {res} |")
    out.append("")
    if have_motion:
        out += ["![stick figure, high-severity run](motion_high_severity.png)", ""]
    return out


def _parameters_md(listed: list[dict[str, Any]], counts: Mapping[str, int]) -> list[str]:
    total = sum(counts.values())
    out = ["## 4. Parameters and their sources", "",
           f"{total} parameters in the model and environment files, by source class "
           "(SEED: stated in the paper; SRC: named public source; DERIVED: arithmetic on SEED/SRC; "
           "estimate: our estimate with its reasoning; calibrated: identified by `bmh calibrate`; "
           "user: set with `--set` / overrides):", "",
           "| source class | parameters |", "|---|---:|"]
    out += [f"| {c} | {n} |" for c, n in counts.items()]
    out.append("")
    cal = [p for p in listed if p["source_class"] == "calibrated"]
    out += ["### Calibrated parameters", ""]
    if not cal:
        out += ["None: no parameter of this model has the source class `calibrated` yet.", ""]
    bounded = [p for p in listed if p["bounds"] is not None]
    out += ([] if not cal else _param_table(cal))
    out += ["### Parameters with bounds", "",
            f"{len(bounded)} parameters carry physiological bounds (the calibration and sensitivity ranges).", ""]
    out += _param_table(bounded)
    return out


def _param_table(params: list[dict[str, Any]]) -> list[str]:
    out = ["| parameter | value | unit | bounds | source class | source | bounds source |",
           "|---|---:|---|---|---|---|---|"]
    for p in params:
        out.append(f"| `{p['path']}` | {_num(p['value'])} | {_md(p['unit'])} | {_num(p['bounds'])} | "
                   f"{p['source_class']} | {_md(p['source'])} | {_md(p['bounds_source']) or '—'} |")
    out.append("")
    return out


def _sensitivity_md(sens: Mapping[str, Any] | None, top: int) -> list[str]:
    out = ["## 5. Sensitivity (Morris screening)", ""]
    if sens is None:
        return out + ["Not run (`--no-sensitivity`).", ""]
    f = sens["failed"]
    out += [f"{len(sens['parameters'])} parameters (their bounds mapped to the unit cube, log scale where the bounds "
            f"span a factor of 10 or more), {sens['trajectories']} trajectories, {sens['levels']} levels, seed "
            f"{sens['seed']}: {sens['runs']} runs, {f['count']} failed ({f['numerical']} numerical failures, "
            f"{f['invalid']} parameter combinations rejected by the model loader"
            + (f"; {f['continued']} more ran with their initial balance followed from the shipped case, which the "
               "solver's fixed starts had missed" if f.get("continued") else "")
            + "). Missing values (failed runs, or a "
            "run that does not produce the output) are replaced by the output's mean over the successful runs, "
            "which pulls the affected elementary effects towards zero.", "",
            "mu* (mean absolute elementary effect) and sigma are in the output's unit per full bounds range of the "
            "parameter; ± is the bootstrap 95 % half-width of mu*; 'valid' counts the parameter's elementary "
            "effects whose two runs both produced the output. With few trajectories the ranking is a screening, "
            "not a measurement.", ""]
    if f["count"] > SENSITIVITY_FAILED_WARN * sens["runs"]:
        out += [f"**Warning: {f['count']} of {sens['runs']} runs ({100 * f['count'] / sens['runs']:.0f} %) failed.** "
                "The indices of parameters with few valid elementary effects (column 'valid') mostly measure the "
                "replacement of the missing values, not the model; fix the cause (see the messages) before "
                "reading the ranking.", ""]
    if f["messages"]:
        out += ["Failure messages (first few):", ""] + [f"- {_md(m)}" for m in f["messages"]] + [""]
    for q in sens["outputs"]:
        r = sens["results"][q]
        out += [f"### `{q}`", ""]
        if r is None:
            out += ["No run produced this output.", ""]
            continue
        miss = sens["missing"][q]
        if miss:
            out += [f"{miss} of {sens['runs']} runs without a value (replaced by the mean).", ""]
        out += ["| rank | parameter | mu* | ± | sigma | mu | valid |", "|---:|---|---:|---:|---:|---:|---:|"]
        for i, lab in enumerate(r["ranking"][:top], 1):
            out.append(f"| {i} | `{lab}` | {_num(r['mu_star'][lab], 3)} | {_num(r['mu_star_conf'][lab], 2)} | "
                       f"{_num(r['sigma'][lab], 3)} | {_num(r['mu'][lab], 3)} | "
                       f"{r['valid_effects'][lab]}/{sens['trajectories']} |")
        out.append("")
    out += ["Overall ranking (mean over the outputs of mu* / largest mu* of that output): "
            + ", ".join(f"`{lab}`" for lab in sens["ranking"][:top]) + ".", "",
            "![Morris mu* per output](sensitivity.png)", ""]
    return out


def version() -> str:
    """The bmh version written into the report (:data:`bmh.__version__`)."""
    from bmh import __version__

    return __version__


def write_design_csv(sens: Mapping[str, Any], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["run", *(f"u:{p}" for p in sens["parameters"]), *sens["outputs"], "failure"])
        for i, (u, y, f) in enumerate(zip(sens["samples_u"], sens["values"], sens["failures"])):
            w.writerow([i, *(f"{x:.6g}" for x in u), *("" if v is None else f"{v:.8g}" for v in y), f or ""])


def report_md(rep: ValidationReport, sets: list[TargetSet], model: Any, environment: Any,
               overrides: Mapping[str, Any], figs: list[Path], have_hs_motion: bool, summary: Mapping[str, Any]) -> str:
    first = sets[0].name
    n_first = sum(r["pass"] for r in rep.rows[first])
    hs = rep.high_severity
    pulse = summary["pulse"]
    lines = [f"# Validation report: `{model}` in `{environment}`", "",
             f"**Overall: {'PASS' if rep.all_pass else 'FAIL'}** — targets `{first}`: {n_first} of "
             f"{len(rep.rows[first])} pass; high-severity check ({hs['delta_v_kmh_requested']:g} km/h): "
             f"{'PASS' if hs['pass'] else 'FAIL'}.", "",
             "The overall verdict is the first target set and the high-severity check; other target sets are shown "
             "for comparison. Written by `bmh validate` (bmh " + version() + "); definitions in docs/validation.md.", ""]
    if overrides:
        lines += ["Overrides: " + ", ".join(f"`{k} = {v}`" for k, v in overrides.items()), ""]
    lines += ["## 1. Targets", ""]
    for i, ts in enumerate(sets):
        lines += _targets_md(ts, rep.rows[ts.name], rep.objectives[ts.name], i == 0)
    lines += ["## 2. The run in the environment", "",
              f"Pulse: ΔV {_num(pulse['delta_v_kmh'])} km/h, peak {_num(pulse['peak_accel_g'])} g, mean "
              f"{_num(pulse['mean_accel_g'])} g. Events: maximum head retraction at "
              f"{_num(summary['events']['max_head_retraction_s'])} s, pelvis leaves the seat back at "
              f"{_num(summary['events']['pelvis_seatback_separation_s'])} s. Figures in the layout of the paper's "
              "Figs 11-13 and 15 (signs: SAE J211, x forward, z down, + rotation = rearward/extension).", ""]
    for f in figs:
        lines += [f"![{f.stem}]({f.as_posix()})", ""]
    lines += ["![stick figure at successive instants (Fig. 14)](motion.png)", ""]
    lines += _high_severity_md(hs, have_hs_motion)
    lines += _parameters_md(rep.parameters, rep.source_class_counts)
    lines += _sensitivity_md(rep.sensitivity, top=5)
    lines += [f"Model runs and analysis took {rep.elapsed_s:.1f} s.", ""]
    return "\n".join(lines)
