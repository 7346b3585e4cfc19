"""Calibration ensembles: the points of several calibrations that meet the targets, their
Pareto trade-off, and the spread they give on the injury criteria.

One calibration gives one "best" point; seeds that end in different minima with the same
verdict show how well the targets determine the parameters. This module reads the
journals of one or more ``bmh calibrate`` runs of the same targets (different seeds) and

- splits the objective of every evaluated point into two groups of targets
  (:func:`target_group`): **paper** (the seed paper's numbers: Table 4 rotations
  ``torso_max_rotation_deg.*``, the section 4 ``events.*``, the ``pulse.*`` facts) and
  **physiology** (everything else: plausibility ranges, seat contact, severity limits,
  the Stemper corridors); a group's cost is the sum of its rows' costs, so the two add up
  to the journal's objective;
- finds the points no other point beats in both costs (:func:`pareto_front`);
- selects the ensemble (:func:`select_members`): every point whose rows with weight > 0 all
  pass (except an explicit list of allowed misses), deduplicated, at most ``n_max``,
  taken best-objective first from each seed in turn;
- reports, per parameter, how far the members spread within its bounds and which members
  sit within 1 % of a bound (:func:`parameter_spread`);
- runs every member on the case of the journals (the model and environment in the header),
  and optionally on a scaled pulse, through the one executor interface
  (:func:`bmh.study.make_executor`; fast path :mod:`bmh.case`, no warm start:
  each run is bit-identical to :func:`bmh.run.simulate`) and reports the range over the
  members of the JARI criteria (:func:`propagate`);
- writes ``ensemble.json``, ``ensemble.md``, ``pareto.png`` and ``members.json``
  (:func:`write_ensemble`); ``members.json`` (:func:`write_members`) holds what a later
  propagation needs without the journals (:func:`propagate_members`).

The journals are only read (never locked, never repaired): a calibration still writing
its journal can be looked at; its last line, if cut, is skipped.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bmh.calibration.calibrate import JOURNAL, overrides_for
from bmh.errors import BmhError, InputError
from bmh.study.params import ParamDef

__all__ = [
    "CRITERIA",
    "GROUPS",
    "CalibrationJournal",
    "EnsembleResult",
    "JournalPoint",
    "build_ensemble",
    "ensemble",
    "group_costs",
    "load_journal",
    "load_journals",
    "load_members",
    "meets_targets",
    "parameter_spread",
    "pareto_front",
    "propagate",
    "propagate_members",
    "select_members",
    "target_group",
    "write_ensemble",
    "write_members",
]

#: the two groups of targets, in the order of the Pareto plot's axes
GROUPS = ("paper", "physiology")
#: quantity prefixes of the seed paper's numbers (Table 4, section 4 events, section 2.2 pulse)
PAPER_PREFIXES = ("torso_max_rotation_deg.", "events.", "pulse.")
#: a member within this fraction of the bounds (on the optimiser's scale) is "at a bound"
AT_BOUND = 0.01
#: the JARI criteria propagated over the members: (key, summary path); units from the schema
CRITERIA: tuple[tuple[str, str], ...] = (
    ("NIC", "criteria.NIC"),
    ("Nkm", "criteria.Nkm"),
    ("upper_neck_fx", "criteria.upper_neck_fx"),
    ("upper_neck_fz", "criteria.upper_neck_fz"),
    ("upper_neck_my", "criteria.upper_neck_my"),
    ("lower_neck_fx", "criteria.lower_neck_fx"),
    ("lower_neck_fz", "criteria.lower_neck_fz"),
    ("lower_neck_my", "criteria.lower_neck_my"),
    ("t1_accel_x", "criteria.t1_accel_x"),
    ("head_t1_extension_peak", "peaks.head_rel_t1_rot_deg.max"),
    ("head_retraction", "head_retraction.value_m"),
    ("TS1", "torso_max_rotation_deg.TS1"),
    ("TS2", "torso_max_rotation_deg.TS2"),
    ("TS3", "torso_max_rotation_deg.TS3"),
    ("TS4", "torso_max_rotation_deg.TS4"),
    ("TS5", "torso_max_rotation_deg.TS5"),
    ("retraction_time", "events.max_head_retraction_s"),
)
MEMBERS_FORMAT = "bmh-ensemble-members"
#: the header entries that must agree between the journals of one ensemble
_SAME = ("targets", "model", "environment", "parameters")
#: the row entries kept from a journal (the rest -- sources, targets -- is in the targets file)
_ROW_KEYS = ("name", "quantity", "scenario", "kind", "model", "cost", "weight", "pass")


# ----------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class JournalPoint:
    """One evaluated point of a calibration journal.

    ``overrides`` are the parameter values of ``u`` (:func:`bmh.calibration.calibrate.overrides_for`);
    ``rows`` the per-target rows of the journal (name, quantity, scenario, kind, model,
    cost, weight, pass); ``error`` the message of a failed evaluation (then no rows).
    """

    source: str
    seed: int
    phase: int
    generation: int
    member: int
    objective: float
    error: str | None
    u: tuple[float, ...]
    overrides: dict[str, float]
    rows: tuple[dict[str, Any], ...]
    paper_cost: float
    physiology_cost: float

    @property
    def ok(self) -> bool:
        """Evaluated without error and with target rows."""
        return self.error is None and bool(self.rows)

    @property
    def label(self) -> str:
        """``seed/phase.generation.member``: where the point is in its journal."""
        return f"{self.seed}/{self.phase}.{self.generation}.{self.member}"

    def misses(self) -> list[str]:
        """Names of the fitted targets (weight > 0) this point fails."""
        return [r["name"] for r in self.rows if r["weight"] > 0 and not r["pass"]]

    def summary(self) -> dict[str, Any]:
        """A JSON-ready description (without the rows)."""
        return {"source": self.source, "seed": self.seed, "phase": self.phase, "generation": self.generation,
                "member": self.member, "objective": self.objective, "paper_cost": self.paper_cost,
                "physiology_cost": self.physiology_cost, "misses": self.misses(), "u": list(self.u),
                "overrides": dict(self.overrides)}


@dataclass
class CalibrationJournal:
    """The journal of one ``bmh calibrate`` folder: its header, parameters and points."""

    path: Path
    header: dict[str, Any]
    parameters: list[ParamDef]
    points: list[JournalPoint]
    skipped_cut_line: bool = False

    @property
    def seed(self) -> int:
        return int(self.header["seed"])

    @property
    def model(self) -> str:
        return str(self.header["model"])

    @property
    def environment(self) -> str:
        return str(self.header["environment"])

    @property
    def targets(self) -> str:
        return str(self.header.get("targets", ""))


def target_group(row: Mapping[str, Any]) -> str:
    """``"paper"`` for a row whose quantity is one of the seed paper's numbers (Table 4
    rotations ``torso_max_rotation_deg.*``, ``events.*``, ``pulse.*``), else ``"physiology"``.

    The quantity decides, not the scenario: the paper reports only the 9.3 km/h case, so a
    scenario row (another pulse, the head-neck case) is physiology whatever it measures."""
    q = str(row.get("quantity", ""))
    if not row.get("scenario") and q.startswith(PAPER_PREFIXES):
        return "paper"
    return "physiology"


def group_costs(rows: Iterable[Mapping[str, Any]]) -> dict[str, float]:
    """``{"paper": ..., "physiology": ...}``: the sum of the rows' costs per group."""
    out = dict.fromkeys(GROUPS, 0.0)
    for r in rows:
        out[target_group(r)] += float(r["cost"])
    return out


