"""The validation report: targets, paper-style plots, the high-severity check, parameter
provenance and a Morris sensitivity screening, in one folder.

:func:`validate` runs the model in its environment (the JARI rigid-seat test by default),
scores the run against one or more target sets (:func:`bmh.calibration.targets.score`),
runs the same model under the pulse scaled to a high severity (35 km/h by default, the
check of Himmetoglu et al. 2009, §3.3: the stiffness functions must "not bottom out"),
lists the parameters with their source classes, optionally screens the calibration
parameters with the Morris method (:func:`bmh.study.sensitivity.morris_screening`) and
writes, completely or not at all (:func:`bmh.fsutil.output_directory`):

==============================  ==========================================================
``report.md``                   the report (tables, embedded images)
``validation.json``             everything in the report, machine-readable
``plots/*.png``                 the paper-style figures of the run (:func:`bmh.plots.write_plots`)
``motion.png``                  stick figure at successive instants (Fig. 14)
``motion_high_severity.png``    the same for the high-severity run (if it ran through)
``sensitivity.png``             Morris mu* bar chart per output (with sensitivity)
``sensitivity_runs.csv``        the Morris design: unit-cube samples, outputs, failures
==============================  ==========================================================

Definitions and the reasoning behind the end-stop margin: ``docs/validation.md``.
"""

from __future__ import annotations

import csv
import datetime
import json
import math
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bmh.calibration.targets import TargetSet, load_targets, score
from bmh.errors import InputError, SimulationError
from bmh.fsutil import json_safe, output_directory

__all__ = ["DEFAULT_END_STOP_MARGIN_DEG", "SOURCE_CLASSES", "ValidationReport", "end_stop_excursions", "validate"]

DEFAULT_END_STOP_MARGIN_DEG = 5.0
"""Largest allowed rotation of a joint beyond its ROM limit in the high-severity run [deg].

Reasoning (``docs/validation.md``): an end stop that works lets the joint run a few degrees
past its limit while the torque rises steeply -- the neck stops are estimated to reach the
paper's 150 N m (SEED §3.3) within about 3 deg past the ROM limit -- so 5 deg leaves room for
the stop's own compliance. More than 5 deg past the limit is more than the whole equivalent ROM
of T3 or T5 (4.3 deg, 4 deg; SEED Table 3), 40 % of a neck joint's extension range
(12.5 deg) and a fifth of the widest torso range (T11-T12, 24 deg): the joint is no longer
held by its stop, it has bottomed out.
"""

SOURCE_CLASSES = ("seed", "src", "derived", "estimate", "calibrated", "user")
"""Source classes of the model files (``docs/model.md``), in report order."""

DEFAULT_TARGETS = ("himmetoglu2009_bmh", "representative_volunteer")

SENSITIVITY_FAILED_WARN = 0.2
"""Fraction of failed Morris runs above which the report warns that the indices are unreliable."""


@dataclass
class ValidationReport:
    """What :func:`validate` found (everything is also in ``validation.json``).

    Attributes
    ----------
    out_dir : Path
        The report folder.
    all_pass : bool
        Every target of the first target set passes and the high-severity check passes.
    rows : dict
        Target-set name -> the rows of :func:`bmh.calibration.targets.score`.
    objectives : dict
        Target-set name -> objective (sum of squared normalised errors).
    high_severity : dict
        The high-severity check (see :func:`validate`).
    sensitivity : dict or None
        The Morris screening (:func:`bmh.study.sensitivity.morris_screening`, without the
        raw design), or None when not run.
    parameters : list of dict
        Every calibrated parameter and every parameter with bounds.
    source_class_counts : dict
        Number of parameters (model and environment) per source class.
    summary : dict
        Summary of the run in the environment (as ``summary.json`` of ``bmh run``).
    elapsed_s : float
        Wall time of :func:`validate`.
    """

    out_dir: Path
    all_pass: bool
    rows: dict[str, list[dict[str, Any]]]
    objectives: dict[str, float]
    high_severity: dict[str, Any]
    sensitivity: dict[str, Any] | None
    parameters: list[dict[str, Any]] = field(default_factory=list)
    source_class_counts: dict[str, int] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict, repr=False)
    elapsed_s: float = 0.0


