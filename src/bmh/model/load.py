"""Load and validate occupant-model and environment TOML files.

Every numeric parameter is written ``{ value = ..., unit = "...", source = "..." }``. The
loader checks each key against a schema (unknown or missing keys, wrong unit for the
dimension, out-of-range values, wrong order of ranges, unknown references), converts to SI
once, and returns frozen specs. Every problem raises :class:`ModelDefinitionError` naming
the key path, the value and what was expected.

Overrides (``--set KEY=VALUE`` on the CLI) are applied to the raw TOML before validation,
so an override is validated exactly like a value in the file.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from bmh.env import pulse as pulse_mod
from bmh.errors import ModelDefinitionError
from bmh.laws import (
    CONTACT_LAWS,
    DEFAULT_CONTACT_LAW,
    DEFAULT_JOINT_LAW,
    HINGE_LAWS,
    JOINT_LAWS,
)
from bmh.model.spec import (
    DEFAULT_LANDMARK_ROLE,
    LANDMARK_ROLES,
    PART_ROLES,
    REQUIRED_LANDMARK_ROLES,
    BodySpec,
    ContactLawSpec,
    ContourSpec,
    EnvBodySpec,
    EnvironmentSpec,
    HeadRestraintSpec,
    JointSpec,
    ModelSpec,
    Parameter,
    PlaneSpec,
    PointSpec,
    PulseSpec,
    SurfaceSpec,
)
from bmh.units import SI_UNIT, UNITS

BUILTIN_MODELS = {"bmh50m": "models/bmh50m.toml", "bmh50m_first_estimate": "models/bmh50m_first_estimate.toml",
                  "bmh50m_physio_first_estimate": "models/bmh50m_physio_first_estimate.toml",
                  "head_neck": "models/head_neck.toml",
                  "bmh05f": "models/bmh05f.toml", "bmh50f": "models/bmh50f.toml", "bmh95m": "models/bmh95m.toml"}
BUILTIN_ENVIRONMENTS = {"jari": "environments/jari_rigid_seat.toml",
                        "jari_first_estimate": "environments/jari_rigid_seat_first_estimate.toml",
                        "generic_seat": "environments/generic_seat.toml",
                        "head_neck": "environments/head_neck_stemper2004.toml"}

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
    """Validate one ``{value, unit, source}`` entry; return its SI value."""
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
    factor = UNITS[dim][unit]

    def num(x: Any, where: str) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise _err(where, f"{x!r}, expected a finite number")
        return float(x)

    if shape == "scalar":
        v = num(value, f"{p}.value")
        si: Any = v * factor
        if check == ">0" and not v > 0:
            raise _err(f"{p}.value", f"{v!r} {unit}, expected > 0")
        if check == ">=0" and not v >= 0:
            raise _err(f"{p}.value", f"{v!r} {unit}, expected >= 0")
        if check == "ratio" and not 0 < v <= 1:
            hint = " (above 1 puts the unloading curve above the loading curve)" if key == "unloading_ratio" else ""
            raise _err(f"{p}.value", f"{v!r}, expected 0 < value <= 1{hint}")
    else:
        if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
            raise _err(f"{p}.value", f"{value!r}, expected a pair [a, b]")
        a, b = num(value[0], f"{p}.value[0]"), num(value[1], f"{p}.value[1]")
        if check == "range" and not (a < b and a <= 0 <= b):
            raise _err(
                f"{p}.value",
                f"[{a!r}, {b!r}] {unit}, expected [lower, upper] with lower <= 0 <= upper "
                "and lower < upper (lower = flexion side)",
            )
        si = (a * factor, b * factor)
    bounds = None
    if "bounds" in q or "bounds_source" in q:
        if "bounds" not in q or "bounds_source" not in q:
            raise _err(p, "bounds and bounds_source go together (physiological bounds need a source or reasoning)")
        bd = q["bounds"]
        if shape != "scalar":
            raise _err(f"{p}.bounds", "bounds are only supported for scalar parameters")
        if not isinstance(bd, Sequence) or isinstance(bd, str) or len(bd) != 2:
            raise _err(f"{p}.bounds", f"{bd!r}, expected [lower, upper]")
        lo, hi = num(bd[0], f"{p}.bounds[0]"), num(bd[1], f"{p}.bounds[1]")
        if not lo < hi:
            raise _err(f"{p}.bounds", f"[{lo!r}, {hi!r}], expected lower < upper")
        if not lo <= float(value) <= hi:
            raise _err(f"{p}.value", f"{value!r} {unit}, outside its bounds [{lo!r}, {hi!r}]")
        bs = q["bounds_source"]
        if not isinstance(bs, str) or not bs.strip():
            raise _err(f"{p}.bounds_source", f"{bs!r}, expected a non-empty reason or source")
        bounds = (lo, hi)
    params.append(Parameter(p, value, unit, source, bounds, q.get("bounds_source", "")))
    return si


def _law_name(d: Mapping[str, Any], path: str, registry: Mapping[str, Any], default: str) -> str:
    """The ``law = "..."`` entry of a table (default when absent), checked against the
    law registry of bmh.laws."""
    name = d.get("law", default)
    if not isinstance(name, str) or name not in registry:
        raise _err(f"{path}.law", f"{name!r}, expected one of the laws {sorted(registry)}")
    return name


def _xz_to_xh(v: tuple[float, float]) -> tuple[float, float]:
    """File coordinates (x forward, z down) -> internal (x forward, h up)."""
    return (v[0], -v[1])


# --------------------------------------------------------------------------- overrides
def apply_overrides(
    raw: dict[str, Any], overrides: Mapping[str, Any], *, what: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Apply ``{path: value}`` overrides to a raw TOML dict.

    A path names a parameter (``joints.t3.stiffness``: its ``value`` is replaced, in the
    file's unit, and its source becomes ``user: --set``) or a plain entry
    (``simulation.integrator``). Returns (new raw dict, overrides not found in it).
    """
    out = copy.deepcopy(raw)
    rest: dict[str, Any] = {}
    for path, value in overrides.items():
        if type(value).__module__ == "numpy":  # np.float64(600.0) -> 600.0: plain values in messages and files
            value = value.tolist()
        keys = path.split(".")
        node: Any = out
        ok = True
        for k in keys[:-1]:
            if isinstance(node, Mapping) and k in node:
                node = node[k]
            else:
                ok = False
                break
        if not ok or not isinstance(node, dict) or keys[-1] not in node:
            rest[path] = value
            continue
        target = node[keys[-1]]
        if isinstance(target, dict) and "value" in target:
            target["value"] = value
            target["source"] = f"user: --set {path}={value!r} (was {target.get('source', '')})"
        elif isinstance(target, dict):
            raise _err(path, f"is a table in the {what} file; name a parameter inside it")
        else:
            node[keys[-1]] = value
            if keys[-1] in ("value", "unit") and "value" in node and isinstance(node.get("source"), str):
                # --set joints.t3.stiffness.unit=...: the provenance follows the change
                node["source"] = f"user: --set {path}={value!r} (was {node['source']})"
    return out, rest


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