def _param_defs(header: Mapping[str, Any], where: str) -> list[ParamDef]:
    """The header's parameter list as :class:`ParamDef` (units from the model files when
    they load; the bounds are the header's, i.e. those the calibration used)."""
    raw = header.get("parameters")
    if not isinstance(raw, list) or not raw:
        raise InputError(f"journal {where!r}: the header has no 'parameters' list; expected the journal of "
                         "bmh calibrate")
    units: dict[str, tuple[str, str]] = {}
    try:
        from bmh.model import load_case

        for spec in load_case(str(header.get("model")), str(header.get("environment"))):
            units.update({p.path: (p.unit, p.bounds_source) for p in spec.parameters})
    except BmhError:
        pass  # a model file that no longer loads: the values are still usable, without units
    defs = []
    for i, p in enumerate(raw):
        try:
            paths, lo, hi, log, start = p
            paths = tuple(str(s) for s in paths)
            lo, hi, start = float(lo), float(hi), float(start)
            if not paths or not lo < hi or not isinstance(log, bool):
                raise ValueError
        except (TypeError, ValueError):
            raise InputError(f"journal {where!r}: header parameter {i + 1} is {p!r}; expected "
                             "[paths, lower, upper, log, start]") from None
        unit, src = units.get(paths[0], ("", ""))
        defs.append(ParamDef(paths, lo, hi, log, start, unit, src))
    return defs


