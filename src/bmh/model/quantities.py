"""Parameter entries of the data files: ``{ value, unit, source }`` validated and converted
to SI, the key checks and the error form shared by the model and environment parsers."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from bmh.errors import ModelDefinitionError
from bmh.laws import (
    CONTACT_COMMON_SCHEMA,
    CONTACT_LAWS,
    DEFAULT_CONTACT_LAW,
    DEFAULT_JOINT_LAW,
    JOINT_LAWS,
)
from bmh.model.curves import CURVE_KINDS, SI_OF, data_file, read_curve
from bmh.model.spec import (
    ContactLawSpec,
    MeasuredCurve,
    Parameter,
)
from bmh.units import SI_UNIT, UNITS

SOURCE_CLASSES = ("seed", "src", "derived", "estimate", "calibrated", "user")

# schema entries: key -> (dimension, shape, check)
#   shape: "scalar" | "vec2"; check: ">0", ">=0", "ratio" (0 < x <= 1), "range" (lo<=0<=hi),
#   "any"
BODY_SCHEMA = {
    "mass": ("mass", "scalar", ">0"),
    "cg": ("length", "vec2", "any"),
    "inertia": ("inertia", "scalar", ">0"),
}
# the parameters of a law come from its registry entry (bmh.laws): a law is added there
JOINT_LAW_SCHEMA = JOINT_LAWS[DEFAULT_JOINT_LAW].schema
LAW_SCHEMA = CONTACT_LAWS[DEFAULT_CONTACT_LAW].schema


# --------------------------------------------------------------------------- helpers
def _err(path: str, msg: str) -> ModelDefinitionError:
    return ModelDefinitionError(f"{path}: {msg}")


def _table(d: Mapping[str, Any], key: str, path: str) -> Mapping[str, Any]:
    if key not in d:
        raise _err(f"{path}.{key}" if path else key, "missing, expected a table")
    v = d[key]
    if not isinstance(v, Mapping):
        raise _err(f"{path}.{key}" if path else key, f"{v!r}, expected a table")
    return v


def _check_keys(d: Mapping[str, Any], path: str, allowed: set[str], required: set[str]) -> None:
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise _err(f"{path}.{unknown[0]}", f"unknown key, expected one of {sorted(allowed)}")
    missing = sorted(required - set(d))
    if missing:
        raise _err(f"{path}.{missing[0]}", "missing")


def _str(d: Mapping[str, Any], key: str, path: str) -> str:
    p = f"{path}.{key}"
    if key not in d:
        raise _err(p, "missing, expected a name")
    v = d[key]
    if not isinstance(v, str) or not v:
        raise _err(p, f"{v!r}, expected a non-empty string")
    return v


def _quantity(
    d: Mapping[str, Any],
    key: str,
    path: str,
    spec: tuple[str, str, str],
    params: list[Parameter],
) -> Any:
    """Validate one ``{value, unit, source}`` entry; return its SI value.

    In order: the table and its keys, the unit (of the dimension ``spec[0]``), the source
    (:func:`_check_source`), the value (:func:`_si_value`: shape and check ``spec[1:]``)
    and the optional bounds (:func:`_bounds`); the entry is appended to ``params``."""
    dim, shape, check = spec
    p = f"{path}.{key}"
    if key not in d:
        raise _err(p, f"missing, expected {{ value, unit = {SI_UNIT[dim]!r}, source }}")
    q = d[key]
    if not isinstance(q, Mapping):
        raise _err(p, f"{q!r}, expected a table {{ value, unit, source }}")
    _check_keys(q, p, {"value", "unit", "source", "bounds", "bounds_source"}, {"value", "unit", "source"})
    unit, source, value = q["unit"], q["source"], q["value"]
    if not isinstance(unit, str) or unit not in UNITS[dim]:
        raise _err(
            f"{p}.unit", f"{unit!r}, expected a unit of {dim}: {sorted(u for u in UNITS[dim] if u)}"
        )
    _check_source(p, source)
    si = _si_value(p, key, value, unit, UNITS[dim][unit], shape, check)
    bounds = _bounds(p, q, shape, value, unit)
    params.append(Parameter(p, value, unit, source, bounds, q.get("bounds_source", "")))
    return si


def _check_source(p: str, source: Any) -> None:
    """A source string of one of :data:`SOURCE_CLASSES`, with its detail where the class needs one."""
    if not isinstance(source, str) or not source.strip():
        raise _err(f"{p}.source", f"{source!r}, expected a non-empty source string")
    cls = source.split(":", 1)[0].strip().lower()
    if cls not in SOURCE_CLASSES:
        raise _err(
            f"{p}.source",
            f"{source!r}, expected to start with one of "
            "'SEED:', 'SRC:', 'DERIVED:', 'estimate:', 'calibrated:', 'user:'",
        )
    detail = source.split(":", 1)[1].strip() if ":" in source else ""
    if cls in ("estimate", "src", "derived", "seed") and not detail:  # an estimate needs its reason
        raise _err(
            f"{p}.source",
            f"{source!r}, expected '{source.split(':', 1)[0].strip()}: <reasoning, table or reference>'",
        )


def _finite_num(x: Any, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise _err(where, f"{x!r}, expected a finite number")
    return float(x)


def _si_value(p: str, key: str, value: Any, unit: str, factor: float, shape: str, check: str) -> Any:
    """The value in SI: a scalar (checked ``>0``, ``>=0`` or ``ratio``) or a pair (``range``:
    lower <= 0 <= upper)."""
    if shape == "scalar":
        v = _finite_num(value, f"{p}.value")
        if check == ">0" and not v > 0:
            raise _err(f"{p}.value", f"{v!r} {unit}, expected > 0")
        if check == ">=0" and not v >= 0:
            raise _err(f"{p}.value", f"{v!r} {unit}, expected >= 0")
        if check == "ratio" and not 0 < v <= 1:
            hint = " (above 1 puts the unloading curve above the loading curve)" if key == "unloading_ratio" else ""
            raise _err(f"{p}.value", f"{v!r}, expected 0 < value <= 1{hint}")
        return v * factor
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise _err(f"{p}.value", f"{value!r}, expected a pair [a, b]")
    a, b = _finite_num(value[0], f"{p}.value[0]"), _finite_num(value[1], f"{p}.value[1]")
    if check == "range" and not (a < b and a <= 0 <= b):
        raise _err(
            f"{p}.value",
            f"[{a!r}, {b!r}] {unit}, expected [lower, upper] with lower <= 0 <= upper "
            "and lower < upper (lower = flexion side)",
        )
    return (a * factor, b * factor)


def _bounds(p: str, q: Mapping[str, Any], shape: str, value: Any, unit: str) -> tuple[float, float] | None:
    """The entry's ``bounds`` (with their ``bounds_source``), holding the value; None without."""
    if "bounds" not in q and "bounds_source" not in q:
        return None
    if "bounds" not in q or "bounds_source" not in q:
        raise _err(p, "bounds and bounds_source go together (physiological bounds need a source or reasoning)")
    bd = q["bounds"]
    if shape != "scalar":
        raise _err(f"{p}.bounds", "bounds are only supported for scalar parameters")
    if not isinstance(bd, Sequence) or isinstance(bd, str) or len(bd) != 2:
        raise _err(f"{p}.bounds", f"{bd!r}, expected [lower, upper]")
    lo, hi = _finite_num(bd[0], f"{p}.bounds[0]"), _finite_num(bd[1], f"{p}.bounds[1]")
    if not lo < hi:
        raise _err(f"{p}.bounds", f"[{lo!r}, {hi!r}], expected lower < upper")
    if not lo <= float(value) <= hi:
        raise _err(f"{p}.value", f"{value!r} {unit}, outside its bounds [{lo!r}, {hi!r}]")
    bs = q["bounds_source"]
    if not isinstance(bs, str) or not bs.strip():
        raise _err(f"{p}.bounds_source", f"{bs!r}, expected a non-empty reason or source")
    return (lo, hi)


