"""The one case pipeline: (occupant, environment, pulse, overrides) -> results.

Every path that runs the model goes through :class:`Case`: ``bmh run`` and
:func:`bmh.run.simulate`, the protocols, studies, calibration, sensitivity and ensembles.
A case is parsed, checked, compiled and equilibrated once; its variants (a few changed
parameters) run from it:

- the model and environment files are read, validated and compiled once (the raw TOML is
  kept for the paths that need a re-parse);
- a variant's parameter whose path maps onto entries of the compiled arrays (joint-law
  scalars, the neck defaults, contact-law scalars, posture angles) is written into a copy
  of that array, converted to SI exactly as the loader does (``value * unit factor``) and
  checked like the loader checks it (sign, bounds, damping-time order); a pulse parameter
  re-parses the environment and rebuilds only the pulse table; any other path (body
  masses, geometry, seat planes, ...) is applied to the cached raw TOML and re-parsed,
  still without reading a file;
- the equilibrium of a variant starts from the base case's solution (``warm_start``; off,
  it is solved from the fixed starts and the variant equals a fresh case bit for bit);
- the output is chosen by the caller: :meth:`Case.result` gives the labelled responses
  and the whole summary (what ``bmh run`` writes); :meth:`Case.simulate` gives the kept
  summary values only, computing just the criteria they name (what a study keeps).

Before a case runs, its pulse, masses, duration and integrator step are checked
(:func:`bmh.run.check_case_plausible`); ``force`` runs anyway and records the refusals.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh import responses as resp
from bmh.checks import check_case_plausible, check_time_options, rk4_failure_hint
from bmh.core import assemble
from bmh.core import dynamics as dyn
from bmh.errors import BmhError, InputError, SimulationError
from bmh.laws import DEFAULT_JOINT_LAW
from bmh.model import load as loader
from bmh.model.spec import EnvironmentSpec, ModelSpec, Parameter
from bmh.summary_paths import lookup
from bmh.units import UNITS

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["PULSE_SCALE", "STOP_POINTS", "Case", "CaseSpec", "Result", "Stopped", "get_case", "run_chunk"]

#: pseudo-path of a variant's factor on the sled pulse amplitude (``simulate(pulse_scale=...)``)
PULSE_SCALE = "pulse_scale"

_JOINT_COLS = {
    "stiffness": dyn.JL_K, "end_stiffness": dyn.JL_KEND, "end_hardening": dyn.JL_KHARD,
    "damping_a": dyn.JL_CA, "damping_b": dyn.JL_CB, "damping_c": dyn.JL_CC,
    "damping_t1": dyn.JL_T1, "damping_t2": dyn.JL_T2, "damping_t3": dyn.JL_T3, "damping_t4": dyn.JL_T4,
}
_LAW_COLS = {k: i for i, k in enumerate(loader.LAW_SCHEMA)}  # the law table's column order

# the equilibrium error of bmh.core quotes the solver's own words ("`ftol` termination
# condition is satisfied."), which say nothing to a user: they are dropped
_SCIPY_WORDS = re.compile(r"(?<=of body weight): [^;)]*")


class Stopped(Exception):  # a run stopped on request, not an error of the input (no BmhError)
    """:meth:`Case.result` stopped at a phase boundary because its ``stop`` callable said so
    (e.g. the workbench's client has sent a newer request); ``.after``: the last phase done."""

    def __init__(self, after: str) -> None:
        super().__init__(f"run stopped on request after its {after} phase")
        self.after = after


#: the phase boundaries of :meth:`Case.result` at which its ``stop`` callable is asked
STOP_POINTS = ("equilibrium", "integration", "responses")


@dataclass
class Result:
    """One simulated case: the specs it ran with, the labelled responses, the summary."""

    model: ModelSpec
    environment: EnvironmentSpec
    responses: xr.Dataset
    summary: dict[str, Any]
    raw: assemble.RawResult = field(repr=False)
    timings_s: dict[str, float] = field(default_factory=dict)
    #: lines the user should know about the output folder (files kept, stale folders removed)
    output_notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class CaseSpec:
    """Everything that defines a case (picklable; hashable unless ``pulse`` is a pair of
    arrays -- then it is not cached).

    ``pulse``: a CSV path replacing the environment's pulse, or ``(time_s, accel_m_s2)``;
    ``pulse_scale`` >= 0 and ``pulse_sign`` (1 or -1) multiply it; ``overrides``: fixed
    ``(path, value)`` pairs (values in the file's unit); ``responses``: the summary paths
    :meth:`Case.simulate` keeps; ``duration_s``, ``dt_s``, ``output_interval_s``,
    ``integrator``: the environment's ``[simulation]`` settings replaced (SI);
    ``force``: run even when a plausibility check refuses.
    """

    model: str
    environment: str
    pulse: Any = None
    pulse_scale: float = 1.0
    overrides: tuple[tuple[str, Any], ...] = ()
    responses: tuple[str, ...] = ()
    warm_start: bool = True
    duration_s: float | None = None
    dt_s: float | None = None
    output_interval_s: float | None = None
    integrator: str | None = None
    pulse_sign: float = 1.0
    force: bool = False
    #: a run without a pulse on purpose (pulse_scale 0, not checked; :func:`bmh.run.simulate`)
    at_rest: bool = False


def _dimension(unit: str, hint: str) -> str:
    for dim, units in UNITS.items():
        if unit in units and (hint == "" or dim == hint):
            return dim
    for dim, units in UNITS.items():
        if unit in units:
            return dim
    raise KeyError(unit)


def _passes(check: str, v: float) -> bool:
    if check == ">0":
        return v > 0
    if check == ">=0":
        return v >= 0
    if check == "ratio":
        return 0 < v <= 1
    return math.isfinite(v)


def _check_scale(value: Any) -> float:
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise InputError(f"pulse_scale: {value!r}, expected a number >= 0")
    return float(value)


def explain_failure(exc: SimulationError, integrator: str, cm: assemble.CoreModel | None = None,
                    dt: float = 0.0, duration: float = 0.0) -> SimulationError:
    """The error of a failed run in the user's words: the equilibrium solver's own words
    dropped; for a numerical failure of rk4, this case's stability limit and a step that
    works (``cm``: the case that ran, at step ``dt`` for ``duration`` [s])."""
    msg = _SCIPY_WORDS.sub("", str(exc))
    if integrator == "rk4" and "numerical failure" in msg and cm is not None:
        msg += rk4_failure_hint(cm, dt, duration)
    return exc if msg == str(exc) else SimulationError(msg)


class Case:
    """A parsed, checked, compiled and equilibrated case; its variants run from it."""

    def __init__(self, spec: CaseSpec) -> None:
        self.spec = spec
        self.scale = _check_scale(spec.pulse_scale)
        if spec.at_rest:
            if self.scale not in (0, 1):
                raise InputError(f"pulse_scale: {spec.pulse_scale!r} with at_rest, expected none (an at-rest run "
                                 "has no pulse)")
            self.scale = 0.0
        if spec.pulse_sign not in (1, -1):
            raise InputError(f"pulse sign: {spec.pulse_sign}, expected 1 or -1")
        self.sign = float(spec.pulse_sign)
        check_time_options(spec.dt_s, spec.duration_s, spec.output_interval_s)
        mpath, mb = loader._resolve(spec.model, loader.BUILTIN_MODELS)
        self.mraw, self.msrc = loader._read_toml(mpath, mb)
        epath, eb = loader._resolve(spec.environment, loader.BUILTIN_ENVIRONMENTS)
        self.eraw, self.esrc = loader._read_toml(epath, eb)
        fixed = dict(spec.overrides)
        if fixed:
            self.mraw, rest = loader.apply_overrides(self.mraw, fixed, what="model")
            self.eraw, rest = loader.apply_overrides(self.eraw, rest, what="environment")
            if rest:
                raise loader._err(next(iter(rest)),
                                  "no such parameter in the model or environment file (--set KEY=VALUE)")
        self.mspec = loader.parse_model(self.mraw, self.msrc)
        self.espec = self._parse_env(self.eraw)
        loader.check_case(self.mspec, self.espec)
        self.duration = spec.duration_s or self.espec.duration
        self.dt = spec.dt_s or self.espec.dt
        self.integrator = spec.integrator or self.espec.integrator
        self.output_interval = spec.output_interval_s
        if spec.dt_s is not None and spec.output_interval_s is None:
            # the environment's output interval stays (a finer step does not mean finer
            # output); a step that does not divide it samples every whole number of steps above it
            out_dt = self.espec.output_interval
            k = out_dt / spec.dt_s
            self.output_interval = (out_dt if abs(k - round(k)) <= 1e-6 and round(k) >= 1
                                    else spec.dt_s * max(1, math.ceil(k - 1e-9)))
        if (spec.dt_s, spec.duration_s, spec.output_interval_s, spec.integrator) != (None, None, None, None):
            from bmh.model.environment_file import CLI_SETTING_NAMES, check_sim_settings

            check_sim_settings(self.duration, self.dt, self.output_interval or self.espec.output_interval,
                               self.integrator, names=CLI_SETTING_NAMES)
        self.params: dict[str, tuple[str, Parameter]] = {}
        for p in self.mspec.parameters:
            self.params[p.path] = ("model", p)
        for p in self.espec.parameters:
            self.params.setdefault(p.path, ("environment", p))
        #: the refusals ``force`` overrode (summary ``warnings``)
        self.warnings = self._plausible(self.mspec, self.espec, self.scale)
        self._pulse_sections: dict[float, dict[str, Any]] = {}
        try:
            self.base = assemble.equilibrate(assemble.build(self.mspec, self.espec,
                                                            pulse_scale=self.scale * self.sign))
        except SimulationError as exc:
            raise explain_failure(exc, self.integrator) from None
        self.x_eq = self.base.x_eq.copy()  # root pose and relaxed joint angles
        self._plans: dict[str, Any] = {}
        #: criteria the kept responses name ("criteria.NIC" -> "NIC"); computed only those
        self.criteria = sorted({r.split(".")[1] for r in spec.responses if r.startswith("criteria.")})

    # ---------------------------------------------------------------- parsing
    def _parse_env(self, eraw: Mapping[str, Any]) -> EnvironmentSpec:
        espec = loader.parse_environment(eraw, self.esrc, pulse=self.spec.pulse)
        if isinstance(espec.pulse.time_s, tuple):
            # the pulse as arrays once: the summary converts the (~15 000-sample) tuple for
            # every run otherwise (same values, so the same results)
            t, a = np.array(espec.pulse.time_s, dtype=float), np.array(espec.pulse.accel_m_s2, dtype=float)
            t.flags.writeable = False  # shared by every variant's spec: a value, not a buffer
            a.flags.writeable = False
            espec = dataclasses.replace(espec, pulse=dataclasses.replace(espec.pulse, time_s=t, accel_m_s2=a))
        return espec

    def _parse(self, mover: Mapping[str, Any], eover: Mapping[str, Any]) -> tuple[ModelSpec, EnvironmentSpec]:
        mspec, espec = self.mspec, self.espec
        if mover:
            mraw, rest = loader.apply_overrides(self.mraw, mover, what="model")
            if rest:
                raise InputError(f"{next(iter(rest))}: no such parameter in the model or environment file")
            mspec = loader.parse_model(mraw, self.msrc)
        if eover:
            eraw, rest = loader.apply_overrides(self.eraw, eover, what="environment")
            if rest:
                raise InputError(f"{next(iter(rest))}: no such parameter in the model or environment file")
            espec = self._parse_env(eraw)
        if mover or eover:
            loader.check_case(mspec, espec)
        return mspec, espec

    def _plausible(self, mspec: ModelSpec, espec: EnvironmentSpec, scale: float) -> list[str]:
        s = self.spec
        return check_case_plausible(mspec, espec, pulse=s.pulse, pulse_scale=scale * self.sign,
                                    duration_s=s.duration_s, dt_s=s.dt_s, integrator=s.integrator, force=s.force,
                                    at_rest=s.at_rest)

    def pulse_section(self, env: EnvironmentSpec, scale: float, old: Mapping[str, Any]) -> dict[str, Any]:
        """``summary["pulse"]`` over the simulated window, computed once per pulse."""
        from bmh.env import pulse as pulse_mod

        same = env is self.espec
        if same and scale in self._pulse_sections:
            return self._pulse_sections[scale]
        prep, _ = pulse_mod.pulse_problems(np.asarray(env.pulse.time_s),
                                           np.asarray(env.pulse.accel_m_s2) * scale * self.sign,
                                           run_duration_s=self.duration)
        sec = _pulse_summary(prep, old)
        if same:
            self._pulse_sections[scale] = sec
        return sec

    def where(self, path: str) -> str:
        """``"model"``, ``"environment"`` or ``"pulse_scale"`` for a variant's path (InputError if neither)."""
        if path == PULSE_SCALE:
            return PULSE_SCALE
        if path in self.params:
            return self.params[path][0]
        # a plain entry (e.g. simulation settings) that apply_overrides would accept
        for what, raw in (("model", self.mraw), ("environment", self.eraw)):
            node: Any = raw
            for k in path.split("."):
                if not isinstance(node, Mapping) or k not in node:
                    node = None
                    break
                node = node[k]
            if node is not None and not isinstance(node, Mapping):
                return what
        raise InputError(f"factor {path!r}: no such parameter in the model {self.spec.model!r} or the "
                         f"environment {self.spec.environment!r}")

    def _plan(self, path: str) -> Any:
        """How a value at ``path`` reaches the compiled arrays: (array name, rows, col,
        SI factor, check, bounds, path) or None (re-parse)."""
        if path in self._plans:
            return self._plans[path]
        plan: Any = None
        entry = self.params.get(path)
        parts = path.split(".")
        if entry is not None and isinstance(entry[1].value, (int, float)) and not isinstance(entry[1].value, bool):
            what, p = entry
            if what == "model" and len(parts) == 3 and parts[0] == "joints" and parts[2] in _JOINT_COLS:
                j = next((jj for jj in self.mspec.joints if jj.name == parts[1]), None)
                # the columns of the built-in law (a registered law keeps only the damping ones)
                if j is not None and (j.law == DEFAULT_JOINT_LAW or parts[2].startswith("damping_")):
                    dim, _, check = loader.JOINT_LAW_SCHEMA[parts[2]]
                    row = self.base.body_names.index(j.child)
                    plan = ("jl", (row,), _JOINT_COLS[parts[2]], UNITS[dim][p.unit], check, p.bounds, path)
            elif what == "model" and len(parts) == 3 and parts[0] == "contact_laws" and parts[2] in _LAW_COLS:
                names = [lw.name for lw in self.mspec.laws]
                if parts[1] in names:
                    dim, _, check = loader.LAW_SCHEMA[parts[2]]
                    plan = ("law", (names.index(parts[1]),), _LAW_COLS[parts[2]], UNITS[dim][p.unit], check,
                            p.bounds, path)
            elif what == "model" and len(parts) == 2 and parts[0] == "neck_defaults" and parts[1] in _JOINT_COLS:
                # every neck joint that does not set the key itself takes the default
                joints = self.mraw.get("joints", {})
                rows = tuple(self.base.body_names.index(j.child) for j in self.mspec.joints
                             if j.neck and parts[1] not in joints.get(j.name, {}))
                dim, _, check = loader.JOINT_LAW_SCHEMA[parts[1]]
                plan = ("jl", rows, _JOINT_COLS[parts[1]], UNITS[dim][p.unit], check, p.bounds, path)
            elif what == "environment" and len(parts) == 2 and parts[0] == "posture":
                jn = [jj.name for jj in self.mspec.joints]
                if parts[1] in jn:
                    row = self.base.body_names.index(self.mspec.joints[jn.index(parts[1])].child)
                    plan = ("jl", (row,), dyn.JL_QREF, UNITS["angle"][p.unit], "any", p.bounds, path)
        self._plans[path] = plan
        return plan

    # ---------------------------------------------------------------- one variant
    def core_model(self, overrides: Mapping[str, Any]) -> tuple[assemble.CoreModel, float, list[str]]:
        """The compiled (not yet equilibrated) case of one variant, its pulse scale and the
        refusals ``force`` overrode."""
        direct, mover, eover = [], {}, {}
        scale = self.scale
        for path, value in overrides.items():
            if path == PULSE_SCALE:
                scale = _check_scale(value)
                continue
            plan = self._plan(path)
            ok = plan is not None and isinstance(value, (int, float)) and not isinstance(value, bool)
            if ok:
                v = float(value)
                bounds = plan[5]
                ok = math.isfinite(v) and _passes(plan[4], v) and (bounds is None or bounds[0] <= v <= bounds[1])
            if ok:
                direct.append((plan, v))
            elif self.where(path) == "model":
                mover[path] = value
            else:
                eover[path] = value
        warnings = self.warnings
        pulse_only = bool(eover) and all(k.split(".", 1)[0] == "pulse" for k in eover)
        if mover or (eover and not pulse_only):
            mspec, espec = self._parse(mover, eover)
            warnings = self._plausible(mspec, espec, scale)
            cm = assemble.build(mspec, espec, pulse_scale=scale * self.sign)
        else:
            cm = assemble.copy_model(self.base)
            if pulse_only or scale != self.scale:
                # only the pulse changes: a new (validated) environment, a new pulse table
                espec = self._parse({}, eover)[1] if pulse_only else self.espec
                warnings = self._plausible(self.mspec, espec, scale)
                onset = assemble.pulse_onset_of(espec) if pulse_only else cm.pulse_onset_s
                # the damping schedule counts from the pulse onset (bmh.core.assemble.build)
                cm.jl[1:cm.nocc, dyn.JL_T1:dyn.JL_T4 + 1] += onset - cm.pulse_onset_s
                cm = dataclasses.replace(cm, env=espec, tab_a=assemble.pulse_table(espec, scale * self.sign),
                                         pulse_onset_s=onset)
        touched_t = set()
        for plan, v in direct:
            arr, rows, col, factor = plan[0], plan[1], plan[2], plan[3]
            si = v * factor
            if arr == "jl" and dyn.JL_T1 <= col <= dyn.JL_T4:
                si += cm.pulse_onset_s  # the damping times count from the pulse onset
            for row in rows:
                if arr == "jl":
                    cm.jl[row, col] = si
                    if dyn.JL_T1 <= col <= dyn.JL_T4:
                        touched_t.add(row)
                else:
                    cm.law[row, col] = si
        for row in touched_t:
            times = cm.jl[row, dyn.JL_T1:dyn.JL_T4 + 1] - cm.pulse_onset_s
            if np.any(np.diff(times) < 0):
                name = self.mspec.joints[row - 1].name
                raise loader._err(f"joints.{name}.damping_t1..t4",
                                  f"{[round(float(t) * 1e3, 6) for t in times]} ms, expected t1 <= t2 <= t3 <= t4")
        return cm, scale, warnings

    def _integrate(self, overrides: Mapping[str, Any], x0: np.ndarray | None = None,
                   stop: Callable[[str], bool] | None = None) -> tuple[assemble.RawResult, float, list[str], list[float]]:
        """Equilibrate and integrate one variant (the base case itself without overrides);
        returns the raw result, its pulse scale, warnings and the clock marks
        (perf_counter, process_time) after setup, equilibrium and integration. ``x0``: the
        equilibrium solve's first start (default: the base solution with ``warm_start``).
        ``stop(phase)`` (optional) is asked after the equilibrium and after the integration;
        True raises :class:`Stopped`."""
        clock = (time.perf_counter, time.process_time)
        marks = [c() for c in clock]
        cm: assemble.CoreModel | None = None
        try:
            if overrides or x0 is not None:
                cm, scale, warnings = self.core_model(overrides)
                marks += [c() for c in clock]
                start = x0 if x0 is not None else (self.x_eq if self.spec.warm_start else None)
                cm = assemble.equilibrate(cm, start)
            else:  # the base case, equilibrated when the case was made
                cm, scale, warnings = self.base, self.scale, self.warnings
                marks += [c() for c in clock]
            marks += [c() for c in clock]
            if stop is not None and stop("equilibrium"):
                raise Stopped("equilibrium")
            raw = assemble.run(cm, duration=self.spec.duration_s, dt=self.spec.dt_s,
                               output_interval=self.output_interval, integrator=self.spec.integrator)
        except SimulationError as exc:
            raise explain_failure(exc, self.integrator, cm, self.dt, self.duration) from None
        marks += [c() for c in clock]
        if stop is not None and stop("integration"):
            raise Stopped("integration")
        return raw, scale, warnings, marks

    def _summary(self, ds: Any, raw: assemble.RawResult, scale: float, warnings: list[str],
                 overrides: Mapping[str, Any], criteria: Sequence[str] | None) -> dict[str, Any]:
        """The summary of one run; ``criteria``: the criteria to evaluate (None: all)."""
        summary = resp.summarize(_Variables(ds), raw)
        summary["pulse"] = self.pulse_section(raw.cm.env, scale, summary["pulse"])
        s = self.spec
        summary["run"] = {
            "integrator": self.integrator, "dt_s": self.dt, "duration_s": self.duration,
            "output_interval_s": self.output_interval or self.espec.output_interval,
            "pulse_scale": scale, "pulse_sign": s.pulse_sign, "force": bool(s.force), "at_rest": bool(s.at_rest),
            "overrides": {**dict(s.overrides), **{k: v for k, v in overrides.items()}},
            "model_source": raw.cm.model.source_path, "environment_source": raw.cm.env.source_path,
        }
        summary["warnings"] = list(warnings)
        if criteria is None or criteria:
            from bmh.criteria import criteria_summary

            summary["criteria"] = criteria_summary(ds, strict=False, only=criteria)
            # a peak that comes with a limb's stop impact is flagged (T-HRC is a time, not a peak)
            summary["artefacts"] = resp.end_stop_artefacts(
                {k: v.get("t_s") for k, v in summary["criteria"].items()
                 if k != "T_HRC" and v.get("value") is not None}, summary["end_stops"]["engagements"])
        if any(r.startswith("stemper.") for r in s.responses):  # the head-neck component case
            from bmh.head_neck import stemper_summary

            summary["stemper"] = stemper_summary(ds)
        return summary

    def result(self, overrides: Mapping[str, Any] | None = None, *, criteria: bool = True,
               drawing: bool = True, stop: Callable[[str], bool] | None = None) -> Result:
        """Run one variant (the case itself without ``overrides``) with every response: the
        labelled channels and the whole summary (``criteria``: with the criteria;
        ``drawing``: with the outlines the viewer and the animation draw). ``stop(phase)``
        (optional) is asked after each phase of :data:`STOP_POINTS`; when it answers True the
        run goes no further and raises :class:`Stopped` (the Numba integration itself is not
        interrupted). It changes nothing in a run it does not stop."""
        overrides = dict(overrides or {})
        raw, scale, warnings, m = self._integrate(overrides, stop=stop)
        ds = resp.compute_responses(raw, drawing=drawing)
        if stop is not None and stop("responses"):
            raise Stopped("responses")
        summary = self._summary(ds, raw, scale, warnings, overrides, None if criteria else ())
        if not criteria:
            summary.pop("criteria", None)
        ds.attrs.update(_variant_attrs(raw.cm.env.pulse.name, summary))
        t_end = time.perf_counter()
        return Result(raw.cm.model, raw.cm.env, ds, summary, raw,
                      {"setup": m[4] - m[0], "equilibrium": m[4] - m[2], "integrate": m[6] - m[4],
                       "responses": t_end - m[6]})

    def simulate(self, overrides: Mapping[str, Any], *, full: bool = False,
                 x0: np.ndarray | None = None) -> dict[str, Any]:
        """Run one variant for the kept responses: ``{"responses": {path: value},
        "timing_ms": {...}, "cpu_ms": {...}}`` (``"summary"`` too with ``full``). Raises
        BmhError for an invalid or failed variant. ``x0``: the equilibrium solve's first
        start (instead of the warm start's base solution), e.g. the end of a continuation
        from the base case."""
        raw, scale, warnings, m = self._integrate(overrides, x0)
        ds = resp.compute_responses(raw, drawing=False, nodes=())  # the landmark nodes only
        summary = self._summary(ds, raw, scale, warnings, overrides, None if full else self.criteria)
        end = (time.perf_counter(), time.process_time())

        def phases(k: int) -> dict[str, float]:
            return {"setup": 1e3 * (m[2 + k] - m[k]), "equilibrium": 1e3 * (m[4 + k] - m[2 + k]),
                    "integrate": 1e3 * (m[6 + k] - m[4 + k]), "responses": 1e3 * (end[k] - m[6 + k])}

        out: dict[str, Any] = {"responses": {r: lookup(summary, r) for r in self.spec.responses},
                               "timing_ms": phases(0), "cpu_ms": phases(1)}
        if full:
            out["summary"] = summary
        return out


def _variant_attrs(pulse_name: str, summary: Mapping[str, Any]) -> dict[str, str]:
    """Attributes naming the variant of a run for its figures and viewer: ``pulse`` (name,
    factor, delta-V and peak) and ``overrides`` (JSON of ``summary["run"]["overrides"]``)."""
    p, run = summary.get("pulse", {}), summary.get("run", {})
    scale = run.get("pulse_scale", 1.0)
    if pulse_name.startswith("csv:"):  # the file's name, not the folder it lies in on this machine
        pulse_name = "csv:" + pulse_name[4:].replace("\\", "/").rsplit("/", 1)[-1]
    name = pulse_name + (f" x{scale:g}" if scale != 1.0 else "")
    if p.get("delta_v_kmh") is not None and p.get("peak_accel_g") is not None:
        name += f" (dV {p['delta_v_kmh']:.1f} km/h, peak {p['peak_accel_g']:.1f} g)"
    return {"pulse": name, "overrides": json.dumps(run.get("overrides", {}), default=str)}


def _pulse_summary(prep: dict[str, Any], old: Mapping[str, Any]) -> dict[str, Any]:
    from bmh.units import G0

    w, r = prep["window"], prep["record"]
    out = {"delta_v_kmh": w["delta_v"] * 3.6, "peak_accel_g": w["peak"] / G0,
           "mean_accel_g": w["mean"] / G0, "duration_s": w["duration"],
           "window_end_s": prep["window_end_s"]}
    if prep["record_end_s"] > (prep["window_end_s"] or 0.0):
        out["record"] = {"delta_v_kmh": r["delta_v"] * 3.6, "peak_accel_g": r["peak"] / G0,
                         "mean_accel_g": r["mean"] / G0, "duration_s": r["duration"],
                         "end_s": prep["record_end_s"]}
    if "definition" in old:
        out["definition"] = old["definition"] + " (over the simulated window)"
    return out


class _Variables:
    """``ds[name]`` as the dataset's stored variable (``.values``, ``.attrs``) instead of a
    new DataArray per access: :func:`bmh.responses.summarize` reads ~70 of them, and
    building a DataArray each time costs about as much as the rest of the summary."""

    __slots__ = ("_ds", "_v")

    def __init__(self, ds: Any) -> None:
        self._ds = ds
        self._v = ds.variables

    def __getitem__(self, name: str) -> Any:
        return self._v[name]

    def __contains__(self, name: str) -> bool:
        return name in self._v

    def __getattr__(self, name: str) -> Any:  # sizes, attrs, ... of the dataset itself
        return getattr(self._ds, name)


_CACHE: dict[CaseSpec, Case] = {}
_CACHE_MAX = 4


def get_case(spec: CaseSpec) -> Case:
    """The :class:`Case` of ``spec``, built once per process (a spec with an array pulse
    is not cached)."""
    try:
        case = _CACHE.get(spec)
    except TypeError:  # unhashable (a pulse given as arrays)
        return Case(spec)
    if case is None:
        if len(_CACHE) >= _CACHE_MAX:
            _CACHE.pop(next(iter(_CACHE)))
        case = _CACHE[spec] = Case(spec)
    return case


def remember(case: Case) -> None:
    """Keep an already built case for :func:`get_case` (a serial executor reuses it)."""
    try:
        _CACHE[case.spec] = case
    except TypeError:
        pass


def run_chunk(spec: CaseSpec, chunk: Sequence[tuple[Any, Mapping[str, Any]]]) -> list[dict[str, Any]]:
    """Run the variants ``[(run_id, overrides), ...]`` of one task (top level: runs in
    workers). A variant that fails is returned with ``status = "failed"`` and the message."""
    t0 = time.perf_counter()
    case = get_case(spec)
    t_case = time.perf_counter() - t0
    out = []
    for run_id, overrides in chunk:
        try:
            r = case.simulate(overrides)
            out.append({"run": run_id, "status": "ok", "error": None, **r})
        except BmhError as exc:
            out.append({"run": run_id, "status": "failed", "error": " ".join(str(exc).split()),
                        "failure": "numerical" if isinstance(exc, SimulationError) else "invalid",
                        "responses": {k: None for k in spec.responses}, "timing_ms": {}})
    if out and t_case > 1e-3:
        out[0]["timing_ms"]["case_setup"] = 1e3 * t_case
    return out
