"""Occupant-model files: bodies, joints and their laws, landmarks, contact surfaces, contours
and contact laws -> :class:`bmh.model.spec.ModelSpec`."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from bmh.laws import (
    DEFAULT_JOINT_LAW,
    DEFAULT_MUSCLE_LAW,
    JOINT_LAWS,
    MUSCLE_LAWS,
    MUSCLE_SENSES,
    law_columns,
)
from bmh.model.quantities import (
    BODY_SCHEMA,
    JOINT_LAW_SCHEMA,
    _check_keys,
    _contact_law,
    _err,
    _law_name,
    _quantity,
    _str,
    _table,
    _xz_to_xh,
)
from bmh.model.spec import (
    BODY_ROLES,
    DEFAULT_BODY_ROLE,
    DEFAULT_LANDMARK_ROLE,
    LANDMARK_ROLES,
    OCCUPANT_PLANE_PREFIX,
    REQUIRED_LANDMARK_ROLES,
    BodySpec,
    ContourSpec,
    JointSpec,
    ModelSpec,
    MuscleGroupSpec,
    Parameter,
    PlaneSpec,
    PointSpec,
    SurfaceSpec,
)


def parse_model(raw: Mapping[str, Any], src: str = "<dict>") -> ModelSpec:
    """An occupant-model document (parsed TOML) -> a validated :class:`ModelSpec` (SI); the
    first problem raises :class:`ModelDefinitionError` naming the key path. Steps: the
    top-level tables and [meta], bodies, joints and their laws, the tree's order, landmark
    points, contact laws and surfaces, contact contours (their chords become surfaces)."""
    params: list[Parameter] = []
    allowed_top = {"meta", "bodies", "neck_defaults", "joints", "points", "contact_surfaces", "contact_laws",
                   "contact_contours", "muscles", "contact_planes"}
    for k in raw:
        if k not in allowed_top:
            raise _err(k, f"unknown table, expected one of {sorted(allowed_top)}")
    for k in ("meta", "bodies", "joints", "points", "contact_surfaces", "contact_laws"):
        _table(raw, k, "")
    meta = raw["meta"]
    _check_keys(meta, "meta", {"name", "description", "root"}, {"name", "root"})
    name = _str(meta, "name", "meta")
    root = _str(meta, "root", "meta")
    bodies = _parse_bodies(raw, params)
    if root not in bodies:
        raise _err("meta.root", f"{root!r}, expected one of the bodies {sorted(bodies)}")
    joints_by_child = _parse_joints(raw, bodies, root, params)
    order = _tree_order(raw, bodies, joints_by_child, root)
    points = _parse_points(raw, bodies, params)
    laws, surfaces = _parse_surfaces(raw, bodies, params, src)
    contours = _parse_contours(raw, bodies, {law.name for law in laws}, surfaces, params)
    planes = _parse_planes(raw, bodies, params)
    body_tuple = tuple(bodies[b] for b in order)
    joint_tuple = tuple(joints_by_child[b] for b in order[1:])
    muscles = _parse_muscles(raw, bodies, joints_by_child, params)
    return ModelSpec(name, root, body_tuple, joint_tuple, tuple(points), tuple(surfaces), tuple(laws), tuple(params), src,
                     tuple(contours), tuple(muscles), tuple(planes))


def _parse_planes(raw: Mapping[str, Any], bodies: Mapping[str, BodySpec], params: list[Parameter]) -> list[PlaneSpec]:
    """[contact_planes]: bounded rigid faces on the occupant's own bodies (point and extent in
    the model's reference coordinates, outward normal angle from +x, + = toward up), which an
    environment pairs with an occupant surface as ``occupant.NAME``."""
    planes = []
    for pname, pl in raw.get("contact_planes", {}).items():
        p = f"contact_planes.{pname}"
        if not isinstance(pl, Mapping):
            raise _err(p, f"{pl!r}, expected a table")
        _check_keys(pl, p, {"body", "point", "normal_angle", "extent"}, {"body", "point", "normal_angle", "extent"})
        body = _str(pl, "body", p)
        if body not in bodies:
            raise _err(f"{p}.body", f"{body!r}, expected one of the bodies {sorted(bodies)}")
        pt = _xz_to_xh(_quantity(pl, "point", p, ("length", "vec2", "any"), params))
        ang = _quantity(pl, "normal_angle", p, ("angle", "scalar", "any"), params)
        if not -math.pi < ang <= math.pi:
            raise _err(f"{p}.normal_angle.value", f"{pl['normal_angle'].get('value')!r}, expected an angle in "
                       "(-180, 180] deg (from +x: 0 = facing forward, 90 = facing up)")
        ext = _quantity(pl, "extent", p, ("length", "vec2", "any"), params)
        if not ext[0] < ext[1]:
            raise _err(f"{p}.extent.value", f"{list(pl['extent']['value'])}, expected [lower, upper] with lower < upper")
        planes.append(PlaneSpec(f"{OCCUPANT_PLANE_PREFIX}{pname}", pt, ang, ext, "", body, True, None))
    return planes


def _parse_bodies(raw: Mapping[str, Any], params: list[Parameter]) -> dict[str, BodySpec]:
    """[bodies]: mass, CG and inertia (of one part, or fixed parts combined), sides, role."""
    bodies: dict[str, BodySpec] = {}
    for bname, b in raw["bodies"].items():
        p = f"bodies.{bname}"
        if not isinstance(b, Mapping):
            raise _err(p, f"{b!r}, expected a table")
        sides = b.get("sides", 1)
        if sides not in (1, 2) or isinstance(sides, bool):
            raise _err(f"{p}.sides", f"{sides!r}, expected 1 or 2")
        role = b.get("role", DEFAULT_BODY_ROLE.get(bname, ""))
        if not isinstance(role, str) or role not in ("", *BODY_ROLES):
            raise _err(f"{p}.role", f"{role!r}, expected one of {list(BODY_ROLES)}")
        if role and any(o.role == role for o in bodies.values()):
            other = next(o.name for o in bodies.values() if o.role == role)
            raise _err(f"{p}.role", f"{role!r}, already the role of body {other!r} (one body per role)")
        b = {k: v for k, v in b.items() if k != "role"}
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
        bodies[bname] = BodySpec(bname, sides * m_tot, (cgx, cgh), sides * i_tot, sides, role)
    return bodies


def _parse_joints(raw: Mapping[str, Any], bodies: Mapping[str, BodySpec], root: str,
                  params: list[Parameter]) -> dict[str, JointSpec]:
    """[joints] (with [neck_defaults]): each body's parent joint and its law, by child."""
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
        damping = (law["damping_a"], law["damping_b"], law["damping_c"])
        own = law_columns(lawname)
        if own and "stiffness" in law:  # a built-in law with own columns (progressive_limit)
            joints_by_child[child] = JointSpec(jname, parent, child, centre, law["stiffness"], law["rom"], 0.0, 0.0,
                                               damping, times, neck, lawname, tuple((k, float(law[k])) for k in own))
            continue
        if own:  # a registered law: its own parameters; no end stop unless it has a rom
            rom = law.get("rom", (-math.inf, math.inf))
            joints_by_child[child] = JointSpec(jname, parent, child, centre, 0.0, rom, 0.0, 0.0, damping, times,
                                               neck, lawname, tuple((k, float(law[k])) for k in own))
            continue
        joints_by_child[child] = JointSpec(
            jname, parent, child, centre, law["stiffness"], law["rom"],
            law["end_stiffness"], law["end_hardening"], damping, times, neck, lawname,
        )

    return joints_by_child