# --------------------------------------------------------------------------- checks


def end_stop_excursions(ds: Any, margin_deg: float, joints: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Largest rotation of each joint beyond its ROM limits.

    Parameters
    ----------
    ds : xarray.Dataset
        Responses with ``joint_deflection_deg(time_s, joint)``, ``joint_rom_lower_deg(joint)``
        and ``joint_rom_upper_deg(joint)``.
    margin_deg : float
        Allowed excursion beyond the ROM limit [deg].
    joints : sequence of str, optional
        Joints that count for pass/fail (default: all); the others are reported with
        ``checked = False``.

    Returns
    -------
    list of dict
        Per joint: ``joint``, ``rom_lower_deg``, ``rom_upper_deg``, ``min_deflection_deg``,
        ``max_deflection_deg``, ``excursion_deg`` (largest of ``max - upper`` and
        ``lower - min``, 0 if the joint stayed inside its ROM), ``side`` (``"extension"``,
        ``"flexion"`` or ``"inside"``), ``t_excursion_s`` (time of that extreme), ``checked``
        and ``pass`` (``excursion_deg <= margin_deg``, True for unchecked joints).
    """
    names = [str(j) for j in ds["joint"].values]
    d = np.asarray(ds["joint_deflection_deg"].values, dtype=float)
    lo = np.asarray(ds["joint_rom_lower_deg"].values, dtype=float)
    hi = np.asarray(ds["joint_rom_upper_deg"].values, dtype=float)
    t = np.asarray(ds["time_s"].values, dtype=float)
    checked = set(names if joints is None else joints)
    out = []
    for k, name in enumerate(names):
        i_max, i_min = int(np.argmax(d[:, k])), int(np.argmin(d[:, k]))
        over_hi, over_lo = float(d[i_max, k] - hi[k]), float(lo[k] - d[i_min, k])
        if over_hi <= 0 and over_lo <= 0:
            exc, side, ti = 0.0, "inside", None
        elif over_hi >= over_lo:
            exc, side, ti = over_hi, "extension", float(t[i_max])
        else:
            exc, side, ti = over_lo, "flexion", float(t[i_min])
        is_checked = name in checked
        out.append({"joint": name, "rom_lower_deg": float(lo[k]), "rom_upper_deg": float(hi[k]),
                    "min_deflection_deg": float(d[i_min, k]), "max_deflection_deg": float(d[i_max, k]),
                    "excursion_deg": exc, "side": side, "t_excursion_s": ti, "checked": is_checked,
                    "pass": bool(exc <= margin_deg) if is_checked else True})
    return out


def _high_severity(model: Any, environment: Any, overrides: Mapping[str, Any] | None, pulse_scale: float,
                   delta_v_kmh: float, margin_deg: float, joints: Sequence[str] | None) -> tuple[dict[str, Any], Any]:
    from bmh.run import simulate

    hs: dict[str, Any] = {"delta_v_kmh_requested": delta_v_kmh, "pulse_scale": pulse_scale,
                          "end_stop_margin_deg": margin_deg, "checked_joints": None if joints is None else list(joints)}
    try:
        res = simulate(model, environment, overrides=overrides, pulse_scale=pulse_scale, criteria=False)
    except SimulationError as exc:
        hs.update(numerical_failure=True, error=" ".join(str(exc).split()), delta_v_kmh=None, peak_accel_g=None,
                  joints=[], worst_joint=None, max_excursion_deg=None, **{"pass": False})
        return hs, None
    rows = end_stop_excursions(res.responses, margin_deg, joints)
    checked = [r for r in rows if r["checked"]]
    worst = max(checked, key=lambda r: r["excursion_deg"]) if checked else None
    hs.update(numerical_failure=False, error=None,
              delta_v_kmh=float(res.summary["pulse"]["delta_v_kmh"]),
              peak_accel_g=float(res.summary["pulse"]["peak_accel_g"]),
              joints=rows, worst_joint=None if worst is None else worst["joint"],
              max_excursion_deg=None if worst is None else worst["excursion_deg"],
              failed_joints=[r["joint"] for r in checked if not r["pass"]],
              **{"pass": all(r["pass"] for r in checked)})
    return hs, res.responses


def _parameter_listing(model: Any, environment: Any, overrides: Mapping[str, Any] | None) -> tuple[list[dict[str, Any]], dict[str, int]]:
    from bmh.model import load_case

    mspec, espec = load_case(model, environment, overrides=overrides)
    listed = []
    counts: Counter[str] = Counter()
    for kind, params in (("model", mspec.parameters), ("environment", espec.parameters)):
        for p in params:
            counts[p.source_class] += 1
            if p.source_class == "calibrated" or p.bounds is not None:
                listed.append({"file": kind, "path": p.path, "value": p.value, "unit": p.unit,
                               "bounds": None if p.bounds is None else list(p.bounds),
                               "source_class": p.source_class, "source": p.source,
                               "bounds_source": p.bounds_source})
    ordered = {c: counts.get(c, 0) for c in SOURCE_CLASSES}
    ordered.update({c: n for c, n in sorted(counts.items()) if c not in ordered})
    return listed, ordered


# --------------------------------------------------------------------------- markdown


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
    for r in rows:
        if r["kind"] == "value":
            tv, err, tol = _num(r["target"]), _num(r["error"]), f"± {_num(r['tolerance'])}"
        else:
            tv, err, tol = "—", _num(_range_error(r)), f"[{_num(r['lower'])}, {_num(r['upper'])}]"
        out.append(f"| {_md(r['name'])} | `{r['quantity']}` | {_num(r['model'])} | {tv} | {err} | {tol} | "
                   f"{_md(r['unit'])} | {_pf(r['pass'])} | {_md(r['source'])} |")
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
            f"{f['invalid']} parameter combinations rejected by the model loader). Missing values (failed runs, or a "
            f"run that does not produce the output) are replaced by the output's mean over the successful runs, "
            "which pulls the affected elementary effects towards zero.", "",
            f"mu* (mean absolute elementary effect) and sigma are in the output's unit per full bounds range of the "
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


# --------------------------------------------------------------------------- validate


def _resolve_targets(targets: Any) -> list[TargetSet]:
    if isinstance(targets, (str, Path, TargetSet)):
        targets = (targets,)
    sets = [t if isinstance(t, TargetSet) else load_targets(t) for t in targets]
    if not sets:
        raise InputError("validate: no target sets given")
    return sets


def _finite(name: str, v: Any, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise InputError(f"{name} {v!r}: expected a finite number {'> 0' if positive else '>= 0'}")
    return float(v)


def validate(
    out_dir: str | Path,
    *,
    model: str | Path = "bmh50m",
    environment: str | Path = "jari",
    targets: Sequence[str | Path | TargetSet] | str | Path | TargetSet = DEFAULT_TARGETS,
    high_severity_kmh: float = 35.0,
    end_stop_margin_deg: float = DEFAULT_END_STOP_MARGIN_DEG,
    end_stop_joints: Sequence[str] | None = None,
    sensitivity: bool = True,
    sensitivity_trajectories: int = 10,
    sensitivity_levels: int = 4,
    sensitivity_parameters: list[Any] | None = None,
    sensitivity_outputs: Sequence[str] | None = None,
    seed: int = 1,
    overrides: Mapping[str, Any] | None = None,
    executor: Executor | None = None,
    overwrite: bool = False,
) -> ValidationReport:
    """Validate a model and write the report folder ``out_dir`` (the rule of
    :func:`bmh.fsutil.output_directory`: new, empty or bmh's own, else ``overwrite``).

    Parameters
    ----------
    out_dir : str or Path
        Report folder; written completely or not at all.
    model, environment : str or Path
        Built-in names or TOML paths (default: the BMH 50th male in the JARI rigid seat).
    targets : sequence of (name, path or TargetSet)
        Target sets to score the run against. The first one counts for ``all_pass``; the
        others are reported for comparison.
    high_severity_kmh : float
        ΔV of the high-severity run [km/h]; the environment's pulse is scaled by
        ``high_severity_kmh / ΔV`` of the run (35 / 9.3 for the built-in JARI pulse).
    end_stop_margin_deg : float
        Largest allowed rotation beyond a joint's ROM limit in the high-severity run
        [deg]; default :data:`DEFAULT_END_STOP_MARGIN_DEG` (reasoning there).
    end_stop_joints : sequence of str, optional
        Joints that count for the end-stop check (default: all); the others are reported.
    sensitivity : bool
        Run the Morris screening.
    sensitivity_trajectories, sensitivity_levels : int
        Morris trajectories (>= 2) and grid levels (even).
    sensitivity_parameters : list of ParamDef, optional
        Parameters to screen; default: the ``[calibration] parameters`` of the first
        target set (:func:`bmh.calibration.calibrate.parameter_defs`).
    sensitivity_outputs : sequence of str, optional
        Summary paths to screen; default: the quantities of the first target set except
        the pulse metrics (``pulse.*``, which no model parameter changes).
    seed : int
        Seed of the Morris design.
    overrides : mapping, optional
        Parameter overrides (``{"joints.t3.stiffness": 600.0}``, file units) for every run.
    executor : concurrent.futures.Executor, optional
        Executor for the sensitivity runs (:func:`bmh.study.make_executor`); default: this
        process.

    Returns
    -------
    ValidationReport

    Raises
    ------
    bmh.errors.InputError
        For bad arguments (unknown target set or joint, negative margin, ...).
    bmh.errors.BmhError
        If the model cannot be loaded or the run in the environment itself fails
        (a failure of the high-severity run is reported, not raised).
    """
    from bmh import plots as plotmod
    from bmh.calibration.calibrate import parameter_defs
    from bmh.model import load_case
    from bmh.run import json_default, simulate

    t0 = time.perf_counter()
    sets = _resolve_targets(targets)
    hs_kmh = _finite("high_severity_kmh", high_severity_kmh, positive=True)
    margin = _finite("end_stop_margin_deg", end_stop_margin_deg)
    overrides = dict(overrides or {})
    mspec, _ = load_case(model, environment, overrides=overrides)
    joint_names = [j.name for j in mspec.joints]
    if end_stop_joints is not None:
        end_stop_joints = [str(j) for j in end_stop_joints]
        for j in end_stop_joints:
            if j not in joint_names:
                raise InputError(f"end_stop_joints: {j!r} is not a joint of the model, expected one of {joint_names}")
    sens_defs = sens_outputs = None
    if sensitivity:
        if sensitivity_parameters is not None:
            sens_defs = list(sensitivity_parameters)
        else:
            if not sets[0].parameters:
                raise InputError(f"sensitivity: the first target set {sets[0].name!r} has no [calibration] parameters; "
                                 "put one that has first, or switch the sensitivity off (--no-sensitivity)")
            sens_defs = parameter_defs(sets[0], model, environment)
        if sensitivity_outputs is not None:
            sens_outputs = list(sensitivity_outputs)
        else:
            sens_outputs = list(dict.fromkeys(t.quantity for t in sets[0].targets
                                              if not t.quantity.startswith("pulse.") and not t.scenario))

    # 1. the run in the environment, scored against every target set
    od = output_directory(out_dir, overwrite=overwrite, kind="validate")  # checked before the runs
    res = simulate(model, environment, overrides=overrides)
    rows: dict[str, list[dict[str, Any]]] = {}
    objectives: dict[str, float] = {}
    scen_cache: dict[float, Any] = {}
    for ts in sets:
        scen = {}
        for name in ts.scenario_names():  # e.g. the 35 km/h run a target refers to
            scale = ts.scenarios[name]
            if scale not in scen_cache:
                try:
                    scen_cache[scale] = simulate(model, environment, overrides=overrides, pulse_scale=scale,
                                                 criteria=False).summary
                except SimulationError:
                    scen_cache[scale] = {}
            scen[name] = scen_cache[scale]
        objectives[ts.name], rows[ts.name] = score(res.summary, ts, scen)

    # 2. the high-severity run
    dv = float(res.summary["pulse"]["delta_v_kmh"])
    if not dv > 0:
        raise InputError(f"high-severity check: the environment's pulse has delta-V {dv!r} km/h, cannot scale it")
    hs, hs_ds = _high_severity(model, environment, overrides, hs_kmh / dv, hs_kmh, margin, end_stop_joints)

    # 3. parameters
    listed, counts = _parameter_listing(model, environment, overrides)

    # 4. sensitivity
    sens = None
    if sensitivity:
        from bmh.study.sensitivity import morris_screening

        sens = morris_screening(sens_defs, sens_outputs, model=model, environment=environment,
                                trajectories=sensitivity_trajectories, levels=sensitivity_levels, seed=seed,
                                executor=executor, overrides=overrides)
    sens_public = None if sens is None else {k: v for k, v in sens.items() if k not in ("samples_u", "values", "failures")}

    first_pass = all(r["pass"] for r in rows[sets[0].name])
    all_pass = bool(first_pass and hs["pass"])
    elapsed = time.perf_counter() - t0
    report = ValidationReport(Path(out_dir), all_pass, rows, objectives, hs, sens_public, listed, counts,
                              res.summary, elapsed)

    with od as tmp:
        figs = plotmod.write_plots(res.responses, tmp / "plots")
        plotmod.write_motion_strip(res.responses, tmp / "motion.png")
        if hs_ds is not None:
            plotmod.write_motion_strip(hs_ds, tmp / "motion_high_severity.png")
        if sens is not None:
            from bmh.study.sensitivity import write_morris_chart

            write_morris_chart(sens, tmp / "sensitivity.png")
            _write_design_csv(sens, tmp / "sensitivity_runs.csv")
        md = _report_md(report, sets, model, environment, overrides, [f.relative_to(tmp) for f in figs],
                        hs_ds is not None, res.summary)
        (tmp / "report.md").write_text(md, encoding="utf-8")
        doc = {
            "report": "bmh-validation",
            "bmh_version": _version(),
            "generated_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "model": str(model), "environment": str(environment), "overrides": overrides,
            "all_pass": all_pass,
            "verdict": {"targets": sets[0].name, "targets_pass": first_pass, "high_severity_pass": bool(hs["pass"])},
            "targets": {ts.name: {"description": ts.description, "source_path": ts.source_path,
                                  "objective": objectives[ts.name], "all_pass": all(r["pass"] for r in rows[ts.name]),
                                  "rows": rows[ts.name]} for ts in sets},
            "high_severity": hs,
            "parameters": {"source_class_counts": counts, "listed": listed},
            "sensitivity": sens_public,
            "summary": res.summary,
            "elapsed_s": elapsed,
        }
        (tmp / "validation.json").write_text(json.dumps(json_safe(doc), indent=2, default=json_default) + "\n",
                                             encoding="utf-8")
    report.elapsed_s = time.perf_counter() - t0
    return report


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("bmh")
    except Exception:  # pragma: no cover - not installed as a distribution
        return "unknown"


def _write_design_csv(sens: Mapping[str, Any], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["run", *(f"u:{p}" for p in sens["parameters"]), *sens["outputs"], "failure"])
        for i, (u, y, f) in enumerate(zip(sens["samples_u"], sens["values"], sens["failures"])):
            w.writerow([i, *(f"{x:.6g}" for x in u), *("" if v is None else f"{v:.8g}" for v in y), f or ""])


def _report_md(rep: ValidationReport, sets: list[TargetSet], model: Any, environment: Any,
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
             "for comparison. Written by `bmh validate` (bmh " + _version() + "); definitions in docs/validation.md.", ""]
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
