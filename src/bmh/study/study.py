"""Design studies: a base case, factors, a design, kept responses -> one table of runs.

``bmh study STUDY.toml --out DIR`` and :func:`run_study`. A study file (TOML)::

    [study]
    name = "recliner"
    seed = 1

    [base]                       # the case every variant starts from
    model = "bmh50m"             # built-in name or TOML path (relative to the study file)
    environment = "jari"
    # pulse = "pulse.csv"        # replaces the environment's pulse (or "euroncap-mid", ...)
    # pulse_scale = 1.0
    # [base.overrides]           # fixed parameter values (file units)
    # "joints.t3.stiffness" = 600.0

    [[factors]]                  # any parameter path of the model or environment file,
    path = "joints.t3.damping_a" # or "pulse_scale"
    range = [1.0, 10.0]          # ... with a range (sampled designs) ...
    unit = "N*m*s/rad"           # the range's unit (any unit of the parameter's dimension)
    # scale = "log"              # default linear
    [[factors]]
    path = "posture.l3_l4"
    levels = [0.0, 2.0, 4.0]     # ... or a list of levels
    unit = "deg"

    [design]
    method = "lhs"               # lhs | sobol | halton | full_factorial | morris | saltelli | cmaes
    runs = 200

    [responses]
    keep = ["torso_max_rotation_deg.TS1", "peaks.head_rel_t1_rot_deg.max", "criteria.NIC"]

    [report]
    best = 3                     # best variants re-simulated in full into DIR/best/<run>/
    # rank_by = "criteria.NIC"   # default: the CMA-ES objective, else the first response
    # minimize = true

Everything is validated before any run (unknown factor path, unit of another dimension, a
range outside the parameter's bounds, a response path the summary does not have, a design
without runs): one :class:`~bmh.errors.InputError` line each. The table has one row per
run: ``run``, the factors (in the study's units), the responses, ``status`` and ``error``;
it depends only on the study file (not on the worker count or the order runs finish).
"""

from __future__ import annotations

import math
import os
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from bmh.case import PULSE_SCALE, Case, CaseSpec, remember, run_chunk
from bmh.errors import BmhError, InputError
from bmh.study import designs
from bmh.study.designs import design_points as design_points  # (moved: bmh.study.report uses it too)
from bmh.study.engine import chunk_size_for, run_chunks
from bmh.study.report import units_of as units_of  # (moved: bmh.study.report uses it too)
from bmh.summary_paths import path_exists
from bmh.units import UNITS

__all__ = ["Factor", "StudySpec", "load_study", "run_study", "validate_study"]

JOURNAL = "journal.jsonl"
_TOP = {"study", "base", "factors", "design", "responses", "report"}


@dataclass(frozen=True)
class Factor:
    name: str  # column name
    path: str  # parameter path (or "pulse_scale")
    unit: str  # unit of range/levels (the study's)
    file_unit: str  # unit of the parameter in its file
    to_file: float  # factor: study unit -> file unit
    range: tuple[float, float] | None = None
    levels: tuple[float, ...] | None = None
    log: bool = False

    def value(self, u: float) -> float:
        """The factor's value (study unit) at ``u`` in [0, 1]."""
        if self.levels is not None:
            n = len(self.levels)
            return float(self.levels[min(int(u * n), n - 1)])
        lo, hi = self.range  # type: ignore[misc]
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            v = math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
        else:
            v = lo + u * (hi - lo)
        return float(min(max(v, lo), hi))

    def file_value(self, v: float) -> float:
        return v if self.to_file == 1.0 else v * self.to_file