def _journal_file(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    if p.is_dir():
        p = p / JOURNAL
        if not p.is_file():
            raise InputError(f"calibration folder {str(path)!r}: no {JOURNAL}; expected the output folder of "
                             "bmh calibrate")
    elif not p.is_file():
        raise InputError(f"calibration journal {str(path)!r}: no such file or folder; expected the output folder "
                         "of bmh calibrate")
    return p


def load_journal(path: str | os.PathLike[str]) -> CalibrationJournal:
    """Read the calibration journal of a ``bmh calibrate`` folder (or a ``journal.jsonl``).

    Every evaluated point comes with the journal's seed, its objective, rows, group costs
    (:func:`group_costs`) and overrides (the header's parameter definitions applied to its
    ``u``, as the calibration did). The file is only read: a journal still being written
    may end in a cut line, which is skipped.

    Raises
    ------
    InputError
        No journal there, not a calibration journal, a damaged header or line (naming
        the file and the line).
    """
    p = _journal_file(path)
    where = str(p)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"calibration journal {where!r}: cannot be read ({exc.strerror or exc})") from None
    lines = data.split(b"\n")
    cut = False
    if lines and lines[-1] == b"":
        lines.pop()
    elif lines:
        # no newline at the end: the last line may be cut by a running (or killed) writer
        try:
            json.loads(lines[-1])
        except (json.JSONDecodeError, UnicodeDecodeError):
            lines.pop()
            cut = True
    if not lines:
        raise InputError(f"calibration journal {where!r}: empty; expected a header line and evaluated points")
    try:
        header = json.loads(lines[0])
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise InputError(f"calibration journal {where!r}: line 1 is not a JSON header; expected the journal "
                         "of bmh calibrate") from None
    if not isinstance(header, dict) or header.get("journal") != "bmh-calibration":
        kind = header.get("journal") if isinstance(header, dict) else None
        raise InputError(f"calibration journal {where!r}: not a bmh-calibration journal (its header says "
                         f"{kind!r})")
    for k in ("seed", "model", "environment"):
        if k not in header:
            raise InputError(f"calibration journal {where!r}: the header has no {k!r}")
    defs = _param_defs(header, where)
    seed = int(header["seed"])
    source = str(p.parent)
    points = []
    for i, ln in enumerate(lines[1:], start=2):
        try:
            rec = json.loads(ln)
            if not isinstance(rec, dict):
                raise ValueError
            u = tuple(float(x) for x in rec["u"])
            if len(u) != len(defs):
                raise InputError(f"calibration journal {where!r}: line {i} has {len(u)} parameter values, "
                                 f"the header {len(defs)}")
            rows = tuple({k: r.get(k) for k in _ROW_KEYS} for r in (rec.get("rows") or []))
            for r in rows:
                r["cost"] = float(r["cost"])
                r["weight"] = float(r["weight"])
                r["pass"] = bool(r["pass"])
                r["scenario"] = r["scenario"] or ""
            err = rec.get("error")
            objective = float(rec["objective"])
            phase, gen, member = int(rec["phase"]), int(rec["generation"]), int(rec["member"])
        except InputError:
            raise
        except (json.JSONDecodeError, UnicodeDecodeError, ValueError, TypeError, KeyError):
            raise InputError(f"calibration journal {where!r}: line {i} is damaged (expected a JSON record "
                             "with phase, generation, member, u, objective and rows)") from None
        gc = group_costs(rows) if rows else dict.fromkeys(GROUPS, math.inf)
        points.append(JournalPoint(source, seed, phase, gen, member, objective, None if err is None else str(err),
                                   u, overrides_for(defs, np.asarray(u)), rows, gc["paper"], gc["physiology"]))
    return CalibrationJournal(p.parent, header, defs, points, cut)


def load_journals(paths: Sequence[str | os.PathLike[str]]) -> list[CalibrationJournal]:
    """:func:`load_journal` of each folder; they must belong to one calibration problem
    (same targets, model, environment and parameters -- the seeds may differ)."""
    if not paths:
        raise InputError("calibration folders: none given; expected at least one output folder of bmh calibrate")
    journals = [load_journal(p) for p in paths]
    first = journals[0]
    for j in journals[1:]:
        diff = [k for k in _SAME if j.header.get(k) != first.header.get(k)]
        if diff:
            raise InputError(f"calibration journals {str(first.path)!r} and {str(j.path)!r} differ in "
                             f"{', '.join(diff)}; expected calibrations of the same targets, case and parameters")
    return journals


# ----------------------------------------------------------------------------- analysis
def _costs(p: Any) -> tuple[float, float]:
    if isinstance(p, JournalPoint):
        return p.paper_cost, p.physiology_cost
    a, b = p
    return float(a), float(b)


def pareto_front(points: Iterable[Any], key: Callable[[Any], tuple[float, float]] | None = None) -> list[Any]:
    """The non-dominated points in (paper cost, physiology cost), both minimised, sorted by
    the first cost.

    ``points`` are :class:`JournalPoint` or ``(cost1, cost2)`` pairs (or anything ``key``
    maps onto a pair). A point is dominated when another is no worse in both costs and
    better in one; points with equal costs are all kept. Non-finite costs (failed
    evaluations) are left out.
    """
    k = key or _costs
    pts = [(k(p), i, p) for i, p in enumerate(points)]
    pts = [t for t in pts if math.isfinite(t[0][0]) and math.isfinite(t[0][1])]
    pts.sort(key=lambda t: (t[0][0], t[0][1], t[1]))
    front: list[Any] = []
    best = math.inf
    last: tuple[float, float] | None = None
    for c, _, p in pts:
        # sorted by the first cost: a point is on the front when its second cost is below
        # that of every point before it (or it has the costs of the last point kept)
        if c[1] < best:
            front.append(p)
            best, last = c[1], c
        elif c == last:
            front.append(p)
    return front


