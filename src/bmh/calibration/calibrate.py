"""Identify model parameters from targets with CMA-ES (the `cma` package).

- The parameters are a named subset of the model and environment files; each carries
  physiological ``bounds`` (with ``bounds_source``) in its file. The optimiser works on
  u in [0, 1]^n (log scale for a parameter whose bounds span a factor of 10 or more);
  a list of paths in the targets file is one parameter shared by all of them.
- Runs go through the one executor interface (:func:`bmh.study.make_executor`): local
  processes by default, a Dask cluster on request.
- Every evaluation is appended to the journal (``OUT/journal.jsonl``, :mod:`bmh.study.journal`:
  JSON lines, flushed and fsynced, one writer per folder). A rerun
  with the same journal replays the CMA-ES generations from it and evaluates only what is
  missing, so an interrupted calibration resumes, and a fixed seed gives the same result.
- The runs use the fast path of :mod:`bmh.case` (one parsed case, no warm start:
  bit-identical to :func:`bmh.run.simulate`), several evaluations per task.
- The output folder holds the journal while the calibration runs and, at the end, the
  calibrated model and environment files (``<model>_calibrated.toml``,
  ``<environment>_calibrated.toml``: calibrated values marked ``calibrated: <targets>``,
  the description saying so) and ``calibration.json`` (objective, per-target rows,
  parameters, evaluations, time); each file is written complete or not at all.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from bmh.calibration.targets import TargetSet, load_targets, score
from bmh.errors import BmhError, InputError
from bmh.model import load_case
from bmh.model.spec import Parameter
from bmh.study.params import ParamDef
from bmh.tomledit import literal, set_entries

__all__ = ["CalibrationResult", "ParamDef", "calibrate", "evaluate_point", "parameter_defs"]

FAILED_OBJECTIVE = 1e4
JOURNAL = "journal.jsonl"


def parameter_defs(targets: TargetSet, model: str | Path, environment: str | Path) -> list[ParamDef]:
    """The calibration parameters with their bounds, read from the model/environment files."""
    if not targets.parameters:
        raise InputError(f"targets {targets.name!r}: no [calibration] parameters to identify")
    mspec, espec = load_case(model, environment)
    known: dict[str, Parameter] = {p.path: p for p in (*mspec.parameters, *espec.parameters)}
    defs = []
    for group in targets.parameters:
        ps = []
        for path in group:
            if path not in known:
                raise InputError(f"calibration parameter {path!r}: not a parameter of the model or environment")
            p = known[path]
            if p.bounds is None:
                raise InputError(f"calibration parameter {path!r}: has no bounds in its file (add bounds and bounds_source)")
            ps.append(p)
        first = ps[0]
        for p in ps[1:]:
            if p.bounds != first.bounds or p.unit != first.unit:
                raise InputError(f"calibration parameter group {list(group)}: {p.path!r} has other bounds or unit than {first.path!r}")
        if first.bounds is None or isinstance(first.value, bool) or not isinstance(first.value, (int, float)):
            raise InputError(f"calibration parameter {first.path!r}: {first.value!r}, expected one number with bounds")
        lo, hi = first.bounds
        log = lo > 0 and hi / lo >= 10.0
        defs.append(ParamDef(tuple(group), lo, hi, log, float(first.value), first.unit, first.bounds_source))
    return defs


def overrides_for(defs: list[ParamDef], u: np.ndarray) -> dict[str, float]:
    out: dict[str, float] = {}
    for d, ui in zip(defs, u):
        v = d.value(ui)
        for p in d.paths:
            out[p] = v
    return out


def scenario_case(targets: TargetSet, name: str, model: str, environment: str) -> tuple[str, str, float]:
    """(model, environment, pulse scale) of scenario ``name`` ("" = the case itself)."""
    if name == "":
        return str(model), str(environment), 1.0
    sc = targets.scenarios[name]
    return (str(sc.model or model), str(sc.environment or environment), float(sc.pulse_scale))


def scenario_overrides(targets: TargetSet, name: str, model: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The overrides a scenario's run gets: the case's own (the case or a scaled pulse), the
    case's neck mapped onto the head-neck model (``neck_of_case``) or none (another case)."""
    sc = targets.scenarios.get(name) if name else None
    if sc is None or sc.model is None:
        return dict(overrides)
    if sc.neck_of_case:
        from bmh.head_neck import head_neck_overrides

        return head_neck_overrides(model, overrides=overrides)
    return {}