@dataclass(frozen=True)
class StudySpec:
    name: str
    description: str
    seed: int
    case: CaseSpec  # base case (responses = the kept responses)
    factors: tuple[Factor, ...]
    design: Mapping[str, Any]
    responses: tuple[str, ...]
    best: int = 3
    rank_by: str | None = None
    minimize: bool = True
    source_text: str = ""
    source_path: str = ""
    raw: Mapping[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------- loading
def _err(msg: str) -> InputError:
    return InputError(f"study {msg}")


def _num(x: Any, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise _err(f"{where}: {x!r}, expected a finite number")
    return float(x)


def load_study(study: str | Path | Mapping[str, Any], *, base_dir: str | Path | None = None) -> StudySpec:
    """Read a study file (or a dict of the same structure) into a :class:`StudySpec`.

    Checks the structure; :func:`validate_study` then checks it against the model (paths,
    bounds, responses). Relative file paths are relative to the study file. The tables are
    checked in file order, one step each: ``[study]``, ``[base]``, ``[[factors]]``,
    ``[design]``, ``[responses]``, ``[report]``.
    """
    raw, text, src, bdir = _read_study(study, base_dir)
    unknown = sorted(set(raw) - _TOP)
    if unknown:
        raise _err(f"{unknown[0]}: unknown table, expected one of {sorted(_TOP)}")
    meta, name, seed = _study_table(raw.get("study", {}), src)
    base, case_args = _base_table(raw.get("base"), bdir)
    factors = _factors_table(raw.get("factors", []))
    names = [f.name for f in factors]
    design = raw.get("design")
    if not isinstance(design, Mapping):
        raise _err("[design]: missing, expected a table with method = 'lhs' | 'sobol' | ... ")
    try:
        design = designs.check_design(design, len(factors))
    except InputError as exc:
        raise _err(str(exc)) from None
    keep = _responses_table(raw.get("responses", {}), names)
    best, rank_by, minimize = _report_table(raw.get("report", {}), design, keep, factors)
    model, env, pulse, pscale, ov, dur = case_args
    case = CaseSpec(str(model), str(env), pulse, pscale, tuple(sorted(ov.items())), tuple(keep),
                    bool(base.get("warm_start", True)), dur)
    return StudySpec(str(name), str(meta.get("description", "")), seed, case, tuple(factors), design,
                     tuple(keep), best, rank_by, minimize, text, src, raw)


def _read_study(study: str | Path | Mapping[str, Any],
                base_dir: str | Path | None) -> tuple[dict[str, Any], str, str, Path]:
    """(table, file text, source label, folder relative paths start from) of a study."""
    if isinstance(study, Mapping):
        return dict(study), "", "<dict>", Path(base_dir) if base_dir is not None else Path.cwd()
    p = Path(study)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"study {str(p)!r}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"study {str(p)!r}: cannot be read as UTF-8 text ({exc})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"study {str(p)!r}: not valid TOML ({exc})") from None
    return raw, text, str(p), Path(base_dir) if base_dir is not None else p.resolve().parent


def _study_table(meta: Any, src: str) -> tuple[Mapping[str, Any], Any, int]:
    """``[study]``: (the table, the study's name, the seed)."""
    if not isinstance(meta, Mapping):
        raise _err("[study]: expected a table")
    bad = sorted(set(meta) - {"name", "description", "seed"})
    if bad:
        raise _err(f"study.{bad[0]}: unknown key, expected name, description, seed")
    name = meta.get("name", Path(src).stem if src != "<dict>" else "study")
    seed = meta.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _err(f"study.seed: {seed!r}, expected an integer >= 0")
    return meta, name, seed


def _base_table(base: Any, bdir: Path) -> tuple[Mapping[str, Any], tuple[Any, ...]]:
    """``[base]``: (the table, (model, environment, pulse, pulse_scale, overrides, duration_s))."""
    if not isinstance(base, Mapping):
        raise _err("[base]: missing, expected a table with model and environment")
    bad = sorted(set(base) - {"model", "environment", "pulse", "pulse_scale", "overrides", "duration_s", "warm_start"})
    if bad:
        raise _err(f"base.{bad[0]}: unknown key, expected model, environment, pulse, pulse_scale, overrides, duration_s")

    def file_ref(v: Any, key: str, default: str | None) -> str | None:
        if v is None:
            return default
        if not isinstance(v, str) or not v:
            raise _err(f"base.{key}: {v!r}, expected a built-in name or a file path")
        if v.endswith((".toml", ".csv")) and not Path(v).is_absolute():
            return str((bdir / v).resolve())
        return v

    model = file_ref(base.get("model"), "model", "bmh50m")
    env = file_ref(base.get("environment"), "environment", "jari")
    pulse = file_ref(base.get("pulse"), "pulse", None)
    if pulse is not None and not pulse.endswith(".csv"):
        pulse = _builtin_pulse(pulse)
    pscale = _num(base.get("pulse_scale", 1.0), "base.pulse_scale")
    if pscale < 0:
        raise _err(f"base.pulse_scale: {pscale!r}, expected >= 0")
    ov = base.get("overrides", {})
    if not isinstance(ov, Mapping):
        raise _err("base.overrides: expected a table of \"path\" = value")
    dur = base.get("duration_s")
    if dur is not None:
        dur = _num(dur, "base.duration_s")
    return base, (model, env, pulse, pscale, ov, dur)


def _factors_table(facs: Any) -> list[Factor]:
    """``[[factors]]``: each factor checked (:func:`_factor`), names unique."""
    if not isinstance(facs, list) or not facs:
        raise _err("[[factors]]: none given, expected at least one factor (path, range or levels, unit)")
    factors = [_factor(i, f) for i, f in enumerate(facs)]
    names = [f.name for f in factors]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})[0]
        raise _err(f"factors: {dup!r} given twice")
    return factors