def meets_targets(point: JournalPoint, allowed_misses: Iterable[str] = ()) -> bool:
    """Whether every fitted row (weight > 0) of ``point`` passes, except the targets named in
    ``allowed_misses``; a failed evaluation never does."""
    allowed = set(allowed_misses)
    return point.ok and all(m in allowed for m in point.misses())


def _dedup_key(p: JournalPoint) -> tuple[float, ...]:
    return tuple(round(x, 12) for x in p.u)


def unique_points(journals: Sequence[CalibrationJournal]) -> list[JournalPoint]:
    """The successful points of all journals, each parameter vector once (the start point
    is in every journal; the first occurrence is kept)."""
    seen: set[tuple[float, ...]] = set()
    out = []
    for j in journals:
        for p in j.points:
            if not p.ok:
                continue
            k = _dedup_key(p)
            if k not in seen:
                seen.add(k)
                out.append(p)
    return out


def _check_misses(points: Sequence[JournalPoint], allowed_misses: Iterable[str]) -> list[str]:
    allowed = list(dict.fromkeys(allowed_misses))
    names = {r["name"] for p in points for r in p.rows}
    unknown = [a for a in allowed if a not in names]
    if unknown and names:
        import difflib

        hint = difflib.get_close_matches(unknown[0], sorted(names), n=1, cutoff=0.0)
        raise InputError(f"allowed miss {unknown[0]!r}: not a target of the journals"
                         + (f" (did you mean {hint[0]!r}?)" if hint else ""))
    return allowed


def select_members(points: Sequence[JournalPoint], *, n_max: int = 20,
                   allowed_misses: Iterable[str] = ()) -> list[JournalPoint]:
    """The ensemble: the points that meet the targets (:func:`meets_targets`), each
    parameter vector once, at most ``n_max``, spread over the seeds.

    The seeds take turns (the seed with the best point first), each giving its best
    remaining point, until ``n_max`` are chosen; the members are returned by objective.
    An ``allowed_misses`` name that is no target of the points is an error (a typo)."""
    if isinstance(n_max, bool) or not isinstance(n_max, int) or n_max < 1:
        raise InputError(f"n_max {n_max!r}: expected an integer >= 1")
    allowed = _check_misses(points, allowed_misses)
    seen: set[tuple[float, ...]] = set()
    by_seed: dict[int, list[JournalPoint]] = {}
    for p in sorted(points, key=lambda p: p.objective):
        if not meets_targets(p, allowed):
            continue
        k = _dedup_key(p)
        if k in seen:
            continue
        seen.add(k)
        by_seed.setdefault(p.seed, []).append(p)
    queues = sorted(by_seed.values(), key=lambda q: q[0].objective)
    chosen: list[JournalPoint] = []
    rnd = 0
    while len(chosen) < n_max and any(rnd < len(q) for q in queues):
        for q in queues:
            if rnd < len(q) and len(chosen) < n_max:
                chosen.append(q[rnd])
        rnd += 1
    return sorted(chosen, key=lambda p: p.objective)


def parameter_spread(defs: Sequence[ParamDef], members: Sequence[JournalPoint]) -> list[dict[str, Any]]:
    """Per parameter: min / median / max over the members (in the file's unit), the spread
    ``(max u - min u)`` as a fraction of the bounds on the optimiser's scale (log for a
    log-scale parameter), and the members within 1 % of the lower or upper bound."""
    out = []
    for i, d in enumerate(defs):
        vals = [p.overrides[d.paths[0]] for p in members]
        us = [min(max(p.u[i], 0.0), 1.0) for p in members]
        low = [p.label for p, u in zip(members, us) if u <= AT_BOUND]
        high = [p.label for p, u in zip(members, us) if u >= 1.0 - AT_BOUND]
        out.append({
            "paths": list(d.paths), "unit": d.unit, "bounds": [d.lower, d.upper], "log_scale": d.log,
            "start": d.initial,
            "min": min(vals) if vals else None, "median": statistics.median(vals) if vals else None,
            "max": max(vals) if vals else None,
            "spread_of_bounds": (max(us) - min(us)) if us else None,
            "at_lower_bound": low, "at_upper_bound": high, "at_bound": bool(low or high),
        })
    return out


# ----------------------------------------------------------------------------- propagation
def _criterion_units() -> dict[str, str]:
    from bmh import summary_schema

    out = {}
    for key, path in CRITERIA:
        entry = summary_schema.find(path)
        out[key] = entry.unit if entry is not None else ""
    return out


def _ranges(values: Sequence[float | None]) -> dict[str, Any]:
    ok = [float(v) for v in values if v is not None and math.isfinite(v)]
    if not ok:
        return {"min": None, "median": None, "max": None, "n": 0}
    return {"min": min(ok), "median": statistics.median(ok), "max": max(ok), "n": len(ok)}


