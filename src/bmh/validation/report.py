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

import datetime
import json
import math
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bmh import summary_schema
from bmh.calibration.targets import TargetSet, load_targets, score
from bmh.errors import InputError, SimulationError
from bmh.fsutil import json_safe, output_directory
from bmh.validation.checks import (
    DEFAULT_END_STOP_MARGIN_DEG,
    SOURCE_CLASSES,
    end_stop_excursions,
    high_severity,
    parameter_listing,
)
from bmh.validation.render import SENSITIVITY_FAILED_WARN, report_md, version, write_design_csv

__all__ = ["DEFAULT_END_STOP_MARGIN_DEG", "SENSITIVITY_FAILED_WARN", "SOURCE_CLASSES", "ValidationReport",
           "end_stop_excursions", "validate"]

DEFAULT_TARGETS = ("himmetoglu2009_physio", "himmetoglu2009_bmh", "representative_volunteer")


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
    t0 = time.perf_counter()
    plan = _plan(model, environment, targets, high_severity_kmh=high_severity_kmh,
                 end_stop_margin_deg=end_stop_margin_deg, end_stop_joints=end_stop_joints, sensitivity=sensitivity,
                 sensitivity_parameters=sensitivity_parameters, sensitivity_outputs=sensitivity_outputs,
                 overrides=overrides)
    od = output_directory(out_dir, overwrite=overwrite, kind="validate")  # checked before the runs
    from bmh.run import simulate

    # 1. the run in the environment, scored against every target set
    res = simulate(model, environment, overrides=plan.overrides)
    objectives, rows = _score_target_sets(plan.sets, res, model, environment, plan.overrides)
    # 2. the high-severity run
    hs, hs_ds = _high_severity_step(plan, res)
    # 3. parameters
    listed, counts = parameter_listing(model, environment, plan.overrides)
    # 4. sensitivity
    sens = _sensitivity_step(plan, trajectories=sensitivity_trajectories, levels=sensitivity_levels, seed=seed,
                             executor=executor)
    sens_public = None if sens is None else {k: v for k, v in sens.items() if k not in ("samples_u", "values", "failures")}

    first_pass = all(r["pass"] for r in rows[plan.sets[0].name])
    all_pass = bool(first_pass and hs["pass"])
    elapsed = time.perf_counter() - t0
    report = ValidationReport(Path(out_dir), all_pass, rows, objectives, hs, sens_public, listed, counts,
                              res.summary, elapsed)

    with od as tmp:
        _write_report_folder(tmp, report, plan.sets, res, hs_ds=hs_ds, sens=sens, model=model,
                             environment=environment, overrides=plan.overrides, first_pass=first_pass)
    report.elapsed_s = time.perf_counter() - t0
    return report


@dataclass(frozen=True)
class _Plan:
    """The checked inputs of one :func:`validate` call (all checked before any run)."""

    model: str | Path
    environment: str | Path
    sets: list[TargetSet]
    high_severity_kmh: float
    end_stop_margin_deg: float
    end_stop_joints: list[str] | None
    overrides: dict[str, Any]
    sensitivity_parameters: list[Any] | None  # None: no screening
    sensitivity_outputs: list[str] | None


def _plan(model: str | Path, environment: str | Path, targets: Any, *, high_severity_kmh: float,
          end_stop_margin_deg: float, end_stop_joints: Sequence[str] | None, sensitivity: bool,
          sensitivity_parameters: list[Any] | None, sensitivity_outputs: Sequence[str] | None,
          overrides: Mapping[str, Any] | None) -> _Plan:
    """Check :func:`validate`'s arguments (target sets, numbers, joint names, the screening's
    parameters and outputs) against the model, before the output folder or any run."""
    from bmh.model import load_case

    sets = _resolve_targets(targets)
    hs_kmh = _finite("high_severity_kmh", high_severity_kmh, positive=True)
    margin = _finite("end_stop_margin_deg", end_stop_margin_deg)
    ov = dict(overrides or {})
    mspec, _ = load_case(model, environment, overrides=ov)
    joint_names = [j.name for j in mspec.joints]
    joints = None
    if end_stop_joints is not None:
        joints = [str(j) for j in end_stop_joints]
        for j in joints:
            if j not in joint_names:
                raise InputError(f"end_stop_joints: {j!r} is not a joint of the model, expected one of {joint_names}")
    sens_defs, sens_outputs = (_sensitivity_inputs(sets[0], model, environment, sensitivity_parameters,
                                                   sensitivity_outputs) if sensitivity else (None, None))
    return _Plan(model, environment, sets, hs_kmh, margin, joints, ov, sens_defs, sens_outputs)


def _high_severity_step(plan: _Plan, res: Any) -> tuple[dict[str, Any], Any]:
    """The high-severity check: the environment's pulse scaled from the run's delta-V to
    ``plan.high_severity_kmh`` (its result and the run's responses, None if it failed)."""
    dv = float(res.summary["pulse"]["delta_v_kmh"])
    if not dv > 0:
        raise InputError(f"high-severity check: the environment's pulse has delta-V {dv!r} km/h, cannot scale it")
    return high_severity(plan.model, plan.environment, plan.overrides, plan.high_severity_kmh / dv,
                         plan.high_severity_kmh, plan.end_stop_margin_deg, plan.end_stop_joints)


