"""The fast path of many-run work: one parsed case, variants applied to its arrays.

``bmh.run.simulate`` reads and validates the TOML files, builds the core's arrays, solves
the equilibrium, integrates and computes every response -- for every run. A study varies
a few parameters of one base case, so :class:`FastCase` does the per-case work once:

- the model and environment files are read, validated and compiled once (the raw TOML is
  kept for the paths that need a re-parse);
- a factor whose path maps onto entries of the compiled arrays (joint-law scalars, the
  neck defaults, contact-law scalars, posture angles) is written into a
  copy of that array, converted to SI exactly as the loader does (``value * unit factor``), and checked
  like the loader checks it (sign, bounds, damping-time order); a pulse parameter re-parses
  the environment and rebuilds only the pulse table; any other path (body masses,
  geometry, seat planes -- the seat summary reads the plane angles from the spec -- ...) is
  applied to the cached raw TOML and re-parsed -- still without reading a
  file;
- the equilibrium solve starts from the base case's solution (optional, ``warm_start``);
- only the summary the kept responses need is computed (criteria only when a kept
  response is a criterion).

Results equal :func:`bmh.run.simulate`'s for the same variant: bit-identical with
``warm_start=False``; with the warm start the equilibrium differs only within the solver's
tolerance (tests/test_study_fastcase.py measures both).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bmh import responses as resp
from bmh.core import assemble
from bmh.core import dynamics as dyn
from bmh.errors import BmhError, InputError, SimulationError
from bmh.model import load as loader
from bmh.model.spec import EnvironmentSpec, ModelSpec, Parameter
from bmh.study.paths import lookup
from bmh.units import UNITS

__all__ = ["PULSE_SCALE", "CaseSpec", "FastCase", "get_case", "run_chunk"]

#: pseudo-path of a factor on the sled pulse amplitude (``simulate(pulse_scale=...)``)
PULSE_SCALE = "pulse_scale"

_JOINT_COLS = {
    "stiffness": dyn.JL_K, "end_stiffness": dyn.JL_KEND, "end_hardening": dyn.JL_KHARD,
    "damping_a": dyn.JL_CA, "damping_b": dyn.JL_CB, "damping_c": dyn.JL_CC,
    "damping_t1": dyn.JL_T1, "damping_t2": dyn.JL_T2, "damping_t3": dyn.JL_T3, "damping_t4": dyn.JL_T4,
}
_LAW_COLS = {k: i for i, k in enumerate(loader.LAW_SCHEMA)}  # the law table's column order


@dataclass(frozen=True)
class CaseSpec:
    """Everything that defines a base case (picklable; the cache key in workers)."""

    model: str
    environment: str
    pulse: str | None = None
    pulse_scale: float = 1.0
    overrides: tuple[tuple[str, Any], ...] = ()
    responses: tuple[str, ...] = ()
    warm_start: bool = True
    duration_s: float | None = None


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


class FastCase:
    """A parsed, compiled and equilibrated base case; variants run from it."""

    def __init__(self, spec: CaseSpec) -> None:
        self.spec = spec
        mpath, mb = loader._resolve(spec.model, loader.BUILTIN_MODELS)
        self.mraw, self.msrc = loader._read_toml(mpath, mb)
        epath, eb = loader._resolve(spec.environment, loader.BUILTIN_ENVIRONMENTS)
        self.eraw, self.esrc = loader._read_toml(epath, eb)
        if not (np.isfinite(spec.pulse_scale) and spec.pulse_scale >= 0):
            raise InputError(f"pulse_scale: {spec.pulse_scale!r}, expected a number >= 0")
        fixed = dict(spec.overrides)
        if fixed:
            self.mraw, rest = loader.apply_overrides(self.mraw, fixed, what="model")
            self.eraw, rest = loader.apply_overrides(self.eraw, rest, what="environment")
            if rest:
                raise InputError(f"{next(iter(rest))}: no such parameter in the model or environment file")
        self.mspec, self.espec = self._parse({}, {})
        self.params: dict[str, tuple[str, Parameter]] = {}
        for p in self.mspec.parameters:
            self.params[p.path] = ("model", p)
        for p in self.espec.parameters:
            self.params.setdefault(p.path, ("environment", p))
        # the checks bmh.run.simulate makes before a run (pulse and mass plausibility)
        self._plausible(self.mspec, self.espec, spec.pulse_scale)
        self._pulse_sections: dict[float, dict[str, Any]] = {}
        self.base = assemble.build(self.mspec, self.espec, pulse_scale=spec.pulse_scale)
        assemble.equilibrate(self.base)
        self.x_eq = self.base.x_eq.copy()  # root pose and relaxed joint angles
        self._plans: dict[str, Any] = {}
        #: criteria the kept responses name ("criteria.NIC" -> "NIC"); computed only those
        self.criteria = sorted({r.split(".")[1] for r in spec.responses if r.startswith("criteria.")})
        self.need_criteria = bool(self.criteria)

    # ---------------------------------------------------------------- parsing
    def _parse(self, mover: Mapping[str, Any], eover: Mapping[str, Any]) -> tuple[ModelSpec, EnvironmentSpec]:
        mraw = self.mraw
        if mover:
            mraw, rest = loader.apply_overrides(mraw, mover, what="model")
            if rest:
                raise InputError(f"{next(iter(rest))}: no such parameter in the model or environment file")
        eraw = self.eraw
        if eover:
            eraw, rest = loader.apply_overrides(eraw, eover, what="environment")
            if rest:
                raise InputError(f"{next(iter(rest))}: no such parameter in the model or environment file")
        mspec = loader.parse_model(mraw, self.msrc) if (mover or not hasattr(self, "mspec")) else self.mspec
        espec = (loader.parse_environment(eraw, self.esrc, pulse=self.spec.pulse)
                 if (eover or not hasattr(self, "espec")) else self.espec)
        if mover or eover:
            loader.check_case(mspec, espec)
        if isinstance(espec.pulse.time_s, tuple):
            # the pulse as arrays once: the summary converts the (~15 000-sample) tuple for
            # every run otherwise (same values, so the same results)
            espec = dataclasses.replace(espec, pulse=dataclasses.replace(
                espec.pulse, time_s=np.asarray(espec.pulse.time_s, dtype=float),
                accel_m_s2=np.asarray(espec.pulse.accel_m_s2, dtype=float)))
        return mspec, espec

    def _plausible(self, mspec: ModelSpec, espec: EnvironmentSpec, scale: float) -> None:
        from bmh.run import check_case_plausible

        check_case_plausible(mspec, espec, pulse=self.spec.pulse, pulse_scale=scale, duration_s=self.spec.duration_s)

    def pulse_section(self, env: EnvironmentSpec, scale: float, old: Mapping[str, Any]) -> dict[str, Any]:
        """``summary["pulse"]`` as :func:`bmh.run.simulate` writes it (over the simulated
        window), computed once per pulse."""
        from bmh.env import pulse as pulse_mod
        from bmh.run import _pulse_summary

        same = env is self.espec
        if same and scale in self._pulse_sections:
            return self._pulse_sections[scale]
        duration = self.spec.duration_s or env.duration
        prep, _ = pulse_mod.pulse_problems(np.asarray(env.pulse.time_s), np.asarray(env.pulse.accel_m_s2) * scale,
                                           run_duration_s=duration)
        sec = _pulse_summary(prep, old)
        if same:
            self._pulse_sections[scale] = sec
        return sec

    def where(self, path: str) -> str:
        """``"model"``, ``"environment"`` or ``"pulse_scale"`` for a factor path (InputError if neither)."""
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
        """How a value at ``path`` reaches the compiled arrays: (array name, row, col,
        SI factor, check, bounds) or None (re-parse)."""
        if path in self._plans:
            return self._plans[path]
        plan = None
        entry = self.params.get(path)
        parts = path.split(".")
        if entry is not None and isinstance(entry[1].value, (int, float)) and not isinstance(entry[1].value, bool):
            what, p = entry
            if what == "model" and len(parts) == 3 and parts[0] == "joints" and parts[2] in _JOINT_COLS:
                j = next((jj for jj in self.mspec.joints if jj.name == parts[1]), None)
                if j is not None:
                    dim, _, check = loader.JOINT_LAW_SCHEMA[parts[2]]
                    row = self.base.body_names.index(j.child)
                    plan = ("jl", (row,), _JOINT_COLS[parts[2]], UNITS[dim][p.unit], check, p.bounds, path)
            elif what == "model" and len(parts) == 3 and parts[0] == "contact_laws" and parts[2] in _LAW_COLS:
                names = [lw.name for lw in self.mspec.laws]
                if parts[1] in names:
                    dim, _, check = loader.LAW_SCHEMA[parts[2]]
                    plan = ("law", (names.index(parts[1]),), _LAW_COLS[parts[2]], UNITS[dim][p.unit], check, p.bounds, path)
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
    def core_model(self, overrides: Mapping[str, Any]) -> assemble.CoreModel:
        """The compiled (not yet equilibrated) case of one variant."""
        direct, mover, eover = [], {}, {}
        scale = self.spec.pulse_scale
        for path, value in overrides.items():
            if path == PULSE_SCALE:
                scale = float(value)
                if not (np.isfinite(scale) and scale >= 0):
                    raise InputError(f"pulse_scale: {value!r}, expected a number >= 0")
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
        pulse_only = bool(eover) and all(k.split(".", 1)[0] == "pulse" for k in eover)
        if mover or (eover and not pulse_only):
            mspec, espec = self._parse(mover, eover)
            self._plausible(mspec, espec, scale)
            cm = assemble.build(mspec, espec, pulse_scale=scale)
        else:
            cm = _copy_case(self.base)
            if pulse_only or scale != self.spec.pulse_scale:
                # only the pulse changes: a new (validated) environment, a new pulse table
                espec = self._parse({}, eover)[1] if pulse_only else self.espec
                self._plausible(self.mspec, espec, scale)
                cm = dataclasses.replace(cm, env=espec, tab_a=assemble.pulse_table(espec, scale))
        touched_t = set()
        for plan, v in direct:
            arr, rows, col, factor = plan[0], plan[1], plan[2], plan[3]
            si = v * factor
            for row in rows:
                if arr == "jl":
                    cm.jl[row, col] = si
                    if dyn.JL_T1 <= col <= dyn.JL_T4:
                        touched_t.add(row)
                else:
                    cm.law[row, col] = si
        for row in touched_t:
            times = cm.jl[row, dyn.JL_T1:dyn.JL_T4 + 1]
            if np.any(np.diff(times) < 0):
                name = self.mspec.joints[row - 1].name
                raise loader._err(f"joints.{name}.damping_t1..t4",
                                  f"{[round(float(t) * 1e3, 6) for t in times]} ms, expected t1 <= t2 <= t3 <= t4")
        return cm

    def simulate(self, overrides: Mapping[str, Any], *, full: bool = False) -> dict[str, Any]:
        """Run one variant; returns ``{"responses": {path: value}, "timing_ms": {...}, "cpu_ms": {...}}``
        (``"summary"`` too with ``full``). Raises BmhError for an invalid or failed variant."""
        clock = (time.perf_counter, time.process_time)
        t0 = [c() for c in clock]
        cm = self.core_model(overrides)
        t1 = [c() for c in clock]
        try:
            assemble.equilibrate(cm, self.x_eq if self.spec.warm_start else None)
            t2 = [c() for c in clock]
            raw = assemble.run(cm, duration=self.spec.duration_s)
        except SimulationError as exc:  # the same wording as bmh.run.simulate's
            from bmh.run import _SCIPY_WORDS

            msg = _SCIPY_WORDS.sub("", str(exc))
            if msg != str(exc):
                raise SimulationError(msg) from None
            raise
        t3 = [c() for c in clock]
        ds = resp.compute_responses(raw)
        summary = resp.summarize(_Variables(ds), raw)
        summary["pulse"] = self.pulse_section(cm.env, float(overrides.get(PULSE_SCALE, self.spec.pulse_scale)),
                                              summary["pulse"])
        if self.need_criteria or full:
            from bmh.criteria import criteria_summary

            summary["criteria"] = criteria_summary(ds, strict=False, only=None if full else self.criteria)
        if any(r.startswith("stemper.") for r in self.spec.responses):  # the head-neck component case
            from bmh.head_neck import stemper_summary

            summary["stemper"] = stemper_summary(ds)
        t4 = [c() for c in clock]

        def phases(k: int) -> dict[str, float]:
            return {"setup": 1e3 * (t1[k] - t0[k]), "equilibrium": 1e3 * (t2[k] - t1[k]),
                    "integrate": 1e3 * (t3[k] - t2[k]), "responses": 1e3 * (t4[k] - t3[k])}

        out: dict[str, Any] = {"responses": {r: lookup(summary, r) for r in self.spec.responses},
                               "timing_ms": phases(0), "cpu_ms": phases(1)}
        if full:
            out["summary"] = summary
        return out


class _Variables:
    """``ds[name]`` as the dataset's stored variable (``.values``, ``.attrs``) instead of a
    new DataArray per access: :func:`bmh.responses.summarize` reads ~70 of them, and
    building a DataArray each time costs about as much as the rest of the summary."""

    __slots__ = ("_v",)

    def __init__(self, ds: Any) -> None:
        self._v = ds.variables

    def __getitem__(self, name: str) -> Any:
        return self._v[name]


def _copy_case(b: assemble.CoreModel) -> assemble.CoreModel:
    """A copy of a compiled, not yet equilibrated case whose arrays a variant may write
    (every array of the tree/joint/contact tables: the equilibrium writes the tone and
    the seat preload, the head-restraint placement the face planes); the large pulse table
    is shared (read only). Works with the flat array layout and with the bundled one."""
    def cp(nt: Any) -> Any:
        return nt._replace(**{k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in nt._asdict().items()})

    names = {f.name for f in dataclasses.fields(b)}
    fresh: dict[str, Any] = {k: np.zeros(0) for k in ("q0", "mem_p0", "mem_d0", "mem_u0") if k in names}
    if "mem0" in names:
        fresh["mem0"] = None
    if "seat" in names:
        fresh["seat"] = {}
    if hasattr(b, "joints") and hasattr(b.joints, "_replace"):
        return dataclasses.replace(b, tree=cp(b.tree), joints=cp(b.joints), contacts=cp(b.contacts),
                                   origin_ref=b.origin_ref.copy(), **fresh)
    return dataclasses.replace(b, jl=b.jl.copy(), law=b.law.copy(), pl_n=b.pl_n.copy(),
                               pl_pt=b.pl_pt.copy(), **fresh)


_CACHE: dict[CaseSpec, FastCase] = {}
_CACHE_MAX = 4


def get_case(spec: CaseSpec) -> FastCase:
    """The :class:`FastCase` of ``spec``, built once per process."""
    case = _CACHE.get(spec)
    if case is None:
        if len(_CACHE) >= _CACHE_MAX:
            _CACHE.pop(next(iter(_CACHE)))
        case = _CACHE[spec] = FastCase(spec)
    return case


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
