"""Targets as data: what a model run should reproduce, with provenance.

A targets file (TOML, see ``src/bmh/data/targets/``) lists ``[[targets]]`` -- each a
path into ``summary.json`` (``quantity``), a ``value`` with ``tolerance`` (kind "value") or
a ``[lower, upper]`` range (kind "range"), a unit and a source -- and optionally a
``[calibration]`` table (the parameters to identify and the optimiser settings).

A targets file is checked like a model file when it is loaded: every ``quantity`` must be
a path of the summary schema (:mod:`bmh.summary_schema`, docs/summary_schema.md) -- a typo
is an error naming the file, the target and the nearest valid path -- and every ``unit``
must be in the unit table (:mod:`bmh.units`) and be the summary's unit for that path.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from bmh import summary_schema
from bmh.errors import InputError
from bmh.summary_paths import lookup  # one summary-path lookup for targets and studies
from bmh.units import UNITS, dimensions_of

#: where a target number may come from (the source classes of model files, without the
#: ones that describe a fitted or user-set parameter)
TARGET_SOURCE_CLASSES = ("seed", "src", "derived", "estimate")

BUILTIN_TARGETS = {
    "himmetoglu2009_bmh": "targets/himmetoglu2009_bmh.toml",
    "representative_volunteer": "targets/representative_volunteer.toml",
    "himmetoglu2009_physio": "targets/himmetoglu2009_physio.toml",
    "frontiers2021_female_hr10": "targets/frontiers2021_female_hr10.toml",
    "frontiers2021_female_hr15": "targets/frontiers2021_female_hr15.toml",
    "himmetoglu2009_paper": "targets/himmetoglu2009_paper.toml",
}


@dataclass(frozen=True)
class Target:
    name: str
    quantity: str
    kind: str  # "value" | "range"
    value: float | None
    tolerance: float | None
    lower: float | None
    upper: float | None
    unit: str
    source: str
    weight: float = 1.0  # factor on the cost in the objective (0: reported, not fitted)
    scenario: str = ""  # "" = the case itself; else a name of [scenarios]
    #: range targets: the sub-range the objective aims at (default: the range); the pass
    #: is judged on [lower, upper], so a fit pulled toward a bound ends inside it, not on it
    fit_lower: float | None = None
    fit_upper: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A run besides the case itself that targets refer to (``[scenarios.<name>]``).

    ``pulse_scale``: the sled pulse amplitude factor (e.g. 35 / 9.3 for the 35 km/h check).
    ``model`` / ``environment``: another case (e.g. the Stemper 2004 head-neck component
    case); ``neck_of_case``: that case's model gets the neck of the case's model (its
    stiffness, ROM, end stops and the passive damping level, with the candidate's overrides
    -- :func:`bmh.validation.components.head_neck_overrides`), so that a calibration of the
    whole occupant is scored on its isolated neck too."""

    name: str
    description: str
    pulse_scale: float = 1.0
    model: str | None = None
    environment: str | None = None
    neck_of_case: bool = False


@dataclass(frozen=True)
class TargetSet:
    name: str
    description: str
    model: str
    environment: str
    targets: tuple[Target, ...]
    parameters: tuple[tuple[str, ...], ...] = ()
    settings: Mapping[str, Any] = field(default_factory=dict)
    source_path: str = ""
    scenarios: Mapping[str, Scenario] = field(default_factory=dict)

    def scenario_names(self) -> list[str]:
        return sorted({t.scenario for t in self.targets if t.scenario})


def _file_err(path: str, msg: str, file: str = "") -> InputError:
    return InputError(f"targets {file + ': ' if file else ''}{path}: {msg}")