def _law_name(d: Mapping[str, Any], path: str, registry: Mapping[str, Any], default: str) -> str:
    """The ``law = "..."`` entry of a table (default when absent), checked against the
    law registry of bmh.laws."""
    name = d.get("law", default)
    if not isinstance(name, str) or name not in registry:
        raise _err(f"{path}.law", f"{name!r}, expected one of the laws {sorted(registry)}")
    return name


def _contact_law(name: str, d: Any, path: str, params: list[Parameter], src: str = "") -> ContactLawSpec:
    """One contact (pressure) law table -- an occupant's ``[contact_laws.NAME]`` or a seat's
    ``[seat.foams.NAME]``: its ``law`` from the registry of bmh.laws and the parameters of
    that law's schema (a ``"curve"`` entry: a measured-curve CSV, :mod:`bmh.model.curves`,
    relative to the file ``src``)."""
    if not isinstance(d, Mapping):
        raise _err(path, f"{d!r}, expected a table")
    kind = _law_name(d, path, CONTACT_LAWS, DEFAULT_CONTACT_LAW)
    schema = CONTACT_LAWS[kind].schema
    _check_keys(d, path, set(schema) | {"law"}, set(schema))
    curve = None
    vals: dict[str, Any] = {}
    for k, sc in schema.items():
        if sc[1] == "curve":
            curve = _curve_entry(d, k, path, sc[0], params, src)
        else:
            vals[k] = _quantity(d, k, path, sc, params)
    if kind == DEFAULT_CONTACT_LAW:
        return ContactLawSpec(name, **vals, law=kind)
    common = {k: vals.pop(k) for k in CONTACT_COMMON_SCHEMA}
    return ContactLawSpec(name, **common, law=kind, params=tuple(vals.items()), curve=curve)