def _factor(i: int, f: Any) -> Factor:
    """``[[factors]]`` entry ``i``: path, range or levels, unit, scale, name."""
    w = f"factors[{i}]"
    if not isinstance(f, Mapping):
        raise _err(f"{w}: expected a table")
    bad = sorted(set(f) - {"path", "name", "range", "levels", "unit", "scale"})
    if bad:
        raise _err(f"{w}.{bad[0]}: unknown key, expected path, name, range or levels, unit, scale")
    path = f.get("path")
    if not isinstance(path, str) or not path:
        raise _err(f"{w}.path: {path!r}, expected a parameter path like 'joints.t3.stiffness'")
    w = f"factors[{i}] ({path})"
    if ("range" in f) == ("levels" in f):
        raise _err(f"{w}: expected either range = [lower, upper] or levels = [...]")
    unit = f.get("unit", "1" if path == PULSE_SCALE else None)
    if not isinstance(unit, str):
        raise _err(f"{w}.unit: {unit!r}, expected the unit of the range or levels (e.g. 'N*m/rad')")
    rng = lev = None
    if "range" in f:
        r = f["range"]
        if not isinstance(r, list) or len(r) != 2:
            raise _err(f"{w}.range: {r!r}, expected [lower, upper]")
        rng = (_num(r[0], f"{w}.range[0]"), _num(r[1], f"{w}.range[1]"))
        if not rng[0] < rng[1]:
            raise _err(f"{w}.range: {list(rng)}, expected lower < upper")
    else:
        lv = f["levels"]
        if not isinstance(lv, list) or not lv:
            raise _err(f"{w}.levels: {lv!r}, expected a non-empty list of numbers (0 levels = no runs)")
        lev = tuple(_num(x, f"{w}.levels") for x in lv)
    scale = f.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise _err(f"{w}.scale: {scale!r}, expected 'linear' or 'log'")
    if scale == "log" and (rng is None or rng[0] <= 0):
        raise _err(f"{w}.scale: 'log' needs a range with lower > 0")
    fname = f.get("name", path)
    if not isinstance(fname, str) or not fname:
        raise _err(f"{w}.name: {fname!r}, expected a column name")
    return Factor(fname, path, unit, unit, 1.0, rng, lev, scale == "log")


def _responses_table(rs: Any, names: list[str]) -> list[str]:
    """``[responses] keep``: the summary paths kept per run (unique, no clash with a column)."""
    keep = rs.get("keep") if isinstance(rs, Mapping) else None
    if not isinstance(keep, list) or not keep or not all(isinstance(k, str) and k for k in keep):
        raise _err("responses.keep: expected a non-empty list of summary paths, e.g. "
                   "[\"torso_max_rotation_deg.TS1\", \"criteria.NIC\"]")
    if len(set(keep)) != len(keep):
        raise _err(f"responses.keep: {sorted({k for k in keep if keep.count(k) > 1})[0]!r} given twice")
    clash = sorted(set(keep) & set(names) | (set(keep) & {"run", "status", "error"}))
    if clash:
        raise _err(f"responses.keep: {clash[0]!r} is also a factor or table column name")
    return keep