def propagate(
    overrides: Sequence[Mapping[str, float]],
    model: str,
    environment: str,
    *,
    pulse_scale: float | None = None,
    executor: Executor | None = None,
    duration_s: float | None = None,
    criteria: Sequence[tuple[str, str]] = CRITERIA,
) -> dict[str, Any]:
    """Run each override set on the case (and, with ``pulse_scale``, on the case with the
    sled pulse scaled by it) and report the criteria of each run and their range.

    The runs go through ``executor`` (default: this process; :func:`bmh.study.make_executor`
    for local processes or Dask) on the fast path (:mod:`bmh.case`, no warm
    start: each run equals :func:`bmh.run.simulate` with the same overrides). A run that
    fails is reported (``errors``) and left out of the ranges.

    Returns ``{"model", "environment", "duration_s", "criteria": {key: {"path", "unit"}},
    "cases": [{"pulse_scale", "values": [{key: value}, ...], "errors": [...],
    "ranges": {key: {"min", "median", "max", "n"}}}, ...]}``.
    """
    from bmh.case import CaseSpec, run_chunk
    from bmh.study.engine import chunk_size_for, run_chunks
    from bmh.study.executor import SerialExecutor, worker_count

    if not overrides:
        raise InputError("ensemble propagation: no members to run")
    scales = [1.0]
    if pulse_scale is not None:
        if isinstance(pulse_scale, bool) or not isinstance(pulse_scale, (int, float)) \
                or not (math.isfinite(pulse_scale) and pulse_scale > 0):
            raise InputError(f"pulse_scale {pulse_scale!r}: expected a number > 0")
        if float(pulse_scale) != 1.0:
            scales.append(float(pulse_scale))
    ex = executor or SerialExecutor()
    workers = worker_count(ex)
    paths = tuple(p for _, p in criteria)
    units = _criterion_units()
    cases = []
    for scale in scales:
        spec = CaseSpec(str(model), str(environment), pulse_scale=scale, responses=paths, warm_start=False,
                        duration_s=duration_s)
        items = [(i, dict(ov)) for i, ov in enumerate(overrides)]
        got: dict[int, dict[str, Any]] = {}

        def on_done(chunk: list[Any], results: list[Any], got: dict[int, dict[str, Any]] = got) -> None:
            for r in results:
                got[int(r["run"])] = r

        def on_lost(chunk: list[Any], msg: str) -> list[dict[str, Any]]:
            return [{"run": i, "status": "failed", "error": msg, "responses": {}} for i, _ in chunk]

        run_chunks(ex, run_chunk, spec, items, chunk_size=chunk_size_for(len(items), workers), workers=workers,
                   on_done=on_done, on_lost=on_lost, what="ensemble propagation", journaled=False)
        values: list[dict[str, float | None]] = []
        errors: list[dict[str, Any]] = []
        for i in range(len(items)):
            r = got.get(i, {"status": "failed", "error": "no result", "responses": {}})
            if r["status"] != "ok":
                errors.append({"member": i, "error": r["error"]})
                values.append(dict.fromkeys((k for k, _ in criteria), None))
                continue
            values.append({k: r["responses"].get(p) for k, p in criteria})
        ranges = {k: _ranges([v[k] for v in values]) for k, _ in criteria}
        cases.append({"pulse_scale": scale, "values": values, "errors": errors, "ranges": ranges})
    return {"model": str(model), "environment": str(environment), "duration_s": duration_s,
            "criteria": {k: {"path": p, "unit": units.get(k, "")} for k, p in criteria}, "cases": cases}


# ----------------------------------------------------------------------------- the ensemble
@dataclass
class EnsembleResult:
    """Everything :func:`build_ensemble` found; :func:`write_ensemble` writes it."""

    journals: list[CalibrationJournal]
    parameters: list[ParamDef]
    points: list[JournalPoint]
    front: list[JournalPoint]
    members: list[JournalPoint]
    spread: list[dict[str, Any]]
    allowed_misses: list[str]
    n_max: int
    propagation: dict[str, Any] | None = None
    miss_counts: dict[str, int] = field(default_factory=dict)

    @property
    def best(self) -> JournalPoint | None:
        """The member with the lowest objective (None without members)."""
        return min(self.members, key=lambda p: p.objective) if self.members else None

    @property
    def model(self) -> str:
        return self.journals[0].model

    @property
    def environment(self) -> str:
        return self.journals[0].environment

    @property
    def targets(self) -> str:
        return self.journals[0].targets

    @property
    def n_evaluated(self) -> int:
        return sum(len(j.points) for j in self.journals)

    @property
    def n_failed(self) -> int:
        return sum(not p.ok for j in self.journals for p in j.points)

    @property
    def n_meeting(self) -> int:
        """Distinct points that meet the targets (with the allowed misses)."""
        return sum(meets_targets(p, self.allowed_misses) for p in self.points)