def check_quantity_and_unit(quantity: Any, unit: Any, where: str, file: str = "") -> None:
    """Raise InputError unless ``quantity`` is a summary path (:mod:`bmh.summary_schema`)
    and ``unit`` is in the unit table and is that path's unit."""
    if not isinstance(quantity, str):
        raise _file_err(f"{where}.quantity", f"{quantity!r}, expected a path into summary.json (a string)", file)
    entry = summary_schema.find(quantity)
    if entry is None:
        near = summary_schema.nearest(quantity)
        raise _file_err(f"{where}.quantity", f"{quantity!r} is not a number of summary.json; nearest valid path: "
                                        f"{near[0]!r} (all paths: docs/summary_schema.md)", file)
    if not isinstance(unit, str):
        raise _file_err(f"{where}.unit", f"{unit!r}, expected a unit string ({entry.unit!r} for {quantity})", file)
    dims = dimensions_of(unit)
    if not dims:
        known = sorted({u for spellings in UNITS.values() for u in spellings if u})
        raise _file_err(f"{where}.unit", f"{unit!r} is not in the unit table (bmh.units: {', '.join(known)}); "
                                    f"{quantity} is in {entry.unit!r}", file)
    if unit != entry.unit:
        same = [d for d in dims if entry.unit in UNITS[d]]
        hint = (f"; convert the numbers (1 {unit} = {UNITS[same[0]][unit] / UNITS[same[0]][entry.unit]:g} "
                f"{entry.unit})") if same else ""
        raise _file_err(f"{where}.unit", f"{unit!r}, expected {entry.unit!r}: the unit of {quantity} in "
                                    f"summary.json{hint}", file)


def load_targets(name_or_path: str | Path) -> TargetSet:
    """Load a targets file (built-in name or TOML path) and check it.

    The tables are checked in file order, each by its own step: the table names, then
    ``[scenarios]``, ``[meta]``, ``[[targets]]`` and ``[calibration]``; every message names
    the file."""
    raw, src = _read_targets_file(str(name_or_path))

    def err(path: str, msg: str) -> InputError:
        return _file_err(path, msg, src)

    for k in raw:
        if k not in ("meta", "targets", "calibration", "scenarios"):
            raise err(k, "unknown table, expected meta, targets, calibration, scenarios")
    scenarios = _parse_scenarios(raw.get("scenarios", {}), err)
    meta = raw.get("meta")
    if not isinstance(meta, Mapping) or not isinstance(meta.get("name"), str):
        raise err("meta.name", "missing")
    targets = [_parse_target(i, t, raw.get("scenarios", {}), err, src) for i, t in enumerate(raw.get("targets", []))]
    if not targets:
        raise err("targets", "no [[targets]] entries")
    params, settings = _parse_calibration_table(raw.get("calibration", {}), err)
    return TargetSet(meta["name"], meta.get("description", ""), meta.get("model", "bmh50m"),
                     meta.get("environment", "jari"), tuple(targets), tuple(params), settings, src, scenarios)


_Err = Callable[[str, str], InputError]


def _read_targets_file(s: str) -> tuple[dict[str, Any], str]:
    """The TOML table of the targets file ``s`` (built-in name or path) and its source label."""
    try:
        if s in BUILTIN_TARGETS:
            raw = tomllib.loads(resources.files("bmh.data").joinpath(BUILTIN_TARGETS[s]).read_text(encoding="utf-8"))
            src = f"bmh:{BUILTIN_TARGETS[s]}"
        else:
            file = Path(s)
            if not file.is_file():
                raise InputError(f"targets {s!r}: neither a built-in name ({sorted(BUILTIN_TARGETS)}) nor a file")
            raw = tomllib.loads(file.read_text(encoding="utf-8-sig"))  # UTF-8 whatever the locale
            src = str(file)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"targets {s!r}: not valid TOML ({exc})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"targets {s!r}: not UTF-8 text (byte {exc.start}); expected a UTF-8 TOML file") from None
    return raw, src