def _report_table(rep: Any, design: Mapping[str, Any], keep: list[str],
                  factors: list[Factor]) -> tuple[int, Any, bool]:
    """``[report]``: (best, rank_by, minimize); with ``design.method = 'cmaes'`` also the
    objective and constraints against ``keep``."""
    if not isinstance(rep, Mapping):
        raise _err("[report]: expected a table")
    bad = sorted(set(rep) - {"best", "rank_by", "minimize"})
    if bad:
        raise _err(f"report.{bad[0]}: unknown key, expected best, rank_by, minimize")
    best = rep.get("best", 3)
    if isinstance(best, bool) or not isinstance(best, int) or best < 0:
        raise _err(f"report.best: {best!r}, expected an integer >= 0")
    rank_by = rep.get("rank_by", design.get("objective") if design["method"] == "cmaes" else keep[0])
    if rank_by not in keep:
        raise _err(f"report.rank_by: {rank_by!r}, expected one of responses.keep {keep}")
    minimize = bool(rep.get("minimize", design.get("minimize", True)))
    if design["method"] == "cmaes":
        if design["objective"] not in keep:
            raise _err(f"design.objective: {design['objective']!r}, expected one of responses.keep {keep}")
        for c in design["constraints"]:
            if c[0] not in keep:
                raise _err(f"design.constraints: {c[0]!r}, expected one of responses.keep {keep}")
        if any(f.levels is not None for f in factors):
            raise _err("design.method 'cmaes': every factor needs a range (levels cannot be optimised)")
    return best, rank_by, minimize


def _builtin_pulse(name: str) -> str:
    """A protocol pulse by name (``euroncap-mid``, ...: :data:`bmh.protocols.pulses.BUILTIN_PULSES`)
    -> the path of its CSV."""
    from bmh.protocols import pulses

    if name not in pulses.BUILTIN_PULSES:
        raise _err(f"base.pulse: {name!r}, expected a CSV file or a built-in pulse {sorted(pulses.BUILTIN_PULSES)}")
    return str(pulses.load_pulse(name).csv_path)


# --------------------------------------------------------------------------- validation
def _convert(unit: str, file_unit: str, w: str) -> float:
    if unit == file_unit:
        return 1.0
    for _dim, units in UNITS.items():
        if unit in units and file_unit in units:
            return units[unit] / units[file_unit]
    same = next((sorted(u for u in units if u) for units in UNITS.values() if file_unit in units), [file_unit])
    raise _err(f"{w}.unit: {unit!r}, expected a unit of the parameter's dimension: {same} (its file says {file_unit!r})")


