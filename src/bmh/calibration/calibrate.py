"""Identify model parameters from targets with CMA-ES (the `cma` package).

- The parameters are a named subset of the model and environment files; each carries
  physiological ``bounds`` (with ``bounds_source``) in its file. The optimiser works on
  u in [0, 1]^n (log scale for a parameter whose bounds span a factor of 10 or more);
  a list of paths in the targets file is one parameter shared by all of them.
- Runs go through the one executor interface (:func:`bmh.study.make_executor`): local
  processes by default, a Dask cluster on request.
- Every evaluation is appended to a journal (JSON lines, flushed and fsynced). A rerun
  with the same journal replays the CMA-ES generations from it and evaluates only what is
  missing, so an interrupted calibration resumes, and a fixed seed gives the same result.
- The output folder (written completely or not at all) holds the calibrated model and
  environment TOML files -- calibrated values marked ``calibrated: <targets>`` -- and
  ``calibration.json`` (objective, per-target rows, parameters, evaluations, time).
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from collections.abc import Callable, Mapping
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from bmh.calibration.targets import TargetSet, load_targets, score
from bmh.errors import BmhError, InputError
from bmh.fsutil import atomic_directory
from bmh.model import load_case
from bmh.model.spec import Parameter

FAILED_OBJECTIVE = 1e4


@dataclass(frozen=True)
class ParamDef:
    paths: tuple[str, ...]
    lower: float
    upper: float
    log: bool
    initial: float
    unit: str
    bounds_source: str

    def value(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            v = math.exp(math.log(self.lower) + u * (math.log(self.upper) - math.log(self.lower)))
        else:
            v = self.lower + u * (self.upper - self.lower)
        return float(min(max(v, self.lower), self.upper))  # exp/log round-off at the bounds

    def u(self, value: float) -> float:
        v = min(max(value, self.lower), self.upper)
        if self.log:
            return (math.log(v) - math.log(self.lower)) / (math.log(self.upper) - math.log(self.lower))
        return (v - self.lower) / (self.upper - self.lower)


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


def run_and_score(model: str, environment: str, overrides: Mapping[str, float],
                  targets: TargetSet) -> tuple[float, list[dict[str, Any]], dict[str, Any]]:
    """Run the case and every scenario its targets need; score them (raises BmhError)."""
    from bmh.run import simulate

    base = simulate(model, environment, overrides=overrides, criteria=False).summary
    scen = {name: simulate(model, environment, overrides=overrides, criteria=False,
                           pulse_scale=targets.scenarios[name]).summary
            for name in targets.scenario_names()}
    f, rows = score(base, targets, scen)
    return f, rows, base


def evaluate_point(model: str, environment: str, overrides: Mapping[str, float], targets: TargetSet) -> dict[str, Any]:
    """One model run (and its scenarios) and its score (top level: runs in worker processes)."""
    try:
        f, rows, _ = run_and_score(model, environment, overrides, targets)
    except BmhError as exc:
        return {"objective": FAILED_OBJECTIVE, "values": {}, "error": " ".join(str(exc).split())}
    return {"objective": f, "values": {(r["scenario"] + ":" if r["scenario"] else "") + r["quantity"]: r["model"] for r in rows},
            "error": None}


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


def _journal_header(targets: TargetSet, defs: list[ParamDef], seed: int, popsize: int, sigma0: float,
                    refine: float, max_ev: int, model: str, environment: str) -> dict[str, Any]:
    return {"journal": "bmh-calibration", "targets": targets.name, "model": str(model), "environment": str(environment),
            "seed": seed, "popsize": popsize, "sigma0": sigma0, "refine": refine, "max_evaluations": max_ev,
            "scenarios": dict(targets.scenarios),
            "parameters": [[list(d.paths), d.lower, d.upper, d.log, d.initial] for d in defs]}


def _read_journal(path: Path, header: dict[str, Any]) -> dict[tuple[int, int], dict[str, Any]]:
    done: dict[tuple[int, int], dict[str, Any]] = {}
    if not path.exists():
        return done
    with path.open(encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    if not lines:
        return done
    try:
        head = json.loads(lines[0])
    except json.JSONDecodeError:
        raise InputError(f"journal {str(path)!r}: first line is not a journal header") from None
    if head != json.loads(json.dumps(header)):
        raise InputError(
            f"journal {str(path)!r}: written for another calibration (targets, parameters, seed "
            "or settings differ); remove it or pass another --journal"
        )
    for ln in lines[1:]:
        try:
            rec = json.loads(ln)
        except json.JSONDecodeError:
            continue  # a line cut by an interruption: that point is evaluated again
        done[(rec.get("phase", 0), rec["generation"], rec["member"])] = rec
    return done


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
    progress: Callable[[int, int, float], None] | None = None,
) -> CalibrationResult:
    """Calibrate the parameters named in ``targets`` and write ``out_dir``.

    ``model``/``environment`` default to the targets file's; ``journal`` to
    ``<out_dir>.journal.jsonl``; ``executor`` to a serial one. ``progress(done, total,
    best)`` is called after every generation.
    """
    import cma

    from bmh.study.executor import SerialExecutor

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
    jpath = Path(journal) if journal is not None else out.with_name(out.name + ".journal.jsonl")
    refine = float(settings.get("refine", 0.2))
    header = _journal_header(ts, defs, seed, popsize, sigma0, refine, max_ev, model, environment)
    done = _read_journal(jpath, header)
    jpath.parent.mkdir(parents=True, exist_ok=True)
    fresh = not jpath.exists() or jpath.stat().st_size == 0
    ex = executor or SerialExecutor()
    x0 = [d.u(d.initial) for d in defs]
    refine = float(settings.get("refine", 0.2))
    # phase 0: global search with sigma0 on 60 % of the budget; phase 1: a local CMA-ES
    # restarted from the best point with refine*sigma0 on the rest
    budgets = [int(0.6 * max_ev), max_ev - int(0.6 * max_ev)] if refine > 0 else [max_ev]
    t0 = time.perf_counter()
    best_f, best_u, n_total, n_now = math.inf, np.array(x0), 0, 0
    init = evaluate_point(model, environment, overrides_for(defs, np.array(x0)), ts)
    with jpath.open("a", encoding="utf-8") as jf:
        if fresh:
            jf.write(json.dumps(header) + "\n")
        for phase, budget in enumerate(budgets):
            start = list(x0) if phase == 0 else [float(v) for v in best_u]
            sig = sigma0 if phase == 0 else sigma0 * refine
            es = cma.CMAEvolutionStrategy(start, sig, {"bounds": [0.0, 1.0], "seed": seed + phase, "popsize": popsize,
                                                       "verbose": -9, "maxfevals": budget})
            n_phase, gen = 0, 0
            while n_phase < budget and not es.stop():
                X = es.ask()
                F: list[float | None] = [None] * len(X)
                for i, x in enumerate(X):
                    rec = done.get((phase, gen, i))
                    if rec is not None and np.allclose(rec["u"], x, rtol=0, atol=1e-12):
                        F[i] = rec["objective"]
                todo = {ex.submit(evaluate_point, model, environment, overrides_for(defs, X[i]), ts): i
                        for i in range(len(X)) if F[i] is None}
                for fut in as_completed(todo):
                    i = todo[fut]
                    r = fut.result()
                    F[i] = r["objective"]
                    rec = {"phase": phase, "generation": gen, "member": i, "u": [float(v) for v in X[i]],
                           "objective": r["objective"], "values": r["values"], "error": r["error"]}
                    jf.write(json.dumps(rec) + "\n")
                    n_now += 1
                jf.flush()
                os.fsync(jf.fileno())
                es.tell(X, [float(f) for f in F])
                for i, f in enumerate(F):
                    if f < best_f:
                        best_f, best_u = float(f), np.array(X[i])
                n_total += len(X)
                n_phase += len(X)
                gen += 1
                if progress is not None:
                    progress(n_total, max_ev, best_f)
    best = overrides_for(defs, best_u)
    f_final, rows, _ = run_and_score(model, environment, best, ts)
    elapsed = time.perf_counter() - t0
    result = CalibrationResult(ts, defs, best_u, best, f_final, init["objective"], rows, n_total, n_now, elapsed, out)
    _write_outputs(result, model, environment)
    return result


def _source_text(spec_source: str) -> str:
    if spec_source.startswith("bmh:"):
        return resources.files("bmh.data").joinpath(spec_source[4:]).read_text(encoding="utf-8")
    return Path(spec_source).read_text(encoding="utf-8-sig")


def inline_entry_lines(lines: list[str]) -> dict[str, int]:
    """Line number of each one-line inline-table entry ``key = { ... }``, by its dotted
    path (``[table]`` header + key). Hand-written: ``tomllib`` reads but cannot write, and
    a TOML writer would drop the comments and layout the data files are documented by."""
    table = ""
    index: dict[str, int] = {}
    for i, ln in enumerate(lines):
        m = re.match(r"^\s*\[([^\[\]]+)\]\s*(#.*)?$", ln)
        if m:
            table = m.group(1).strip()
            continue
        m = re.match(r"^\s*([A-Za-z0-9_]+)\s*=\s*\{", ln)
        if m:
            index[f"{table}.{m.group(1)}"] = i
    return index


def set_values_in_toml(text: str, values: Mapping[str, float], label: str) -> tuple[str, list[str]]:
    """Replace ``value`` and ``source`` of the parameters at ``values``' paths in TOML text
    (one-line inline tables), keeping every comment and the layout. Returns the new text
    and the paths not found in it."""
    missing = []
    lines = text.split("\n")
    index = inline_entry_lines(lines)
    for path, v in values.items():
        i = index.get(path)
        if i is None:
            missing.append(path)
            continue
        ln = lines[i]
        ln = re.sub(r"value\s*=\s*[-+0-9.eE]+", f"value = {v:.6g}", ln, count=1)
        ln = re.sub(r'source\s*=\s*"([^"]*)"', lambda m: f'source = "calibrated: {label} (first estimate: {m.group(1).replace(chr(92), "")})"', ln, count=1)
        lines[i] = ln
    return "\n".join(lines), missing


def _write_outputs(res: CalibrationResult, model: str, environment: str) -> None:
    from bmh.run import json_default

    mspec, espec = load_case(model, environment)
    label = f"{res.targets.name} by bmh calibrate"
    with atomic_directory(res.out_dir) as tmp:
        rest = dict(res.best_overrides)
        for spec in (mspec, espec):
            text, missing = set_values_in_toml(_source_text(spec.source_path), rest, label)
            rest = {k: rest[k] for k in missing}
            name = Path(spec.source_path.split(":", 1)[-1]).name
            (tmp / name).write_text(text, encoding="utf-8")
        if rest:
            raise InputError(f"calibrated parameters not found in the files: {sorted(rest)}")
        report = {
            "targets": res.targets.name, "targets_source": res.targets.source_path,
            "model": str(model), "environment": str(environment),
            "objective": res.objective, "initial_objective": res.initial_objective,
            "evaluations": res.evaluations, "evaluated_in_this_call": res.evaluated_now,
            "elapsed_s": res.elapsed_s,
            "parameters": [{"paths": list(d.paths), "value": d.value(u), "initial": d.initial, "unit": d.unit,
                            "bounds": [d.lower, d.upper], "log_scale": d.log, "bounds_source": d.bounds_source}
                           for d, u in zip(res.parameters, res.best_u)],
            "rows": res.rows,
            "all_pass": all(r["pass"] for r in res.rows),
        }
        (tmp / "calibration.json").write_text(json.dumps(report, indent=2, default=json_default) + "\n")