def parse_model(raw: Mapping[str, Any], src: str = "<dict>") -> ModelSpec:
    params: list[Parameter] = []
    allowed_top = {"meta", "bodies", "neck_defaults", "joints", "points", "contact_surfaces", "contact_laws",
                   "contact_contours"}
    for k in raw:
        if k not in allowed_top:
            raise _err(k, f"unknown table, expected one of {sorted(allowed_top)}")
    for k in ("meta", "bodies", "joints", "points", "contact_surfaces", "contact_laws"):
        _table(raw, k, "")
    meta = raw["meta"]
    _check_keys(meta, "meta", {"name", "description", "root"}, {"name", "root"})
    name = _str(meta, "name", "meta")
    root = _str(meta, "root", "meta")

    # bodies
    bodies: dict[str, BodySpec] = {}
    for bname, b in raw["bodies"].items():
        p = f"bodies.{bname}"
        if not isinstance(b, Mapping):
            raise _err(p, f"{b!r}, expected a table")
        sides = b.get("sides", 1)
        if sides not in (1, 2) or isinstance(sides, bool):
            raise _err(f"{p}.sides", f"{sides!r}, expected 1 or 2")
        if "parts" in b:
            _check_keys(b, p, {"sides", "parts"}, {"parts"})
            parts = b["parts"]
            if not isinstance(parts, Mapping) or not parts:
                raise _err(f"{p}.parts", f"{parts!r}, expected a table of parts")
            items = [(f"{p}.parts.{k}", v) for k, v in parts.items()]
        else:
            items = [(p, b)]
        m_tot, mx, mh, i_tot = 0.0, 0.0, 0.0, 0.0
        pieces = []
        for pp, part in items:
            if not isinstance(part, Mapping):
                raise _err(pp, f"{part!r}, expected a table")
            _check_keys(part, pp, set(BODY_SCHEMA) | ({"sides"} if pp == p else set()), set(BODY_SCHEMA))
            m = _quantity(part, "mass", pp, BODY_SCHEMA["mass"], params)
            cg = _xz_to_xh(_quantity(part, "cg", pp, BODY_SCHEMA["cg"], params))
            inertia = _quantity(part, "inertia", pp, BODY_SCHEMA["inertia"], params)
            pieces.append((m, cg, inertia))
            m_tot += m
            mx += m * cg[0]
            mh += m * cg[1]
        cgx, cgh = mx / m_tot, mh / m_tot
        for m, cg, inertia in pieces:  # parallel-axis combination of fixed parts
            i_tot += inertia + m * ((cg[0] - cgx) ** 2 + (cg[1] - cgh) ** 2)
        bodies[bname] = BodySpec(bname, sides * m_tot, (cgx, cgh), sides * i_tot, sides)
    if root not in bodies:
        raise _err("meta.root", f"{root!r}, expected one of the bodies {sorted(bodies)}")

    # joints
    neck_defaults = raw.get("neck_defaults", {})
    if not isinstance(neck_defaults, Mapping):
        raise _err("neck_defaults", "expected a table")
    for k in neck_defaults:
        if k not in JOINT_LAW_SCHEMA:
            raise _err(f"neck_defaults.{k}", f"unknown key, expected one of {sorted(JOINT_LAW_SCHEMA)}")
        _quantity(neck_defaults, k, "neck_defaults", JOINT_LAW_SCHEMA[k], params)
    joints_by_child: dict[str, JointSpec] = {}
    for jname, j in raw["joints"].items():
        p = f"joints.{jname}"
        if not isinstance(j, Mapping):
            raise _err(p, f"{j!r}, expected a table")
        neck = j.get("neck", False)
        if not isinstance(neck, bool):
            raise _err(f"{p}.neck", f"{neck!r}, expected true or false")
        lawname = _law_name(j, p, JOINT_LAWS, DEFAULT_JOINT_LAW)
        schema = JOINT_LAWS[lawname].schema
        allowed = {"parent", "child", "centre", "neck", "law"} | set(schema)
        required = {"parent", "child", "centre"} | (set() if neck else set(schema))
        _check_keys(j, p, allowed, required)
        parent, child = _str(j, "parent", p), _str(j, "child", p)
        for role, bn in (("parent", parent), ("child", child)):
            if bn not in bodies:
                raise _err(f"{p}.{role}", f"{bn!r}, expected one of the bodies {sorted(bodies)}")
        if child == root:
            raise _err(f"{p}.child", f"{child!r} is the root body, which has no parent joint")
        if child in joints_by_child:
            raise _err(
                f"{p}.child",
                f"{child!r} already has a parent joint ({joints_by_child[child].name!r})",
            )
        centre = _xz_to_xh(_quantity(j, "centre", p, ("length", "vec2", "any"), params))
        law: dict[str, Any] = {}
        for key, sch in schema.items():
            if key in j:
                law[key] = _quantity(j, key, p, sch, params)
            elif neck and key in neck_defaults:
                law[key] = _quantity(neck_defaults, key, "neck_defaults", sch, [])
            else:
                raise _err(f"{p}.{key}", "missing (and no neck_defaults entry)")
        times = tuple(law[f"damping_t{i}"] for i in range(1, 5))
        if any(times[i] > times[i + 1] for i in range(3)):
            raise _err(
                f"{p}.damping_t1..t4",
                f"{[round(t * 1e3, 6) for t in times]} ms, expected t1 <= t2 <= t3 <= t4",
            )
        joints_by_child[child] = JointSpec(
            jname, parent, child, centre, law["stiffness"], law["rom"],
            law["end_stiffness"], law["end_hardening"],
            (law["damping_a"], law["damping_b"], law["damping_c"]), times, neck, lawname,
        )

    # topology: every non-root body has exactly one parent joint, the tree is connected
    missing = sorted(set(bodies) - set(joints_by_child) - {root})
    if missing:
        raise _err(f"bodies.{missing[0]}", "has no parent joint (no joint names it as child)")
    # depth-first pre-order (children in file order): parents precede children, and the
    # DOF order equals that of an MJCF file written in the same order
    children: dict[str, list[str]] = {}
    joint_order = list(raw["joints"])
    for c, jj in sorted(joints_by_child.items(), key=lambda kv: joint_order.index(kv[1].name)):
        children.setdefault(jj.parent, []).append(c)
    order: list[str] = []
    stack = [root]
    while stack:
        b = stack.pop()
        if b in order:
            break
        order.append(b)
        stack.extend(reversed(children.get(b, [])))
    if len(order) != len(bodies):
        bad = sorted(set(bodies) - set(order))[0]
        raise _err(f"joints.{joints_by_child[bad].name}", "forms a loop; the joints must form a tree")

    # points
    points = []
    for pname, pt in raw["points"].items():
        p = f"points.{pname}"
        if not isinstance(pt, Mapping):
            raise _err(p, f"{pt!r}, expected a table")
        _check_keys(pt, p, {"body", "at", "role"}, {"body", "at"})
        body = _str(pt, "body", p)
        if body not in bodies:
            raise _err(f"{p}.body", f"{body!r}, expected one of the bodies {sorted(bodies)}")
        role = pt.get("role", DEFAULT_LANDMARK_ROLE.get(pname, ""))
        if "role" in pt and role not in LANDMARK_ROLES:
            raise _err(f"{p}.role", f"{role!r}, expected one of the landmark roles {list(LANDMARK_ROLES)}")
        if role and role in {q.role for q in points}:
            other = next(q.name for q in points if q.role == role)
            raise _err(f"{p}.role", f"{role!r} is already the role of points.{other}; a landmark role names one point")
        points.append(PointSpec(pname, body, _xz_to_xh(_quantity(pt, "at", p, ("length", "vec2", "any"), params)), role))
    roles = {pt.role for pt in points}
    for required in REQUIRED_LANDMARK_ROLES:
        if required not in roles:
            guess = {v: k for k, v in DEFAULT_LANDMARK_ROLE.items()}.get(required, required)
            raise _err(f"points.{guess}", f"missing (a point with the landmark role {required!r} is needed for the responses)")

    # contact laws and surfaces
    laws = []
    for lname, law in raw["contact_laws"].items():
        p = f"contact_laws.{lname}"
        if not isinstance(law, Mapping):
            raise _err(p, f"{law!r}, expected a table")
        kind = _law_name(law, p, CONTACT_LAWS, DEFAULT_CONTACT_LAW)
        schema = CONTACT_LAWS[kind].schema
        _check_keys(law, p, set(schema) | {"law"}, set(schema))
        vals = {k: _quantity(law, k, p, s, params) for k, s in schema.items()}
        laws.append(ContactLawSpec(lname, **vals, law=kind))
    law_names = {law.name for law in laws}
    surfaces = []
    for sname, s in raw["contact_surfaces"].items():
        p = f"contact_surfaces.{sname}"
        if not isinstance(s, Mapping):
            raise _err(p, f"{s!r}, expected a table")
        _check_keys(s, p, {"body", "top", "bottom", "breadth", "law"}, {"body", "top", "bottom", "breadth", "law"})
        body = _str(s, "body", p)
        if body not in bodies:
            raise _err(f"{p}.body", f"{body!r}, expected one of the bodies {sorted(bodies)}")
        lname = _str(s, "law", p)
        if lname not in law_names:
            raise _err(f"{p}.law", f"{lname!r}, expected one of the contact_laws {sorted(law_names)}")
        top = _xz_to_xh(_quantity(s, "top", p, ("length", "vec2", "any"), params))
        bottom = _xz_to_xh(_quantity(s, "bottom", p, ("length", "vec2", "any"), params))
        if math.hypot(top[0] - bottom[0], top[1] - bottom[1]) < 1e-4:
            raise _err(f"{p}.bottom", "coincides with top, expected a surface of non-zero length")
        breadth = _quantity(s, "breadth", p, ("length", "scalar", ">0"), params)
        surfaces.append(SurfaceSpec(sname, body, top, bottom, breadth, lname))

    contours = []
    for cname, cdef in raw.get("contact_contours", {}).items():
        p = f"contact_contours.{cname}"
        if not isinstance(cdef, Mapping):
            raise _err(p, f"{cdef!r}, expected a table")
        keys = {"body", "centre", "radius", "arc", "segments", "breadth", "law", "role"}
        _check_keys(cdef, p, keys, keys - {"role"})
        body = _str(cdef, "body", p)
        if body not in bodies:
            raise _err(f"{p}.body", f"{body!r}, expected one of the bodies {sorted(bodies)}")
        lname = _str(cdef, "law", p)
        if lname not in law_names:
            raise _err(f"{p}.law", f"{lname!r}, expected one of the contact_laws {sorted(law_names)}")
        centre = _xz_to_xh(_quantity(cdef, "centre", p, ("length", "vec2", "any"), params))
        radius = _quantity(cdef, "radius", p, ("length", "scalar", ">0"), params)
        arc = _quantity(cdef, "arc", p, ("angle", "vec2", "any"), params)
        if not arc[0] < arc[1] <= arc[0] + 2 * math.pi:
            raise _err(f"{p}.arc.value", f"{list(cdef['arc']['value'])}, expected [from, to] with from < to <= from + 360 deg")
        nseg = cdef["segments"]
        if isinstance(nseg, bool) or not isinstance(nseg, int) or not 1 <= nseg <= 64:
            raise _err(f"{p}.segments", f"{nseg!r}, expected a whole number 1..64")
        breadth = _quantity(cdef, "breadth", p, ("length", "scalar", ">0"), params)
        role = cdef.get("role", "")
        if role not in ("", "head_back"):
            raise _err(f"{p}.role", f"{role!r}, expected 'head_back'")
        contours.append(ContourSpec(cname, body, centre, radius, arc, nseg, breadth, lname, role))
        # the contact chords: edge "top" = the end at the larger arc angle... in arc order
        angles = [arc[0] + (arc[1] - arc[0]) * i / nseg for i in range(nseg + 1)]
        pts = [(centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a)) for a in angles]
        for i in range(nseg):
            sname = f"{cname}_{i + 1}"
            if sname in {x.name for x in surfaces}:
                raise _err(p, f"its chord surface {sname!r} clashes with contact_surfaces.{sname}")
            # edges ordered so that the outward normal of the chord is (B - A) rotated -90 deg
            surfaces.append(SurfaceSpec(sname, body, pts[i + 1], pts[i], breadth, lname))

    body_tuple = tuple(bodies[b] for b in order)
    joint_tuple = tuple(joints_by_child[b] for b in order[1:])
    return ModelSpec(name, root, body_tuple, joint_tuple, tuple(points), tuple(surfaces), tuple(laws), tuple(params), src,
                     tuple(contours))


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