def build_ensemble(
    cal_dirs: Sequence[str | os.PathLike[str]],
    *,
    n_max: int = 20,
    allowed_misses: Iterable[str] = (),
    propagation: bool = True,
    pulse_scale: float | None = None,
    executor: Executor | None = None,
    duration_s: float | None = None,
) -> EnsembleResult:
    """Read the calibration folders, find the Pareto front, select the ensemble
    (:func:`select_members`), report the parameter spread and -- with ``propagation`` and
    at least one member -- run the members (:func:`propagate`; on the journals' model and
    environment, and at ``pulse_scale`` when given)."""
    journals = load_journals(cal_dirs)
    points = unique_points(journals)
    allowed = _check_misses(points, allowed_misses)
    members = select_members(points, n_max=n_max, allowed_misses=allowed)
    defs = journals[0].parameters
    counts: dict[str, int] = {}
    for p in points:
        for m in p.misses():
            counts[m] = counts.get(m, 0) + 1
    res = EnsembleResult(journals, defs, points, pareto_front(points), members, parameter_spread(defs, members),
                         allowed, n_max, miss_counts=dict(sorted(counts.items(), key=lambda kv: -kv[1])))
    if propagation and members:
        res.propagation = propagate([p.overrides for p in members], res.model, res.environment,
                                    pulse_scale=pulse_scale, executor=executor, duration_s=duration_s)
    return res


def ensemble(
    cal_dirs: Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    notify: Callable[[str], None] | None = None,
    **kwargs: Any,
) -> EnsembleResult:
    """``bmh ensemble``: :func:`build_ensemble` (``kwargs``), then :func:`write_ensemble`
    into ``out_dir`` -- the folder is checked before any run
    (:func:`bmh.fsutil.output_directory`, kind ``ensemble``)."""
    from bmh.fsutil import output_directory

    od = output_directory(out_dir, overwrite=overwrite, kind="ensemble")
    res = build_ensemble(cal_dirs, **kwargs)
    _write(res, od)
    for line in od.notes():
        (notify or (lambda m: None))(line)
    return res


# ----------------------------------------------------------------------------- members file
def members_document(result: EnsembleResult) -> dict[str, Any]:
    """What :func:`write_members` writes: the case, the members' overrides and provenance."""
    return {
        "format": MEMBERS_FORMAT, "version": 1,
        "targets": result.targets, "model": result.model, "environment": result.environment,
        "sources": [str(j.path) for j in result.journals], "allowed_misses": list(result.allowed_misses),
        "members": [{"seed": p.seed, "source": p.source, "phase": p.phase, "generation": p.generation,
                     "member": p.member, "objective": p.objective, "paper_cost": p.paper_cost,
                     "physiology_cost": p.physiology_cost, "overrides": dict(p.overrides)}
                    for p in result.members],
    }