def _parse_scenarios(table: Mapping[str, Any], err: _Err) -> dict[str, Scenario]:
    """``[scenarios.NAME]``: the other runs a target may be scored on."""
    scenarios: dict[str, Scenario] = {}
    for name, sc in table.items():
        keys = {"description", "pulse_scale", "model", "environment", "neck_of_case"}
        if not isinstance(sc, Mapping) or "description" not in sc or not set(sc) <= keys:
            raise err(f"scenarios.{name}", f"expected a table with description and some of {sorted(keys - {'description'})}"
                                           + (f"; unknown key(s) {sorted(set(sc) - keys)}" if isinstance(sc, Mapping) else ""))
        ps = sc.get("pulse_scale", 1.0)
        if isinstance(ps, bool) or not isinstance(ps, (int, float)) or not ps > 0:
            raise err(f"scenarios.{name}.pulse_scale", f"{ps!r}, expected a positive number")
        if ("model" in sc) != ("environment" in sc):
            raise err(f"scenarios.{name}", "expected both model and environment (another case) or neither (the case itself)")
        for k in ("model", "environment"):
            if k in sc and (not isinstance(sc[k], str) or not sc[k].strip()):
                raise err(f"scenarios.{name}.{k}", f"{sc[k]!r}, expected a built-in name or a file path")
        nk = sc.get("neck_of_case", False)
        if not isinstance(nk, bool) or (nk and "model" not in sc):
            raise err(f"scenarios.{name}.neck_of_case", f"{nk!r}, expected true or false (true only with a model)")
        scenarios[name] = Scenario(name, str(sc["description"]), float(ps), sc.get("model"), sc.get("environment"), nk)
    return scenarios


