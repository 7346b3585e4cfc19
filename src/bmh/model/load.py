"""Load and validate occupant-model and environment TOML files (the entry points).

Every numeric parameter is written ``{ value = ..., unit = "...", source = "..." }``. The
loader checks each key against a schema (unknown or missing keys, wrong unit for the
dimension, out-of-range values, wrong order of ranges, unknown references), converts to SI
once, and returns frozen specs. Every problem raises :class:`ModelDefinitionError` naming
the key path, the value and what was expected.

Overrides (``--set KEY=VALUE`` on the CLI) are applied to the raw TOML before validation,
so an override is validated exactly like a value in the file.

The work is split over :mod:`bmh.model.quantities` (parameter entries, units, the error
form), :mod:`bmh.model.model_file` (occupant files), :mod:`bmh.model.environment_file`
(environment files) and :mod:`bmh.model.overrides` (``--set``); their public names are
re-exported here.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from bmh.errors import ModelDefinitionError
from bmh.model.environment_file import (
    INTEGRATORS,
    check_sim_settings,
    parse_environment,
)
from bmh.model.model_file import parse_model
from bmh.model.overrides import apply_overrides
from bmh.model.quantities import (
    BODY_SCHEMA,
    JOINT_LAW_SCHEMA,
    LAW_SCHEMA,
    SOURCE_CLASSES,
    _err,
)
from bmh.model.spec import EnvironmentSpec, ModelSpec

__all__ = [
    "BODY_SCHEMA", "BUILTIN_ENVIRONMENTS", "BUILTIN_MODELS", "INTEGRATORS", "JOINT_LAW_SCHEMA",
    "LAW_SCHEMA", "SOURCE_CLASSES", "apply_overrides", "check_case", "check_sim_settings",
    "default_model", "load_case", "load_environment", "load_model", "parse_environment", "parse_model",
]

BUILTIN_MODELS = {"bmh50m": "models/bmh50m.toml", "bmh50m_first_estimate": "models/bmh50m_first_estimate.toml",
                  "bmh50m_physio_first_estimate": "models/bmh50m_physio_first_estimate.toml",
                  "bmh50m_paper": "models/bmh50m_paper.toml", "bmh50m_active": "models/bmh50m_active.toml",
                  "bmh50m_active_physio_first_estimate": "models/bmh50m_active_physio_first_estimate.toml",
                  "head_neck": "models/head_neck.toml",
                  "bmh05f": "models/bmh05f.toml", "bmh50f": "models/bmh50f.toml", "bmh95m": "models/bmh95m.toml",
                  # bmh50m with the progressive limb laws of issue 20 (tools/derive_models.py)
                  "bmh50m_soft_limbs": "models/bmh50m_soft_limbs.toml"}
BUILTIN_ENVIRONMENTS = {"jari": "environments/jari_rigid_seat.toml",
                        "jari_first_estimate": "environments/jari_rigid_seat_first_estimate.toml",
                        "generic_seat": "environments/generic_seat.toml",
                        "generic_seat_belted": "environments/generic_seat_belted.toml",
                        "seat_current_production": "environments/seat_current_production.toml",
                        "frontiers2021_hr10": "environments/frontiers2021_hr10.toml",
                        "frontiers2021_hr15": "environments/frontiers2021_hr15.toml",
                        "generic_seat_curves": "environments/generic_seat_curves.toml",
                        "generic_seat_active_hr": "environments/generic_seat_active_hr.toml",
                        "head_neck": "environments/head_neck_stemper2004.toml",
                        # the seat-back strength classes (docs/seats.md): generic_seat's geometry
                        # and foams on a recliner of each sourced strength
                        "seat_yielding_1970s": "environments/seat_yielding_1970s.toml",
                        "seat_stiff_benchmark": "environments/seat_stiff_benchmark.toml",
                        "seat_high_retention_1997": "environments/seat_high_retention_1997.toml",
                        "seat_all_belts_to_seat": "environments/seat_all_belts_to_seat.toml"}

#: the seat-back strength classes, weakest first (docs/seats.md)
SEAT_CLASSES = ("seat_yielding_1970s", "seat_stiff_benchmark", "seat_high_retention_1997",
                "seat_all_belts_to_seat")


# --------------------------------------------------------------------------- model
def _read_toml(path: Path | None, builtin: str | None) -> tuple[dict[str, Any], str]:
    try:
        if builtin is not None:
            text = resources.files("bmh.data").joinpath(builtin).read_text(encoding="utf-8")
            return tomllib.loads(text), f"bmh:{builtin}"
        assert path is not None
        # UTF-8 whatever the locale (TOML is UTF-8); a BOM is tolerated
        return tomllib.loads(Path(path).read_text(encoding="utf-8-sig")), str(path)
    except FileNotFoundError:
        raise ModelDefinitionError(f"{path}: file not found") from None
    except UnicodeDecodeError as exc:
        raise ModelDefinitionError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.object[exc.start:exc.start + 1]!r}); "
                                   "expected a UTF-8 TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelDefinitionError(f"{path or builtin}: not valid TOML ({exc})") from None


def _resolve(name_or_path: str | Path, builtins: Mapping[str, str]) -> tuple[Path | None, str | None]:
    s = str(name_or_path)
    if s in builtins:
        return None, builtins[s]
    p = Path(s)
    if p.suffix == ".toml" or p.exists():
        return p, None
    raise ModelDefinitionError(
        f"{s!r}: neither a built-in name ({sorted(builtins)}) nor a TOML file"
    )


def default_model(environment: str | Path) -> str:
    """The occupant model an environment is built for (``[meta] model``; bmh50m if none)."""
    path, builtin = _resolve(environment, BUILTIN_ENVIRONMENTS)
    raw, _ = _read_toml(path, builtin)
    m = raw.get("meta", {}).get("model", "bmh50m") if isinstance(raw.get("meta"), Mapping) else "bmh50m"
    return str(m)


def load_model(
    name_or_path: str | Path = "bmh50m", *, overrides: Mapping[str, Any] | None = None
) -> ModelSpec:
    """Load an occupant model (built-in name or TOML path) into a :class:`ModelSpec`."""
    path, builtin = _resolve(name_or_path, BUILTIN_MODELS)
    raw, src = _read_toml(path, builtin)
    if overrides:
        raw, rest = apply_overrides(raw, overrides, what="model")
        if rest:
            k = next(iter(rest))
            raise _err(k, "no such parameter in the model file")
    return parse_model(raw, src)


# --------------------------------------------------------------------------- environment
def load_environment(
    name_or_path: str | Path = "jari",
    *,
    overrides: Mapping[str, Any] | None = None,
    pulse: tuple[Any, Any] | str | Path | None = None,
) -> EnvironmentSpec:
    """Load an environment (seat, pulse, posture, simulation settings).

    ``pulse`` replaces the environment's pulse: a CSV path or a ``(time_s, accel_m_s2)`` pair.
    """
    path, builtin = _resolve(name_or_path, BUILTIN_ENVIRONMENTS)
    raw, src = _read_toml(path, builtin)
    if overrides:
        raw, rest = apply_overrides(raw, overrides, what="environment")
        if rest:
            k = next(iter(rest))
            raise _err(k, "no such parameter in the environment file")
    return parse_environment(raw, src, pulse=pulse)


# --------------------------------------------------------------------------- case
def load_case(
    model: str | Path = "bmh50m",
    environment: str | Path = "jari",
    *,
    overrides: Mapping[str, Any] | None = None,
    pulse: Any = None,
) -> tuple[ModelSpec, EnvironmentSpec]:
    """Load an occupant model and an environment, splitting ``overrides`` between them.

    A path is looked up in the model file first, then in the environment file; a path in
    neither is an error.
    """
    overrides = dict(overrides or {})
    mpath, mbuiltin = _resolve(model, BUILTIN_MODELS)
    mraw, msrc = _read_toml(mpath, mbuiltin)
    epath, ebuiltin = _resolve(environment, BUILTIN_ENVIRONMENTS)
    eraw, esrc = _read_toml(epath, ebuiltin)
    mraw, rest = apply_overrides(mraw, overrides, what="model")
    eraw, rest = apply_overrides(eraw, rest, what="environment")
    if rest:
        k = next(iter(rest))
        raise _err(k, "no such parameter in the model or environment file (--set KEY=VALUE)")
    mspec = parse_model(mraw, msrc)
    espec = parse_environment(eraw, esrc, pulse=pulse)
    check_case(mspec, espec)
    return mspec, espec


#: shortest straight part of a belt's webbing path [m] (estimate: a part shorter than this has no
#: meaningful direction; real anchorages are tens of centimetres from the body)
BELT_MIN_PART_M = 0.01


def check_case(model: ModelSpec, env: EnvironmentSpec) -> None:
    """Cross-checks between occupant and environment (names that must exist)."""
    snames = {s.name for s in model.surfaces}
    for i, (s, _pl) in enumerate(env.pairs):
        if s not in snames:
            raise _err(f"contacts.pairs[{i}]", f"surface {s!r}, expected one of the model's {sorted(snames)}")
    if env.head_restraint is not None:
        cnames = {c.name for c in model.contours}
        for s in env.head_restraint.surfaces:
            if s not in snames and s not in cnames:
                raise _err("head_restraint.surfaces", f"{s!r}, expected one of the model's contact contours "
                           f"{sorted(cnames)} or surfaces")
    jnames = {j.name for j in model.joints}
    for j, _ in env.posture:
        if j not in jnames:
            raise _err(f"posture.{j}", f"unknown joint, expected one of {sorted(jnames)}")
    for j in env.relaxed_joints:
        if j not in jnames:
            raise _err("meta.relaxed_joints", f"{j!r}, unknown joint, expected one of {sorted(jnames)}")
    roles = {pt.role for pt in model.points}
    for seg in env.belt:
        for key, role in (("landmark", seg.landmark), ("over", seg.landmark2)):
            if role is not None and role not in roles:
                raise _err(f"belt.segments.{seg.name}.{key}",
                           f"{role!r}: occupant model {model.name!r} has no point with this role, expected a "
                           f"[points.NAME] with role = {role!r} (where the belt lies on the occupant)")
        # each straight part of the webbing path, in the reference posture (seat bodies at their
        # design position): a part of (nearly) zero length has no direction to pull in
        path = [("anchor", seg.anchor), (seg.landmark, model.landmark(seg.landmark).at)]
        if seg.landmark2 is not None:
            path.append((seg.landmark2, model.landmark(seg.landmark2).at))
        if seg.buckle is not None:
            path.append(("buckle", seg.buckle))
        for (na, a), (nb, b) in itertools.pairwise(path):
            gap = math.hypot(b[0] - a[0], b[1] - a[1])
            if gap < BELT_MIN_PART_M:
                raise _err(f"belt.segments.{seg.name}",
                           f"the webbing from {na} to {nb} is {gap * 1e3:.3g} mm long in the reference posture, "
                           f"expected at least {BELT_MIN_PART_M * 1e3:g} mm (an anchor on the occupant's landmark: "
                           "a unit or sign slip in its position?)")