def write_members(result: EnsembleResult, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
    """Write the members (model, environment, each member's overrides, seed, objective,
    the source folders) as JSON, for :func:`propagate_members` without the journals.

    The file is written complete or not at all; an existing file is replaced only when it
    is a members file bmh wrote (or with ``overwrite``)."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"members file {str(p)!r} is a folder; expected a file name")
    if p.exists() and not overwrite:
        try:
            old = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = None
        if not (isinstance(old, dict) and old.get("format") == MEMBERS_FORMAT):
            raise InputError(f"members file {str(p)!r} exists and is not a members file bmh wrote; choose another "
                             "name or pass overwrite")
    _write_json_atomic(p, members_document(result))
    return p


def _write_json_atomic(p: Path, doc: Any) -> None:
    from bmh.fsutil import json_safe

    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.tmp-", dir=p.parent)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a result file is ordinary
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(json.dumps(json_safe(doc), indent=1, allow_nan=False) + "\n")
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_members(path_or_dict: str | os.PathLike[str] | Mapping[str, Any]) -> dict[str, Any]:
    """Read (and check) a members file written by :func:`write_members`."""
    if isinstance(path_or_dict, Mapping):
        doc: Any = dict(path_or_dict)
        where = "members"
    else:
        where = f"members file {str(path_or_dict)!r}"
        try:
            doc = json.loads(Path(path_or_dict).read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(f"{where}: no such file") from None
        except (OSError, ValueError, UnicodeDecodeError):
            raise InputError(f"{where}: not JSON; expected the members.json of bmh ensemble") from None
    if not isinstance(doc, dict) or doc.get("format") != MEMBERS_FORMAT:
        raise InputError(f"{where}: not a {MEMBERS_FORMAT} document (format "
                         f"{doc.get('format') if isinstance(doc, dict) else None!r})")
    for k in ("model", "environment"):
        if not isinstance(doc.get(k), str) or not doc[k]:
            raise InputError(f"{where}: {k!r} is {doc.get(k)!r}; expected a model/environment name or file")
    members = doc.get("members")
    if not isinstance(members, list):
        raise InputError(f"{where}: 'members' is {type(members).__name__}; expected a list")
    for i, m in enumerate(members):
        ov = m.get("overrides") if isinstance(m, dict) else None
        if not isinstance(ov, dict) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in ov.values()):
            raise InputError(f"{where}: member {i + 1} has no 'overrides' of finite numbers")
    return doc


def propagate_members(path_or_dict: str | os.PathLike[str] | Mapping[str, Any], *,
                      pulse_scale: float | None = None, executor: Executor | None = None,
                      duration_s: float | None = None, model: str | None = None,
                      environment: str | None = None) -> dict[str, Any]:
    """:func:`propagate` the members of a members file (default: on its model and
    environment)."""
    doc = load_members(path_or_dict)
    if not doc["members"]:
        raise InputError("members file: no members to run")
    out = propagate([m["overrides"] for m in doc["members"]], model or doc["model"],
                    environment or doc["environment"], pulse_scale=pulse_scale, executor=executor,
                    duration_s=duration_s)
    out["members"] = [{k: m.get(k) for k in ("seed", "source", "objective")} for m in doc["members"]]
    return out


# ----------------------------------------------------------------------------- writing
def ensemble_document(result: EnsembleResult) -> dict[str, Any]:
    """``ensemble.json``: the members, the parameter spread, the propagated ranges, the
    Pareto front, the counts."""
    best = result.best
    return {
        "targets": result.targets, "model": result.model, "environment": result.environment,
        "sources": [{"path": str(j.path), "seed": j.seed, "points": len(j.points),
                     "cut_last_line": j.skipped_cut_line} for j in result.journals],
        "groups": {"paper": f"quantity starts with {', '.join(PAPER_PREFIXES)} (case itself)",
                   "physiology": "every other target"},
        "selection": {"n_max": result.n_max, "allowed_misses": result.allowed_misses,
                      "rule": "every target with weight > 0 passes, except the allowed misses"},
        "evaluated": result.n_evaluated, "failed": result.n_failed, "distinct_points": len(result.points),
        "meeting_targets": result.n_meeting,
        "best": None if best is None else best.summary(),
        "members": [p.summary() for p in result.members],
        "parameter_spread": result.spread,
        "propagation": result.propagation,
        "pareto_front": [p.summary() for p in result.front],
        "miss_counts": result.miss_counts,
    }


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def ensemble_markdown(result: EnsembleResult) -> str:
    """``ensemble.md``: Markdown tables of the front, the members, the spread, the criteria."""
    L = [f"# Calibration ensemble: {result.targets}", "",
         f"Case `{result.model}` / `{result.environment}`; journals: "
         + ", ".join(f"`{j.path}` (seed {j.seed}, {len(j.points)} points)" for j in result.journals) + ".", "",
         f"{result.n_evaluated} evaluations ({result.n_failed} failed), {len(result.points)} distinct points; "
         f"{result.n_meeting} meet the targets (every target with weight > 0 passes"
         + (f", except {', '.join(result.allowed_misses)}" if result.allowed_misses else "")
         + f"); {len(result.members)} members (at most {result.n_max}, spread over the seeds).", "",
         "Groups: **paper** = the seed paper's numbers (`" + "`, `".join(PAPER_PREFIXES)
         + "` of the case itself), **physiology** = every other target; a group's cost is the sum of its "
         "rows' costs (paper + physiology = objective).", ""]
    best = result.best
    L += ["## Pareto front (paper cost vs physiology cost)", "",
          "| point | objective | paper cost | physiology cost | misses | member |", "|---|---|---|---|---|---|"]
    ids = {id(p) for p in result.members}
    for p in result.front:
        L.append(f"| {p.label} | {_fmt(p.objective)} | {_fmt(p.paper_cost)} | {_fmt(p.physiology_cost)} | "
                 f"{len(p.misses())} | {'best' if p is best else ('yes' if id(p) in ids else '')} |")
    L += ["", "## Members", ""]
    if not result.members:
        L += ["No evaluated point meets the targets. Targets missed most often over the distinct points:", "",
              "| target | points missing it |", "|---|---|"]
        L += [f"| {k} | {v} |" for k, v in list(result.miss_counts.items())[:15]]
    else:
        L += ["| point | objective | paper cost | physiology cost | allowed misses |", "|---|---|---|---|---|"]
        for p in result.members:
            L.append(f"| {p.label}{' (best)' if p is best else ''} | {_fmt(p.objective)} | {_fmt(p.paper_cost)} | "
                     f"{_fmt(p.physiology_cost)} | {', '.join(p.misses()) or '-'} |")
        L += ["", "## Parameter spread over the members", "",
              f"Spread = (max - min) on the optimiser's scale (log for log-scale parameters), as a fraction of the "
              f"bounds; at bound = members within {AT_BOUND:.0%} of a bound.", "",
              "| parameter | unit | bounds | min | median | max | spread | at bound |", "|---|---|---|---|---|---|---|---|"]
        for s in result.spread:
            name = s["paths"][0] + (f" (+{len(s['paths']) - 1})" if len(s["paths"]) > 1 else "")
            at = []
            if s["at_lower_bound"]:
                at.append(f"{len(s['at_lower_bound'])} low")
            if s["at_upper_bound"]:
                at.append(f"{len(s['at_upper_bound'])} high")
            L.append(f"| {name} | {s['unit']} | [{_fmt(s['bounds'][0])}, {_fmt(s['bounds'][1])}] | {_fmt(s['min'])} | "
                     f"{_fmt(s['median'])} | {_fmt(s['max'])} | {s['spread_of_bounds']:.0%} | "
                     f"{'**' + ', '.join(at) + '**' if at else ''} |")
    prop = result.propagation
    if prop:
        for case in prop["cases"]:
            L += ["", f"## Criteria over the members (pulse scale {_fmt(case['pulse_scale'])})", "",
                  f"{len(case['values']) - len(case['errors'])} of {len(case['values'])} members ran"
                  + (f"; failed: {', '.join(str(e['member']) for e in case['errors'])}" if case["errors"] else "")
                  + ".", "", "| criterion | summary path | unit | min | median | max |", "|---|---|---|---|---|---|"]
            for k, r in case["ranges"].items():
                c = prop["criteria"][k]
                L.append(f"| {k} | `{c['path']}` | {c['unit']} | {_fmt(r['min'])} | {_fmt(r['median'])} | "
                         f"{_fmt(r['max'])} |")
    return "\n".join(L) + "\n"


def write_pareto_png(result: EnsembleResult, path: str | os.PathLike[str]) -> Path:
    """``pareto.png``: paper cost vs physiology cost of every point (faint), the front, the
    members and the best member (matplotlib, imported here only)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 5.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    xy = np.array([[p.paper_cost, p.physiology_cost] for p in result.points]).reshape(-1, 2)
    if len(xy):
        ax.scatter(xy[:, 0], xy[:, 1], s=6, color="0.6", alpha=0.3, lw=0, label=f"all points ({len(xy)})")
    fr = np.array([[p.paper_cost, p.physiology_cost] for p in result.front]).reshape(-1, 2)
    if len(fr):
        ax.plot(fr[:, 0], fr[:, 1], "-o", color="tab:blue", ms=4, lw=1.2, label=f"Pareto front ({len(fr)})")
    mb = np.array([[p.paper_cost, p.physiology_cost] for p in result.members]).reshape(-1, 2)
    if len(mb):
        ax.scatter(mb[:, 0], mb[:, 1], s=30, facecolor="none", edgecolor="tab:orange", lw=1.3,
                   label=f"ensemble members ({len(mb)})")
    best = result.best
    if best is not None:
        ax.scatter([best.paper_cost], [best.physiology_cost], s=140, marker="*", color="tab:red", zorder=5,
                   label=f"best member ({best.label})")
    # costs are >= 0 and span decades; symlog keeps the zeros (1 = one tolerance, squared)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_yscale("symlog", linthresh=1.0)
    if len(xy):
        lo = xy.min(axis=0)
        ax.set_xlim(left=0 if lo[0] < 1 else 0.7 * lo[0])
        ax.set_ylim(bottom=0 if lo[1] < 1 else 0.7 * lo[1])
    ax.set_xlabel("paper cost (Table 4, events, pulse)")
    ax.set_ylabel("physiology cost (plausibility, seat, severity, Stemper)")
    ax.set_title(f"{result.targets}: {len(result.journals)} calibration(s), {result.n_meeting} of {len(xy)} points "
                 "meet the targets",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8, loc="upper right")
    out = Path(path)
    fig.savefig(out)
    return out


def _write(result: EnsembleResult, od: Any) -> None:
    from bmh.fsutil import json_safe

    with od as tmp:
        (tmp / "ensemble.json").write_text(json.dumps(json_safe(ensemble_document(result)), indent=1,
                                                      allow_nan=False) + "\n", encoding="utf-8")
        (tmp / "ensemble.md").write_text(ensemble_markdown(result), encoding="utf-8")
        _write_json_atomic(tmp / "members.json", members_document(result))
        write_pareto_png(result, tmp / "pareto.png")


def write_ensemble(result: EnsembleResult, out_dir: str | os.PathLike[str], *, overwrite: bool = False) -> list[str]:
    """Write ``ensemble.json``, ``ensemble.md``, ``members.json`` (:func:`write_members`'s
    format) and ``pareto.png`` into ``out_dir``: all of them or none, and never into a
    folder holding files bmh did not write unless ``overwrite``
    (:func:`bmh.fsutil.output_directory`, kind ``ensemble``). Returns the files written."""
    from bmh.fsutil import output_directory

    od = output_directory(out_dir, overwrite=overwrite, kind="ensemble")
    _write(result, od)
    return list(od.files)