def parse_environment(
    raw: Mapping[str, Any], src: str = "<dict>", *, pulse: Any = None
) -> EnvironmentSpec:
    params: list[Parameter] = []
    allowed_top = {"meta", "seat", "contacts", "posture", "pulse", "frames", "simulation", "head_restraint"}
    for k in raw:
        if k not in allowed_top:
            raise _err(k, f"unknown table, expected one of {sorted(allowed_top)} (an environment feature "
                          "bmh does not support is refused, not ignored)")
    for k in ("meta", "seat", "contacts", "pulse", "simulation"):
        _table(raw, k, "")
    meta = raw["meta"]
    _check_keys(meta, "meta", {"name", "description", "root_fixed", "model"}, {"name"})
    name = _str(meta, "name", "meta")
    root_fixed = meta.get("root_fixed", False)
    if not isinstance(root_fixed, bool):
        raise _err("meta.root_fixed", f"{root_fixed!r}, expected true or false")
    seat = raw["seat"]
    _check_keys(seat, "seat", {"planes", "surfaces", "bodies", "foams"}, set())
    if not root_fixed and not seat.get("planes") and not seat.get("surfaces"):
        raise _err("seat", "no planes or surfaces, expected [seat.planes.NAME] or [seat.surfaces.NAME]")

    # foam laws of the seat (same law registry as the occupant's contact laws)
    foams = []
    for fname, fl in seat.get("foams", {}).items():
        p = f"seat.foams.{fname}"
        if not isinstance(fl, Mapping):
            raise _err(p, f"{fl!r}, expected a table")
        kind = _law_name(fl, p, CONTACT_LAWS, DEFAULT_CONTACT_LAW)
        schema = CONTACT_LAWS[kind].schema
        _check_keys(fl, p, set(schema) | {"law"}, set(schema))
        vals = {k: _quantity(fl, k, p, sc, params) for k, sc in schema.items()}
        foams.append(ContactLawSpec(fname, **vals, law=kind))
    foam_names = {f.name for f in foams}

    # environment bodies on hinges fixed to the sled
    bodies = []
    for bname, bd in seat.get("bodies", {}).items():
        p = f"seat.bodies.{bname}"
        if not isinstance(bd, Mapping):
            raise _err(p, f"{bd!r}, expected a table")
        lawname = bd.get("law")
        if lawname not in HINGE_LAWS:
            raise _err(f"{p}.law", f"{lawname!r}, expected one of the hinge laws {sorted(HINGE_LAWS)}")
        schema = HINGE_LAWS[lawname].schema
        base = {"role", "hinge", "mass", "cg", "inertia", "law", "top"}
        _check_keys(bd, p, base | set(schema), (base - {"top"}) | set(schema))
        role = _role(bd, p, PART_ROLES)
        hinge = _xz_to_xh(_quantity(bd, "hinge", p, ("length", "vec2", "any"), params))
        mass = _quantity(bd, "mass", p, ("mass", "scalar", ">0"), params)
        cg = _xz_to_xh(_quantity(bd, "cg", p, ("length", "vec2", "any"), params))
        inertia = _quantity(bd, "inertia", p, ("inertia", "scalar", ">0"), params)
        top = _xz_to_xh(_quantity(bd, "top", p, ("length", "vec2", "any"), params)) if "top" in bd else None
        lp = {k: _quantity(bd, k, p, sc, params) for k, sc in schema.items()}
        if lawname == "recliner" and not lp["post_yield_stiffness"] < lp["stiffness"]:
            raise _err(f"{p}.post_yield_stiffness",
                       f"{bd['post_yield_stiffness']['value']!r} {bd['post_yield_stiffness']['unit']}, "
                       "expected less than the elastic stiffness (a yielding back softens)")
        bodies.append(EnvBodySpec(bname, role, hinge, mass, cg, inertia, lawname, tuple(lp.items()), top))
    body_names = {b.name for b in bodies}

    planes = []
    for pname, pl in seat.get("planes", {}).items():
        p = f"seat.planes.{pname}"
        if not isinstance(pl, Mapping):
            raise _err(p, f"{pl!r}, expected a table")
        _check_keys(pl, p, {"point", "normal_angle", "extent", "role"}, {"point", "normal_angle"})
        pt = _xz_to_xh(_quantity(pl, "point", p, ("length", "vec2", "any"), params))
        ang = _quantity(pl, "normal_angle", p, ("angle", "scalar", "any"), params)
        ext = None
        if "extent" in pl:
            ext = _quantity(pl, "extent", p, ("length", "vec2", "any"), params)
            if not ext[0] < ext[1]:
                raise _err(f"{p}.extent.value", f"{list(pl['extent']['value'])}, expected [lower, upper] with lower < upper")
        role = _role(pl, p, PART_ROLES, default=pname if pname in PART_ROLES else "")
        planes.append(PlaneSpec(pname, pt, ang, ext, role))
    for sname, sf in seat.get("surfaces", {}).items():
        p = f"seat.surfaces.{sname}"
        if not isinstance(sf, Mapping):
            raise _err(p, f"{sf!r}, expected a table")
        _check_keys(sf, p, {"point", "normal_angle", "extent", "role", "body", "foam"},
                    {"point", "normal_angle", "extent", "role", "body"})
        if sname in {x.name for x in planes}:
            raise _err(p, "has the name of a seat plane; names must be unique")
        role = _role(sf, p, PART_ROLES)
        body = _str(sf, "body", p)
        if body != "sled" and body not in body_names:
            raise _err(f"{p}.body", f"{body!r}, expected 'sled' or one of the seat bodies {sorted(body_names)}")
        pt = _xz_to_xh(_quantity(sf, "point", p, ("length", "vec2", "any"), params))
        ang = _quantity(sf, "normal_angle", p, ("angle", "scalar", "any"), params)
        ext = _quantity(sf, "extent", p, ("length", "vec2", "any"), params)
        if not ext[0] < ext[1]:
            raise _err(f"{p}.extent.value", f"{list(sf['extent']['value'])}, expected [lower, upper] with lower < upper")
        foam = sf.get("foam")
        if foam is not None and foam not in foam_names:
            raise _err(f"{p}.foam", f"{foam!r}, expected one of the seat foams {sorted(foam_names)}")
        planes.append(PlaneSpec(sname, pt, ang, ext, role, None if body == "sled" else body, True, foam))

    hr = None
    if "head_restraint" in raw:
        hr = _parse_head_restraint(raw["head_restraint"], params, body_names, foam_names)
    plane_names = {pl.name for pl in planes} | ({hr.name} if hr else set())
    contacts = raw["contacts"]
    _check_keys(contacts, "contacts", {"pairs"}, {"pairs"})
    pairs = []
    for i, pair in enumerate(contacts["pairs"]):
        if not (isinstance(pair, Sequence) and not isinstance(pair, str) and len(pair) == 2
                and all(isinstance(x, str) for x in pair)):
            raise _err(f"contacts.pairs[{i}]", f"{pair!r}, expected [surface, plane]")
        if pair[1] not in plane_names:
            raise _err(f"contacts.pairs[{i}]", f"plane {pair[1]!r}, expected one of {sorted(plane_names)}")
        if hr is not None and pair[1] == hr.name:
            raise _err(f"contacts.pairs[{i}]", f"{pair!r}: the head restraint's pairs are set by head_restraint.surfaces")
        pairs.append((pair[0], pair[1]))
    posture = []
    for jname, q in raw.get("posture", {}).items():
        posture.append((jname, _quantity(raw["posture"], jname, "posture", ("angle", "scalar", "any"), params)))
    frames = []
    for fname in raw.get("frames", {}):
        if fname not in ("t1_accelerometer", "t1_anatomical", "head"):
            raise _err(f"frames.{fname}", "unknown frame, expected t1_accelerometer, t1_anatomical or head")
        frames.append((fname, _quantity(raw["frames"], fname, "frames", ("angle", "scalar", "any"), params)))
    sim = raw["simulation"]
    _check_keys(sim, "simulation", {"duration", "dt", "output_interval", "integrator"}, {"duration", "dt", "output_interval", "integrator"})
    duration = _quantity(sim, "duration", "simulation", ("time", "scalar", ">0"), params)
    dt = _quantity(sim, "dt", "simulation", ("time", "scalar", ">0"), params)
    out_dt = _quantity(sim, "output_interval", "simulation", ("time", "scalar", ">0"), params)
    integrator = sim["integrator"]
    check_sim_settings(duration, dt, out_dt, integrator)

    pulse_spec = _parse_pulse(raw["pulse"], params, pulse, src)
    return EnvironmentSpec(
        name, tuple(planes), tuple(pairs), tuple(posture), pulse_spec, tuple(frames),
        duration, dt, out_dt, integrator, tuple(params), src, tuple(bodies), tuple(foams), hr,
        root_fixed,
    )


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