def _parse_target(i: int, t: Any, scenarios: Mapping[str, Any], err: _Err, src: str) -> Target:
    """``[[targets]]`` entry ``i``: its keys for its kind, source class, numbers, scenario, quantity and unit."""
    p = f"targets[{i}]"
    if not isinstance(t, Mapping):
        raise err(p, f"{t!r}, expected a table")
    if isinstance(t.get("name"), str) and t["name"].strip():
        p = f"targets[{i}] ({t['name']!r})"
    kind = _target_keys(t, p, err)

    def num(k: str) -> float:
        v = t[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise err(f"{p}.{k}", f"{v!r}, expected a finite number")
        return float(v)

    weight = num("weight") if "weight" in t else 1.0
    scen = t.get("scenario", "")
    if scen and scen not in scenarios:
        raise err(f"{p}.scenario", f"{scen!r}, expected one of [scenarios] {sorted(scenarios)}")
    if weight < 0:
        raise err(f"{p}.weight", f"{weight!r}, expected >= 0")
    check_quantity_and_unit(t["quantity"], t["unit"], p, src)
    if kind == "value":
        val, tol = num("value"), num("tolerance")
        if not tol > 0:
            raise err(f"{p}.tolerance", f"{tol!r}, expected > 0")
        return Target(t["name"], t["quantity"], kind, val, tol, None, None, t["unit"], t["source"], weight, scen)
    lo, hi = num("lower"), num("upper")
    if not lo < hi:
        raise err(f"{p}", f"[{lo}, {hi}], expected lower < upper")
    tol = num("tolerance") if "tolerance" in t else 0.1 * (hi - lo)
    if not tol > 0:
        raise err(f"{p}.tolerance", f"{tol!r}, expected > 0")
    flo = num("fit_lower") if "fit_lower" in t else lo
    fhi = num("fit_upper") if "fit_upper" in t else hi
    if not lo <= flo < fhi <= hi:
        raise err(f"{p}", f"fit range [{flo:g}, {fhi:g}], expected lower <= fit_lower < fit_upper <= upper "
                          f"([{lo:g}, {hi:g}])")
    return Target(t["name"], t["quantity"], kind, None, tol, lo, hi, t["unit"], t["source"], weight, scen, flo, fhi)


def _target_keys(t: Mapping[str, Any], p: str, err: _Err) -> str:
    """The kind of target ``t`` (value or range), after checking its keys, name and source."""
    kind = t.get("kind", "value")
    if kind not in ("value", "range"):
        raise err(f"{p}.kind", f"{kind!r}, expected 'value' or 'range'")
    allowed = {"name", "quantity", "kind", "unit", "source", "weight", "scenario"} | ({"value", "tolerance"} if kind == "value" else {"lower", "upper", "tolerance", "fit_lower", "fit_upper"})
    for k in t:
        if k not in allowed:
            raise err(f"{p}.{k}", f"unknown key for kind {kind!r}, expected one of {sorted(allowed)}")
    for k in allowed - {"kind", "weight", "scenario"} - ({"tolerance", "fit_lower", "fit_upper"} if kind == "range" else set()):
        if k not in t:
            raise err(f"{p}.{k}", "missing")
    for k in ("name", "source"):
        if not isinstance(t[k], str) or not t[k].strip():
            raise err(f"{p}.{k}", f"{t[k]!r}, expected a non-empty string")
    cls, _, detail = t["source"].partition(":")
    if cls.strip().lower() not in TARGET_SOURCE_CLASSES or not detail.strip():
        raise err(f"{p}.source", f"{t['source']!r}, expected 'SEED: ...', 'SRC: ...', 'DERIVED: ...' or "
                                 "'estimate: <reasoning>' (where the target number comes from)")
    return str(kind)


def _parse_calibration_table(cal: Mapping[str, Any], err: _Err) -> tuple[list[tuple[str, ...]], dict[str, Any]]:
    """``[calibration]``: the parameter paths (each a path or a list of tied paths) and the settings."""
    params: list[tuple[str, ...]] = []
    for i, entry in enumerate(cal.get("parameters", [])):
        if isinstance(entry, str):
            params.append((entry,))
        elif isinstance(entry, Sequence) and entry and all(isinstance(x, str) for x in entry):
            params.append(tuple(entry))
        else:
            raise err(f"calibration.parameters[{i}]", f"{entry!r}, expected a path or a list of paths")
    settings = {k: v for k, v in cal.items() if k != "parameters"}
    for k in settings:
        if k not in ("seed", "max_evaluations", "popsize", "sigma0", "refine"):
            raise err(f"calibration.{k}", "unknown key, expected seed, max_evaluations, popsize, sigma0, refine, parameters")
    return params, settings


MISSING_PENALTY = 100.0


def score(summary: Mapping[str, Any], targets: TargetSet,
          scenario_summaries: Mapping[str, Mapping[str, Any]] | None = None) -> tuple[float, list[dict[str, Any]]]:
    """Objective (sum of squared normalised errors) and one row per target.

    ``scenario_summaries`` holds the summaries of the targets' scenarios (e.g. the 35 km/h
    run); a scenario target without its summary counts as missing.

    value targets: ((model - value) / tolerance)^2, pass if |error| <= tolerance;
    range targets: 0 inside, ((distance outside) / tolerance)^2 outside (tolerance
    defaults to 0.1 x the range width); with ``fit_lower``/``fit_upper`` the cost is taken
    against that sub-range, the pass still against [lower, upper];
    a quantity the run does not produce (e.g. the pelvis never leaves the seat back)
    costs MISSING_PENALTY and fails. Each cost is multiplied by the target's weight
    (weight 0: the target is reported and judged, but not fitted).
    """
    total = 0.0
    rows = []
    for t in targets.targets:
        src = summary if not t.scenario else (scenario_summaries or {}).get(t.scenario, {})
        v = lookup(src, t.quantity)
        row: dict[str, Any] = {"name": t.name, "quantity": t.quantity, "kind": t.kind, "unit": t.unit,
                               "source": t.source, "model": v, "scenario": t.scenario}
        if t.tolerance is None:  # load_targets gives every target one (a range 0.1 x its width)
            raise InputError(f"target {t.name!r}: no tolerance (expected a number > 0)")
        if t.kind == "value":
            if t.value is None:
                raise InputError(f"target {t.name!r}: kind 'value' without a value")
            row.update(target=t.value, tolerance=t.tolerance)
            if v is None:
                cost, ok, err = MISSING_PENALTY, False, None
            else:
                err = v - t.value
                cost, ok = (err / t.tolerance) ** 2, abs(err) <= t.tolerance
            row["error"] = err
        else:
            if t.lower is None or t.upper is None:
                raise InputError(f"target {t.name!r}: kind 'range' needs lower and upper, got {t.lower!r}, {t.upper!r}")
            row.update(lower=t.lower, upper=t.upper, tolerance=t.tolerance)
            if v is None:
                cost, ok = MISSING_PENALTY, False
            else:
                out = max(t.lower - v, 0.0, v - t.upper)
                flo = t.lower if t.fit_lower is None else t.fit_lower
                fhi = t.upper if t.fit_upper is None else t.fit_upper
                short = max(flo - v, 0.0, v - fhi)
                cost, ok = (short / t.tolerance) ** 2, out == 0.0
        row["cost"] = t.weight * cost
        row["weight"] = t.weight
        row["pass"] = bool(ok)
        total += t.weight * cost
        rows.append(row)
    return total, rows