def validate_study(spec: StudySpec) -> tuple[StudySpec, Case, dict[str, Any]]:
    """Check the study against the model: build the base case (once) and run it in full.

    Returns the spec with each factor's file unit and conversion filled in, the base
    :class:`Case` and the base run's full summary. Raises InputError (one line) for an
    unknown factor path, a unit of another dimension, a range or level outside the
    parameter's bounds (or rejected by the loader), a response the summary does not have,
    or a design without runs.
    """
    try:
        case = Case(spec.case)
    except BmhError as exc:
        raise InputError(f"study base case: {exc}") from None
    factors = []
    for i, f in enumerate(spec.factors):
        w = f"factors[{i}] ({f.path})"
        try:
            where = case.where(f.path)
        except InputError:
            raise _err(f"{w}: no such parameter in the model {spec.case.model!r} or the environment "
                       f"{spec.case.environment!r} (a path like 'joints.t3.stiffness', or 'pulse_scale')") from None
        if where == PULSE_SCALE:
            file_unit, bounds = "1", None
            if f.unit not in ("1", ""):
                raise _err(f"{w}.unit: {f.unit!r}, expected '1' (a factor on the pulse)")
        else:
            p = case.params.get(f.path, (None, None))[1]
            if p is None:
                raise _err(f"{w}: not a parameter with a value and unit (a plain setting cannot be a factor)")
            if not isinstance(p.value, (int, float)) or isinstance(p.value, bool):
                raise _err(f"{w}: a pair {p.value!r}; only scalar parameters can be factors")
            file_unit, bounds = p.unit, p.bounds
        to_file = _convert(f.unit, file_unit, w)
        f = replace(f, file_unit=file_unit, to_file=to_file)
        vals = list(f.range) if f.range is not None else list(f.levels or ())
        fv = [f.file_value(v) for v in vals]
        if bounds is not None:
            lo, hi = bounds
            bad = [v for v, x in zip(vals, fv) if not lo - 1e-12 * abs(lo) <= x <= hi + 1e-12 * abs(hi)]
            if bad:
                what = f"range {list(f.range)}" if f.range is not None else f"level {bad[0]!r}"
                raise _err(f"{w}: {what} {f.unit} is outside the parameter's bounds [{lo!r}, {hi!r}] {file_unit}")
        if where == PULSE_SCALE:
            if min(fv) < 0:
                raise _err(f"{w}: {min(fv)!r}, expected a pulse scale >= 0")
        else:
            for v, x in zip(vals, fv):
                try:
                    case.core_model({f.path: x})
                except BmhError as exc:
                    raise _err(f"{w}: value {v!r} {f.unit} is rejected by the model: {exc}") from None
        factors.append(f)
    spec = replace(spec, factors=tuple(factors))
    remember(case)  # a serial executor reuses it
    try:
        base = case.simulate({}, full=True)
    except BmhError as exc:
        raise InputError(f"study base case: {exc}") from None
    summary = base["summary"]
    for r in spec.responses:
        if not path_exists(summary, r):
            top = sorted(summary)
            raise _err(f"responses.keep: {r!r} is not a value of the run summary (top-level keys {top}; "
                       "e.g. 'peaks.head_rel_t1_rot_deg.max', 'torso_max_rotation_deg.TS1', 'criteria.NIC')")
    if spec.design["method"] != "cmaes" and n_runs(spec) == 0:
        raise _err("design: the study has no runs")
    return spec, case, summary


def n_runs(spec: StudySpec) -> int:
    d = spec.design
    k = len(spec.factors)
    m = d["method"]
    if m in ("lhs", "sobol", "halton"):
        return int(d["runs"])
    if m == "morris":
        return int(d["trajectories"]) * (k + 1)
    if m == "saltelli":
        return int(d["base_samples"]) * ((2 * k + 2) if d["second_order"] else (k + 2))
    if m == "full_factorial":
        return int(np.prod([len(f.levels) if f.levels is not None else int(d.get("levels") or 0)
                            for f in spec.factors]))
    return int(d["max_evaluations"])


def journal_header(spec: StudySpec) -> dict[str, Any]:
    """What a journal's runs belong to: everything that changes a run's result."""
    c = spec.case
    return {
        "case": {"model": c.model, "environment": c.environment, "pulse": c.pulse, "pulse_scale": c.pulse_scale,
                 "overrides": [list(kv) for kv in c.overrides], "warm_start": c.warm_start, "duration_s": c.duration_s},
        "factors": [{"name": f.name, "path": f.path, "unit": f.unit, "range": f.range, "levels": f.levels,
                     "log": f.log} for f in spec.factors],
        "design": {k: v for k, v in spec.design.items()},
        "responses": list(spec.responses),
        "seed": spec.seed,
    }


# --------------------------------------------------------------------------- running
def _variant(spec: StudySpec, u: Sequence[float]) -> tuple[dict[str, float], dict[str, float]]:
    vals = {f.name: f.value(x) for f, x in zip(spec.factors, u)}
    over = {f.path: f.file_value(vals[f.name]) for f in spec.factors}
    return vals, over


def _record(rid: int, u: Sequence[float], vals: Mapping[str, float], r: Mapping[str, Any]) -> dict[str, Any]:
    return {"run": rid, "u": [float(x) for x in u], "factors": dict(vals), "status": r["status"],
            "error": r["error"], "responses": r["responses"], "timing_ms": r.get("timing_ms", {}),
            "cpu_ms": r.get("cpu_ms", {})}