def _parse_head_restraint(h: Any, params: list[Parameter], body_names: set[str],
                          foam_names: set[str]) -> HeadRestraintSpec | None:
    p = "head_restraint"
    if not isinstance(h, Mapping):
        raise _err(p, f"{h!r}, expected a table")
    keys = {"enabled", "role", "body", "backset", "height", "normal_angle", "pad_height", "thickness",
            "round_radius", "max_reach", "foam", "surfaces"}
    _check_keys(h, p, keys, keys - {"enabled", "foam", "role"})
    enabled = h.get("enabled", True)
    if not isinstance(enabled, bool):
        raise _err(f"{p}.enabled", f"{enabled!r}, expected true or false")
    _role(h, p, ("head_restraint",), default="head_restraint")
    body = _str(h, "body", p)
    if body != "sled" and body not in body_names:
        raise _err(f"{p}.body", f"{body!r}, expected 'sled' or one of the seat bodies {sorted(body_names)}")
    backset = _quantity(h, "backset", p, ("length", "scalar", "any"), params)
    if not backset > 0:
        raise _err(f"{p}.backset.value", f"{h['backset']['value']!r} {h['backset']['unit']}, expected > 0 "
                   "(horizontal distance from the back of the head rearward to the head restraint; "
                   "0 or less puts the head restraint into the head)")
    height = _quantity(h, "height", p, ("length", "scalar", "any"), params)
    ang = _quantity(h, "normal_angle", p, ("angle", "scalar", "any"), params)
    pad = _quantity(h, "pad_height", p, ("length", "scalar", ">0"), params)
    thick = _quantity(h, "thickness", p, ("length", "scalar", ">0"), params)
    rr = _quantity(h, "round_radius", p, ("length", "scalar", ">=0"), params)
    if not 2 * rr < pad:
        raise _err(f"{p}.round_radius.value", f"{h['round_radius']['value']!r}, expected less than half the pad_height")
    if not rr <= thick:
        raise _err(f"{p}.round_radius.value", f"{h['round_radius']['value']!r}, expected at most the thickness")
    reach = _quantity(h, "max_reach", p, ("length", "scalar", ">=0"), params)
    foam = h.get("foam")
    if foam is not None and foam not in foam_names:
        raise _err(f"{p}.foam", f"{foam!r}, expected one of the seat foams {sorted(foam_names)}")
    surfs = h["surfaces"]
    if not (isinstance(surfs, Sequence) and not isinstance(surfs, str) and surfs and all(isinstance(x, str) for x in surfs)):
        raise _err(f"{p}.surfaces", f"{surfs!r}, expected a list of occupant surface or contour names")
    if not enabled:
        return None
    return HeadRestraintSpec("head_restraint", None if body == "sled" else body, backset, height, ang, pad,
                             thick, rr, reach, foam, tuple(surfs))