def _xz_to_xh(v: tuple[float, float]) -> tuple[float, float]:
    """File coordinates (x forward, z down) -> internal (x forward, h up)."""
    return (v[0], -v[1])



def _role(d: Mapping[str, Any], path: str, allowed: Sequence[str], default: str | None = None) -> str:
    """The ``role`` of an environment part, checked against the known roles."""
    if "role" not in d:
        if default is None:
            raise _err(f"{path}.role", f"missing, expected one of {list(allowed)}")
        return default
    role = d["role"]
    if role not in allowed:
        raise _err(f"{path}.role", f"{role!r}, expected one of {list(allowed)}")
    return role


def _curve_entry(d: Mapping[str, Any], key: str, path: str, kind: str, params: list[Parameter],
                 src: str) -> MeasuredCurve:
    """The ``key = { file = "...", source = "..." }`` entry of a law table: the curve file
    read and checked (:func:`bmh.model.curves.read_curve`)."""
    p = f"{path}.{key}"
    if key not in d:
        raise _err(p, "missing, expected { file = \"<curve>.csv\", source }")
    q = d[key]
    if not isinstance(q, Mapping):
        raise _err(p, f"{q!r}, expected a table {{ file, source }}")
    unknown = sorted(set(q) - {"file", "source"})
    if unknown:
        raise _err(f"{p}.{unknown[0]}", "unknown key, expected file and source")
    for k in ("file", "source"):
        if k not in q:
            raise _err(f"{p}.{k}", "missing")
    fname, source = q["file"], q["source"]
    if not isinstance(fname, str) or not fname.strip():
        raise _err(f"{p}.file", f"{fname!r}, expected the name of a CSV file")
    cls = source.split(":", 1)[0].strip().lower() if isinstance(source, str) else ""
    detail = source.split(":", 1)[1].strip() if isinstance(source, str) and ":" in source else ""
    if cls not in SOURCE_CLASSES or (cls in ("estimate", "src", "derived", "seed") and not detail):
        raise _err(f"{p}.source", f"{source!r}, expected 'SRC: <reference>', 'estimate: <reasoning>', "
                   "'DERIVED: ...', 'user: ...' (what the curve was measured on, or how it was estimated)")
    curve = read_curve(data_file(fname, src), kind, p, source)
    xname, xdim, yname, ydim = CURVE_KINDS[kind]
    params.append(Parameter(p, fname, f"{xname} [{SI_OF[xdim]}], {yname} [{SI_OF[ydim]}]", source, None, ""))
    return curve