def _lost(spec: StudySpec) -> Callable[[list[Any], str], list[Any]]:
    def on_lost(chunk: list[Any], msg: str) -> list[Any]:
        return [{"run": rid, "status": "failed", "error": msg, "responses": {k: None for k in spec.responses}}
                for rid, _ in chunk]
    return on_lost


class _Progress:
    """Calls ``progress(computed_now, replayed, total)`` (see :func:`run_study`)."""

    def __init__(self, fn: Callable[[int, int, int], None] | None, replayed: int, total: int) -> None:
        self.fn, self.replayed, self.total, self.now = fn, replayed, total, 0

    def add(self, n: int) -> None:
        self.now += n
        if self.fn is not None:
            self.fn(self.now, self.replayed, self.total)


def run_study(
    spec: str | Path | Mapping[str, Any] | StudySpec,
    out: str | Path | None = None,
    *,
    executor: Any = None,
    progress: Callable[[int, int, int], None] | None = None,
    report: bool = True,
    overwrite: bool = False,
    notify: Callable[[str], None] | None = None,
) -> Any:
    """Run a design study; returns its table (a pandas DataFrame, one row per run).

    Parameters
    ----------
    spec : path, mapping or StudySpec
        The study (see the module docstring).
    out : path, optional
        Output folder: ``journal.jsonl`` (written as runs finish; an existing one of the
        same study is resumed: only missing runs are computed), and at the end
        ``runs.parquet``, ``runs.csv`` (+ ``runs_units.csv``), ``study.toml``,
        ``report.html`` and ``best/<run>/`` (with ``report``). Without ``out`` nothing is
        written and nothing is resumed. The folder rule is :func:`bmh.fsutil.output_directory`'s
        (new, empty, or written by ``bmh study``; ``overwrite`` writes into a folder holding
        other files, keeping them).
    executor : concurrent.futures.Executor, optional
        Where the runs go (:func:`bmh.study.make_executor`); default: this process.
    progress : callable, optional
        ``progress(computed_now, replayed, total)`` after every finished chunk.
    """
    from bmh.study.executor import SerialExecutor, worker_count

    t_start = time.perf_counter()
    if not isinstance(spec, StudySpec):
        spec = load_study(spec)
    outp = Path(out) if out is not None else None
    od = None
    if outp is not None:  # the folder rule first: refused before anything runs
        from bmh.study.report import output_folder

        od = output_folder(outp, overwrite=overwrite)
    spec, _case, base_summary = validate_study(spec)
    ex = executor if executor is not None else SerialExecutor()
    workers = worker_count(ex)
    journal = None
    if outp is not None:
        from bmh.study.journal import Journal

        journal = Journal(outp / JOURNAL, journal_header(spec), kind="bmh-study", what="bmh study", notify=notify)
        journal.open()
    try:
        done: dict[int, dict[str, Any]] = {}
        if journal is not None:
            for rec in journal.records:
                done[int(rec["run"])] = rec
        if spec.design["method"] == "cmaes":
            records = _run_cmaes(spec, ex, workers, journal, done, progress)
        else:
            records = _run_sampled(spec, ex, workers, journal, done, progress)
    finally:
        if journal is not None:
            journal.close()
    table = make_table(spec, records)
    if od is not None:
        from bmh.study.report import write_outputs

        with od as tmp:
            write_outputs(spec, table, records, tmp, base_summary=base_summary, report=report,
                          elapsed_s=time.perf_counter() - t_start)
        for line in od.notes():
            (notify or (lambda m: None))(line)
    return table