def _case_specs(model: str, environment: str, targets: TargetSet) -> dict[str, Any]:
    """One fast-path case per scenario ("" = the case itself), keeping the target quantities.

    No warm start: a calibration is bit-identical to one built on :func:`bmh.run.simulate`."""
    from bmh.case import CaseSpec

    specs = {}
    for name in ["", *targets.scenario_names()]:
        qs = tuple(sorted({t.quantity for t in targets.targets if t.scenario == name}))
        m, e, scale = scenario_case(targets, name, model, environment)
        specs[name] = CaseSpec(m, e, pulse_scale=scale, responses=qs, warm_start=False)
    return specs


def _nest(values: Mapping[str, Any]) -> dict[str, Any]:
    """{"a.b.c": 1} -> {"a": {"b": {"c": 1}}}: a summary holding only the kept values."""
    out: dict[str, Any] = {}
    for path, v in values.items():
        node = out
        keys = path.split(".")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = v
    return out


def _score_one(cases: Mapping[str, Any], overrides: Mapping[str, float], targets: TargetSet) -> dict[str, Any]:
    from bmh.case import get_case

    model = cases[""].model
    try:
        summaries = {name: _nest(get_case(spec).simulate(scenario_overrides(targets, name, model, overrides))["responses"])
                     for name, spec in cases.items()}
    except BmhError as exc:
        return {"objective": FAILED_OBJECTIVE, "values": {}, "rows": [], "error": " ".join(str(exc).split())}
    base = summaries.pop("")
    f, rows = score(base, targets, summaries)
    return {"objective": f, "rows": rows, "error": None,
            "values": {(r["scenario"] + ":" if r["scenario"] else "") + r["quantity"]: r["model"] for r in rows}}


def evaluate_chunk(context: tuple[Mapping[str, Any], TargetSet], chunk: Sequence[tuple[Any, Mapping[str, float]]]) -> list[dict[str, Any]]:
    """Score the points ``[(key, overrides), ...]`` of one task (top level: runs in workers)."""
    cases, targets = context
    return [{"key": key, **_score_one(cases, overrides, targets)} for key, overrides in chunk]


def evaluate_point(model: str, environment: str, overrides: Mapping[str, float], targets: TargetSet) -> dict[str, Any]:
    """One model run (and its scenarios) and its score."""
    return _score_one(_case_specs(model, environment, targets), overrides, targets)