def _tree_order(raw: Mapping[str, Any], bodies: Mapping[str, BodySpec], joints_by_child: Mapping[str, JointSpec],
                root: str) -> list[str]:
    """Every non-root body has exactly one parent joint and the tree is connected; the
    bodies in depth-first pre-order (children in file order)."""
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

    return order


def _parse_points(raw: Mapping[str, Any], bodies: Mapping[str, BodySpec], params: list[Parameter]) -> list[PointSpec]:
    """[points]: landmarks with their roles (the responses' roles must all be there)."""
    points: list[PointSpec] = []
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
    for needed in REQUIRED_LANDMARK_ROLES:
        if needed not in roles:
            guess = {v: k for k, v in DEFAULT_LANDMARK_ROLE.items()}.get(needed, needed)
            raise _err(f"points.{guess}", f"missing (a point with the landmark role {needed!r} is needed for the responses)")

    return points


def _parse_surfaces(raw: Mapping[str, Any], bodies: Mapping[str, BodySpec],
                    params: list[Parameter], src: str = "") -> tuple[list[Any], list[SurfaceSpec]]:
    """[contact_laws] and [contact_surfaces]."""
    laws = []
    for lname, law in raw["contact_laws"].items():
        laws.append(_contact_law(lname, law, f"contact_laws.{lname}", params, src))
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

    return laws, surfaces