INTEGRATORS = ("euler", "rk4")


def check_sim_settings(duration: float, dt: float, out_dt: float, integrator: Any) -> None:
    """Validate simulation settings (also used for CLI overrides)."""
    if integrator not in INTEGRATORS:
        raise _err("simulation.integrator", f"{integrator!r}, expected one of {list(INTEGRATORS)}")
    if not 1e-7 <= dt <= 2e-3:
        raise _err("simulation.dt", f"{dt * 1e3:.6g} ms, expected 0.0001 ms <= dt <= 2 ms")
    ratio = out_dt / dt
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise _err(
            "simulation.output_interval",
            f"{out_dt * 1e3:.6g} ms, expected a whole multiple of dt = {dt * 1e3:.6g} ms",
        )
    if not duration >= 10 * dt:
        raise _err("simulation.duration", f"{duration * 1e3:.6g} ms, expected at least 10 steps of dt")


def _pulse_file(name: Any, src: str) -> Path:
    """A pulse CSV named in an environment file: relative to that file (a built-in's to
    the bmh.data folder it lives in)."""
    f = Path(str(name))
    if f.is_absolute():
        return f
    if src.startswith("bmh:"):
        return Path(str(resources.files("bmh.data").joinpath(src[4:]))).parent / f
    return Path(src).parent / f if src and not src.startswith("<") else f