def _sensitivity_step(plan: _Plan, *, trajectories: int, levels: int, seed: int,
                      executor: Executor | None) -> dict[str, Any] | None:
    """The Morris screening of the plan's parameters and outputs (None when switched off)."""
    if plan.sensitivity_parameters is None or plan.sensitivity_outputs is None:
        return None
    from bmh.study.sensitivity import morris_screening

    return morris_screening(plan.sensitivity_parameters, plan.sensitivity_outputs, model=plan.model,
                            environment=plan.environment, trajectories=trajectories, levels=levels, seed=seed,
                            executor=executor, overrides=plan.overrides)


def _sensitivity_inputs(first: TargetSet, model: str | Path, environment: str | Path,
                        sensitivity_parameters: list[Any] | None,
                        sensitivity_outputs: Sequence[str] | None) -> tuple[list[Any], list[str]]:
    """The parameters and summary outputs of the Morris screening (validate's defaults: the
    first target set's calibration parameters and its quantities but the pulse's)."""
    from bmh.calibration.calibrate import parameter_defs

    if sensitivity_parameters is not None:
        sens_defs = list(sensitivity_parameters)
    else:
        if not first.parameters:
            raise InputError(f"sensitivity: the first target set {first.name!r} has no [calibration] parameters; "
                             "put one that has first, or switch the sensitivity off (--no-sensitivity)")
        sens_defs = parameter_defs(first, model, environment)
    if sensitivity_outputs is not None:
        sens_outputs = [str(q) for q in sensitivity_outputs]
        for q in sens_outputs:  # a typo would screen an output no run produces
            if summary_schema.find(q) is None:
                raise InputError(f"sensitivity_outputs: {q!r} is not a number of summary.json; nearest valid "
                                 f"path: {summary_schema.nearest(q)[0]!r} (docs/summary_schema.md)")
    else:
        sens_outputs = list(dict.fromkeys(t.quantity for t in first.targets
                                          if not t.quantity.startswith("pulse.") and not t.scenario))
    return sens_defs, sens_outputs


def _score_target_sets(sets: Sequence[TargetSet], res: Any, model: str | Path, environment: str | Path,
                       overrides: Mapping[str, Any]) -> tuple[dict[str, float], dict[str, list[dict[str, Any]]]]:
    """The run ``res`` and each set's scenario runs scored against every target set: the
    objectives and the rows by set name (one run per distinct scenario across the sets)."""
    from bmh.calibration.calibrate import scenario_summary
    from bmh.validation.components import stemper_summary

    rows: dict[str, list[dict[str, Any]]] = {}
    objectives: dict[str, float] = {}
    scen_cache: dict[Any, Any] = {}
    for ts in sets:
        scen = {}
        for name in ts.scenario_names():  # e.g. the 35 km/h run a target refers to
            sc = ts.scenarios[name]  # one run per distinct scenario (and what its summary must hold)
            qs = [t.quantity for t in ts.targets if t.scenario == name]
            key = (sc.pulse_scale, sc.model, sc.environment, sc.neck_of_case,
                   any(q.startswith("criteria.") for q in qs), any(q.startswith("stemper.") for q in qs))
            if key not in scen_cache:
                try:
                    scen_cache[key] = scenario_summary(ts, name, str(model), str(environment), overrides or {})
                except SimulationError:
                    scen_cache[key] = {}
            scen[name] = scen_cache[key]
        base = res.summary
        if any(t.quantity.startswith("stemper.") for t in ts.targets if not t.scenario):
            base = {**base, "stemper": stemper_summary(res.responses)}
        objectives[ts.name], rows[ts.name] = score(base, ts, scen)
    return objectives, rows


def _write_report_folder(tmp: Path, report: ValidationReport, sets: Sequence[TargetSet], res: Any, *, hs_ds: Any,
                         sens: Mapping[str, Any] | None, model: str | Path, environment: str | Path,
                         overrides: Mapping[str, Any], first_pass: bool) -> None:
    """The report folder's files: plots, motion strips, the sensitivity chart and runs,
    report.md and validation.json."""
    from bmh import plots as plotmod
    from bmh.run import json_default

    figs = plotmod.write_plots(res.responses, tmp / "plots", summary=res.summary)
    plotmod.write_motion_strip(res.responses, tmp / "motion.png")
    if hs_ds is not None:
        plotmod.write_motion_strip(hs_ds, tmp / "motion_high_severity.png")
    if sens is not None:
        from bmh.study.sensitivity import write_morris_chart

        write_morris_chart(sens, tmp / "sensitivity.png")
        write_design_csv(sens, tmp / "sensitivity_runs.csv")
    md = report_md(report, list(sets), model, environment, overrides, [f.relative_to(tmp) for f in figs],
                    hs_ds is not None, res.summary)
    (tmp / "report.md").write_text(md, encoding="utf-8")
    doc = {
        "report": "bmh-validation",
        "bmh_version": version(),
        "generated_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "model": str(model), "environment": str(environment), "overrides": overrides,
        "all_pass": report.all_pass,
        "verdict": {"targets": sets[0].name, "targets_pass": first_pass, "high_severity_pass": bool(report.high_severity["pass"])},
        "targets": {ts.name: {"description": ts.description, "source_path": ts.source_path,
                              "objective": report.objectives[ts.name], "all_pass": all(r["pass"] for r in report.rows[ts.name]),
                              "rows": report.rows[ts.name]} for ts in sets},
        "high_severity": report.high_severity,
        "parameters": {"source_class_counts": report.source_class_counts, "listed": report.parameters},
        "sensitivity": report.sensitivity,
        "summary": res.summary,
        "elapsed_s": report.elapsed_s,
    }
    (tmp / "validation.json").write_text(json.dumps(json_safe(doc), indent=2, default=json_default) + "\n",
                                         encoding="utf-8")