def _parse_contours(raw: Mapping[str, Any], bodies: Mapping[str, BodySpec], law_names: set[str],
                    surfaces: list[SurfaceSpec], params: list[Parameter]) -> list[ContourSpec]:
    """[contact_contours]: arcs of chords; each chord is appended to ``surfaces``."""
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

    return contours




def _parse_muscles(raw: Mapping[str, Any], bodies: Mapping[str, BodySpec], joints_by_child: Mapping[str, JointSpec],
                   params: list[Parameter]) -> list[MuscleGroupSpec]:
    """[muscles.<group>]: active muscle groups (bmh.laws "active muscles"): ``upper`` and
    ``lower`` bodies (lower an ancestor of upper: the joints between them carry the group's
    moment), ``sense`` ("relative" or "space"), ``law`` (bmh.laws.MUSCLE_LAWS) and the law's
    parameters."""
    table = raw.get("muscles", {})
    if not isinstance(table, Mapping):
        raise _err("muscles", f"{table!r}, expected a table of muscle groups")
    groups = []
    for gname, g in table.items():
        p = f"muscles.{gname}"
        if not isinstance(g, Mapping):
            raise _err(p, f"{g!r}, expected a table")
        lawname = _law_name(g, p, MUSCLE_LAWS, DEFAULT_MUSCLE_LAW)
        schema = MUSCLE_LAWS[lawname].schema
        _check_keys(g, p, {"upper", "lower", "sense", "law"} | set(schema), {"upper", "lower"} | set(schema))
        upper, lower = _str(g, "upper", p), _str(g, "lower", p)
        for key, bn in (("upper", upper), ("lower", lower)):
            if bn not in bodies:
                raise _err(f"{p}.{key}", f"{bn!r}, expected one of the bodies {sorted(bodies)}")
        chain = []  # the joints from upper down to lower
        b = upper
        while b != lower and b in joints_by_child:
            chain.append(joints_by_child[b].name)
            b = joints_by_child[b].parent
        if b != lower or not chain:
            raise _err(f"{p}.lower", f"{lower!r} is not below {upper!r} in the tree; expected a body on the chain "
                                     f"from {upper!r} to the root, e.g. the body whose joints the muscles span")
        sense = g.get("sense", "relative")
        if sense not in MUSCLE_SENSES:
            raise _err(f"{p}.sense", f"{sense!r}, expected one of {list(MUSCLE_SENSES)}")
        vals = {key: _quantity(g, key, p, sch, params) for key, sch in schema.items()}
        if lawname == "reflex_feedback":
            if vals["eccentric_factor"] < 1.0:
                raise _err(f"{p}.eccentric_factor.value", f"{vals['eccentric_factor']!r}, expected >= 1 (lengthening "
                                                          "muscle resists at least its isometric force)")
            if vals["deactivation_time"] < vals["activation_time"]:
                raise _err(f"{p}.deactivation_time.value",
                           f"{vals['deactivation_time'] * 1e3:.4g} ms, expected at least activation_time "
                           f"({vals['activation_time'] * 1e3:.4g} ms): muscles relax more slowly than they activate")
        groups.append(MuscleGroupSpec(gname, upper, lower, sense, lawname, tuple((k, float(v)) for k, v in vals.items())))
    return groups