def default_model(environment: str | Path) -> str:
    """The occupant model an environment is built for (``[meta] model``; bmh50m if none)."""
    path, builtin = _resolve(environment, BUILTIN_ENVIRONMENTS)
    raw, _ = _read_toml(path, builtin)
    m = raw.get("meta", {}).get("model", "bmh50m") if isinstance(raw.get("meta"), Mapping) else "bmh50m"
    return str(m)


def _parse_pulse(p: Mapping[str, Any], params: list[Parameter], override: Any, src: str = "") -> PulseSpec:
    if override is not None:
        if isinstance(override, (str, Path)):
            t, a = pulse_mod.read_pulse_csv(override)
            name = f"csv:{Path(override).name}"
        else:
            t, a = (list(map(float, override[0])), list(map(float, override[1])))
            import numpy as np

            t, a = np.asarray(t), np.asarray(a)
            pulse_mod.check_pulse(t, a)
            name = "array"
        return PulseSpec(name, tuple(map(float, t)), tuple(map(float, a)), "user pulse")
    shape = p.get("shape")
    if shape == "power_triangle":
        keys = {"shape", "delta_v", "peak", "mean", "peak_time_fraction", "start"}
        _check_keys(p, "pulse", keys, keys)
        dv = _quantity(p, "delta_v", "pulse", ("velocity", "scalar", ">0"), params)
        peak = _quantity(p, "peak", "pulse", ("acceleration", "scalar", ">0"), params)
        mean = _quantity(p, "mean", "pulse", ("acceleration", "scalar", ">0"), params)
        frac = _quantity(p, "peak_time_fraction", "pulse", ("1", "scalar", "ratio"), params)
        start = _quantity(p, "start", "pulse", ("time", "scalar", ">=0"), params)
        try:
            t, a = pulse_mod.power_triangle(dv, peak, mean, frac, start_s=start)
        except Exception as exc:  # InputError -> model definition error with the path
            raise _err("pulse", str(exc)) from None
        return PulseSpec("power_triangle", tuple(t.tolist()), tuple(a.tolist()), "built-in power_triangle")
    if shape == "csv":
        _check_keys(p, "pulse", {"shape", "file"}, {"shape", "file"})
        f = _pulse_file(p["file"], src)
        t, a = pulse_mod.read_pulse_csv(f)
        return PulseSpec(f"csv:{f}", tuple(t.tolist()), tuple(a.tolist()), "csv")
    raise _err("pulse.shape", f"{shape!r}, expected 'power_triangle' or 'csv'")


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