def _run_sampled(spec, ex, workers, journal, done, progress) -> list[dict[str, Any]]:
    U = design_points(spec)
    items, info = [], {}
    for rid, u in enumerate(U):
        vals, over = _variant(spec, u)
        info[rid] = (u, vals)
        if rid not in done:
            items.append((rid, over))
    replayed = len(U) - len(items)
    prog = _Progress(progress, replayed, len(U))
    prog.add(0)

    def on_done(chunk, results):
        recs = [_record(r["run"], info[r["run"]][0], info[r["run"]][1], r) for r in results]
        if journal is not None:
            journal.append(recs)
        for rec in recs:
            done[rec["run"]] = rec
        prog.add(len(recs))

    run_chunks(ex, run_chunk, spec.case, items, chunk_size=chunk_size_for(len(items), workers), workers=workers,
               on_done=on_done, on_lost=_lost(spec))
    return [done[rid] for rid in range(len(U))]


def cmaes_objective(spec: StudySpec, responses: Mapping[str, Any]) -> float:
    """The CMA-ES objective of one run: the objective response (negated to maximise),
    plus ``penalty * (violation)^2`` per violated constraint; a run without the objective
    value (failed, or the response does not exist for it) gets the penalty squared."""
    d = spec.design
    pen = d["penalty"]
    y = responses.get(d["objective"])
    if y is None or not math.isfinite(y):
        return pen * pen
    f = float(y) if d["minimize"] else -float(y)
    for name, op, bound in d["constraints"]:
        v = responses.get(name)
        if v is None or not math.isfinite(v):
            f += pen * pen
            continue
        viol = (v - bound) if op == "<=" else (bound - v)
        if viol > 0:
            f += pen * (1.0 + viol * viol)
    return f


def _run_cmaes(spec, ex, workers, journal, done, progress) -> list[dict[str, Any]]:
    from bmh.study.optimise import cmaes, replayed

    d = spec.design
    k = len(spec.factors)
    budget, popsize = int(d["max_evaluations"]), int(d["popsize"])
    records: list[dict[str, Any]] = []
    replayed_n = sum(1 for rid in done if rid < budget)
    prog = _Progress(progress, replayed_n, budget)
    prog.add(0)

    def evaluate(gen: int, X: list[np.ndarray]) -> list[float]:
        rid0 = len(records)
        recs: dict[int, dict[str, Any]] = {}
        items, info = [], {}
        for i, x in enumerate(X):
            rid = rid0 + i
            vals, over = _variant(spec, [float(v) for v in x])
            info[rid] = (x, vals)
            rec = replayed(done, rid, x)
            if rec is not None:
                recs[rid] = dict(rec)
            else:
                items.append((rid, over))

        def on_done(chunk, results):
            new = [_record(r["run"], [float(v) for v in info[r["run"]][0]], info[r["run"]][1], r) for r in results]
            if journal is not None:
                journal.append(new)
            for rec in new:
                recs[rec["run"]] = rec
            prog.add(len(new))

        run_chunks(ex, run_chunk, spec.case, items, chunk_size=chunk_size_for(len(items), workers),
                   workers=workers, on_done=on_done, on_lost=_lost(spec))
        gen_recs = [recs[rid0 + i] for i in range(len(X))]
        records.extend(gen_recs)
        return [cmaes_objective(spec, r["responses"]) for r in gen_recs]

    cmaes([0.5] * k, d["sigma0"], seed=spec.seed + 1, popsize=popsize, budget=budget, evaluate=evaluate)
    return records


def make_table(spec: StudySpec, records: Sequence[Mapping[str, Any]]) -> Any:
    """The table of runs (pandas DataFrame), sorted by run id."""
    import pandas as pd

    rows = []
    for rec in sorted(records, key=lambda r: r["run"]):
        row: dict[str, Any] = {"run": int(rec["run"])}
        for f in spec.factors:
            row[f.name] = float(rec["factors"][f.name])
        for r in spec.responses:
            v = rec["responses"].get(r)
            row[r] = np.nan if v is None else float(v)
        row["status"] = rec["status"]
        row["error"] = rec["error"] if rec["error"] is not None else ""
        rows.append(row)
    cols = ["run", *[f.name for f in spec.factors], *spec.responses, "status", "error"]
    df = pd.DataFrame(rows, columns=cols)
    df["run"] = df["run"].astype("int64")
    df.attrs["units"] = units_of(spec)
    return df


def default_workers() -> int:
    return os.cpu_count() or 1