def scenario_summary(targets: TargetSet, name: str, model: str, environment: str,
                     overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The summary of scenario ``name`` ("" = the case) by :func:`bmh.run.simulate`, with
    what its targets name (criteria, the Stemper ratings of the head-neck case)."""
    from bmh.run import simulate

    m, e, scale = scenario_case(targets, name, model, environment)
    qs = [t.quantity for t in targets.targets if t.scenario == name]
    res = simulate(m, e, overrides=scenario_overrides(targets, name, model, overrides) or None,
                   criteria=any(q.startswith("criteria.") for q in qs), pulse_scale=scale)
    summary = dict(res.summary)
    if any(q.startswith("stemper.") for q in qs):
        from bmh.head_neck import stemper_summary

        summary["stemper"] = stemper_summary(res.responses)
    return summary


def run_and_score(model: str, environment: str, overrides: Mapping[str, float],
                  targets: TargetSet) -> tuple[float, list[dict[str, Any]], dict[str, Any]]:
    """Run the case and every scenario its targets need with :func:`bmh.run.simulate` and
    score them (raises BmhError): the reference the fast path is tested against."""
    base = scenario_summary(targets, "", model, environment, overrides)
    scen = {name: scenario_summary(targets, name, model, environment, overrides) for name in targets.scenario_names()}
    f, rows = score(base, targets, scen)
    return f, rows, base


@dataclass
class CalibrationResult:
    targets: TargetSet
    parameters: list[ParamDef]
    best_u: np.ndarray
    best_overrides: dict[str, float]
    objective: float
    initial_objective: float
    rows: list[dict[str, Any]]
    evaluations: int
    evaluated_now: int
    elapsed_s: float
    out_dir: Path
    files: tuple[str, ...] = ()


def _journal_header(targets: TargetSet, defs: list[ParamDef], *, seed: int, popsize: int, sigma0: float,
                    refine: float, max_ev: int, model: str, environment: str) -> dict[str, Any]:
    return {"targets": targets.name, "model": str(model), "environment": str(environment),
            "seed": seed, "popsize": popsize, "sigma0": sigma0, "refine": refine, "max_evaluations": max_ev,
            "scenarios": {k: dataclasses.asdict(v) for k, v in targets.scenarios.items()},
            "parameters": [[list(d.paths), d.lower, d.upper, d.log, d.initial] for d in defs]}


def calibrate(
    targets: str | Path | TargetSet,
    out_dir: str | Path,
    *,
    model: str | Path | None = None,
    environment: str | Path | None = None,
    journal: str | Path | None = None,
    executor: Executor | None = None,
    max_evaluations: int | None = None,
    seed: int | None = None,
    progress: Callable[..., None] | None = None,
    notify: Callable[[str], None] | None = None,
    overwrite: bool = False,
) -> CalibrationResult:
    """Calibrate the parameters named in ``targets`` and write ``out_dir``.

    ``model``/``environment`` default to the targets file's; ``journal`` to
    ``<out_dir>/journal.jsonl`` (an existing one of the same calibration is resumed: only
    missing evaluations are computed); ``executor`` to a serial one. The folder rule is
    :func:`bmh.fsutil.output_directory`'s (kind ``calibrate``; the journal and its lock are
    kept while the results are replaced; ``overwrite`` writes into a folder holding other
    files, keeping them), checked before any run.

    The budget ``max_evaluations`` counts the CMA-ES evaluations exactly (the last
    generation of a phase is cut to it); the starting point is evaluated once more, as
    the reference ``initial_objective``. ``progress(done, total, best, computed)`` is
    called after every generation: ``done`` of ``total`` evaluations (start point
    included), ``computed`` of them in this call (the others replayed from the journal).
    """
    from bmh.study.engine import chunk_size_for, run_chunks
    from bmh.study.executor import SerialExecutor, worker_count
    from bmh.study.journal import Journal
    from bmh.study.optimise import cmaes, replayed

    ts = targets if isinstance(targets, TargetSet) else load_targets(targets)
    model = str(model or ts.model)
    environment = str(environment or ts.environment)
    defs = parameter_defs(ts, model, environment)
    settings = dict(ts.settings)
    seed = int(seed if seed is not None else settings.get("seed", 1))
    max_ev = int(max_evaluations if max_evaluations is not None else settings.get("max_evaluations", 2000))
    popsize = int(settings.get("popsize", 4 + int(3 * math.log(len(defs)))))
    sigma0 = float(settings.get("sigma0", 0.25))
    if max_ev < popsize:
        raise InputError(f"max_evaluations {max_ev}: expected at least one generation ({popsize})")
    out = Path(out_dir)
    jpath = Path(journal) if journal is not None else out / JOURNAL
    refine = float(settings.get("refine", 0.2))
    from bmh.fsutil import output_directory
    from bmh.study.journal import LOCK_NAME

    preserve = [JOURNAL, LOCK_NAME] if jpath.resolve().parent == out.resolve() else []
    # a journal in the folder takes its lock (bmh.study.journal.Journal); else the folder takes it here
    od = output_directory(out, overwrite=overwrite, kind="calibrate", preserve=preserve, lock=not preserve)
    header = _journal_header(ts, defs, seed=seed, popsize=popsize, sigma0=sigma0, refine=refine, max_ev=max_ev,
                             model=model, environment=environment)
    ex = executor or SerialExecutor()
    workers = worker_count(ex)
    cases = _case_specs(model, environment, ts)
    context = (cases, ts)
    x0 = [d.u(d.initial) for d in defs]
    # phase 0: global search with sigma0 on 60 % of the budget; phase 1: a local CMA-ES
    # restarted from the best point with refine*sigma0 on the rest
    budgets = [int(0.6 * max_ev), max_ev - int(0.6 * max_ev)] if refine > 0 else [max_ev]
    total = max_ev + 1
    t0 = time.perf_counter()
    best_f, best_u, best_rows = math.inf, np.array(x0), []
    n_total, n_now = 0, 0
    with Journal(jpath, header, kind="bmh-calibration", what="bmh calibrate", notify=notify) as jf:
        done = {}
        for rec in jf.records:
            try:
                done[(int(rec["phase"]), int(rec["generation"]), int(rec["member"]))] = rec
            except (KeyError, TypeError, ValueError):
                raise InputError(f"journal {str(jpath)!r}: a record without phase/generation/member; "
                                 "it was not written by this version of bmh calibrate") from None

        def evaluate(points: list[tuple[tuple[int, int, int], np.ndarray]]) -> dict[tuple[int, int, int], dict[str, Any]]:
            nonlocal n_now
            res: dict[tuple[int, int, int], dict[str, Any]] = {}
            todo = []
            for key, x in points:
                rec = replayed(done, key, x)
                if rec is not None:
                    res[key] = dict(rec)
                else:
                    todo.append((key, overrides_for(defs, x)))
            xs = dict(points)

            def on_done(chunk, results):
                nonlocal n_now
                recs = []
                for r in results:
                    ph, g, m = r["key"]
                    recs.append({"phase": ph, "generation": g, "member": m, "u": [float(v) for v in xs[r["key"]]],
                                 "objective": r["objective"], "values": r["values"], "rows": r["rows"],
                                 "error": r["error"]})
                jf.append(recs)
                for rec in recs:
                    res[(rec["phase"], rec["generation"], rec["member"])] = rec
                n_now += len(recs)

            def on_lost(chunk, msg):
                return [{"key": key, "objective": FAILED_OBJECTIVE, "values": {}, "rows": [], "error": msg}
                        for key, _ in chunk]

            run_chunks(ex, evaluate_chunk, context, todo, chunk_size=chunk_size_for(len(todo), workers),
                       workers=workers, on_done=on_done, on_lost=on_lost, what="calibration")
            return res

        init = evaluate([((-1, 0, 0), np.array(x0))])[(-1, 0, 0)]
        n_total += 1
        if init["error"] is None:
            best_f, best_rows = float(init["objective"]), init["rows"]
        if progress is not None:
            progress(n_total, total, best_f, n_now)
        def generation(phase: int, gen: int, X: list[np.ndarray]) -> list[float]:
            nonlocal best_f, best_u, best_rows, n_total
            res = evaluate([((phase, gen, i), X[i]) for i in range(len(X))])
            F = [float(res[(phase, gen, i)]["objective"]) for i in range(len(X))]
            for i, f in enumerate(F):
                if f < best_f:
                    best_f, best_u, best_rows = f, np.array(X[i]), res[(phase, gen, i)]["rows"]
            n_total += len(X)
            if progress is not None:
                progress(n_total, total, best_f, n_now)
            return F

        for phase, budget in enumerate(budgets):
            start = list(x0) if phase == 0 else [float(v) for v in best_u]
            sig = sigma0 if phase == 0 else sigma0 * refine
            cmaes(start, sig, seed=seed + phase, popsize=popsize, budget=budget,
                  evaluate=functools.partial(generation, phase), options={"maxfevals": budget})
    best = overrides_for(defs, best_u)
    if not best_rows:
        raise InputError("calibration: no evaluation succeeded (every run failed); see the journal's error messages")
    elapsed = time.perf_counter() - t0
    result = CalibrationResult(ts, defs, best_u, best, best_f, float(init["objective"]), best_rows, n_total, n_now,
                               elapsed, out)
    result.files = _write_outputs(result, model, environment, od)
    for line in od.notes():
        (notify or (lambda m: None))(line)
    return result


def _source_text(spec_source: str) -> str:
    if spec_source.startswith("bmh:"):
        return resources.files("bmh.data").joinpath(spec_source[4:]).read_text(encoding="utf-8")
    return Path(spec_source).read_text(encoding="utf-8-sig")


def set_values_in_toml(text: str, values: Mapping[str, float], label: str) -> tuple[str, list[str]]:
    """Replace ``value`` and ``source`` of the parameters at ``values``' paths in TOML text,
    keeping every comment and the layout (:func:`bmh.tomledit.set_entries`, ``tomlkit``).
    Returns the new text and the paths not found in it."""
    edits = {path: {"value": literal(f"{v:.6g}"),
                    "source": lambda old: f"calibrated: {label} (first estimate: {old})"}
             for path, v in values.items()}
    return set_entries(text, edits)


def calibrated_name(source_path: str) -> str:
    """File stem of a calibrated copy: ``bmh50m_first_estimate.toml`` -> ``bmh50m_calibrated``."""
    stem = Path(source_path.split(":", 1)[-1]).stem
    for suffix in ("_first_estimate", "_calibrated"):
        stem = stem.removesuffix(suffix)
    return f"{stem}_calibrated"


def set_meta(text: str, name: str, description: str) -> str:
    """Replace ``[meta] name`` and ``description`` in TOML text (tomlkit keeps comments/layout)."""
    import tomlkit

    doc = tomlkit.parse(text)
    if "meta" in doc:
        doc["meta"]["name"] = name
        doc["meta"]["description"] = description
    return tomlkit.dumps(doc)


def _write_outputs(res: CalibrationResult, model: str, environment: str, od: Any) -> tuple[str, ...]:
    """Write the calibrated model and environment files and calibration.json into the
    output folder (``od``: :func:`bmh.fsutil.output_directory`; all files or none)."""
    from bmh.run import json_default

    mspec, espec = load_case(model, environment)
    label = f"{res.targets.name} by bmh calibrate"
    rest = dict(res.best_overrides)
    files: list[tuple[str, str]] = []
    for spec in (mspec, espec):
        text, missing = set_values_in_toml(_source_text(spec.source_path), rest, label)
        rest = {k: rest[k] for k in missing}
        stem = calibrated_name(spec.source_path)
        desc = (f"{spec.name} calibrated by `bmh calibrate {res.targets.name}` (objective {res.initial_objective:.4g} "
                f"-> {res.objective:.4g} after {res.evaluations} evaluations) from {spec.source_path}")
        files.append((f"{stem}.toml", set_meta(text, stem, desc)))
    if rest:
        raise InputError(f"calibrated parameters not found in the files: {sorted(rest)}")
    report = {
        "targets": res.targets.name, "targets_source": res.targets.source_path,
        "model": str(model), "environment": str(environment),
        "files": [f for f, _ in files],
        "objective": res.objective, "initial_objective": res.initial_objective,
        "evaluations": res.evaluations, "evaluated_in_this_call": res.evaluated_now,
        "elapsed_s": res.elapsed_s,
        "parameters": [{"paths": list(d.paths), "value": d.value(u), "initial": d.initial, "unit": d.unit,
                        "bounds": [d.lower, d.upper], "log_scale": d.log, "bounds_source": d.bounds_source}
                       for d, u in zip(res.parameters, res.best_u)],
        "rows": res.rows,
        "all_pass": all(r["pass"] for r in res.rows),
    }
    with od as tmp:
        for name, text in files:
            (tmp / name).write_text(text, encoding="utf-8")
        (tmp / "calibration.json").write_text(json.dumps(report, indent=2, default=json_default) + "\n",
                                              encoding="utf-8")
    return tuple(f for f, _ in files)
