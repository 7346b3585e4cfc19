"""Environment files: seat planes, faces, bodies and foams, head restraint, contacts, posture,
pulse, frames and simulation settings -> :class:`bmh.model.spec.EnvironmentSpec`."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bmh.env import pulse as pulse_mod
from bmh.errors import BmhError, InputError, ModelDefinitionError
from bmh.laws import (
    HINGE_LAWS,
    N_RECLINER_PTS,
)
from bmh.model.quantities import (
    _check_keys,
    _contact_law,
    _curve_entry,
    _err,
    _quantity,
    _role,
    _str,
    _table,
    _xz_to_xh,
)
from bmh.model.spec import (
    BELT_LANDMARK_ROLES,
    OCCUPANT_PLANE_PREFIX,
    PART_ROLES,
    BeltSegmentSpec,
    EnvBodySpec,
    EnvironmentSpec,
    HeadRestraintSpec,
    Parameter,
    PlaneSpec,
    PulseSpec,
    SeatingSpec,
)


def parse_environment(
    raw: Mapping[str, Any], src: str = "<dict>", *, pulse: Any = None
) -> EnvironmentSpec:
    """Check an environment file's table and build its :class:`EnvironmentSpec`.

    One step per table, in file order (the parameters are listed in that order): the table
    names, ``[meta]``, ``[seat]`` (foams, hinged bodies, planes, surfaces),
    ``[head_restraint]``, ``[contacts]``, ``[posture]``, ``[frames]``, ``[simulation]``,
    ``[pulse]``, ``[seating]``."""
    params: list[Parameter] = []
    allowed_top = {"meta", "seat", "contacts", "posture", "pulse", "frames", "simulation", "head_restraint",
                   "seating", "belt"}
    for k in raw:
        if k not in allowed_top:
            raise _err(k, f"unknown table, expected one of {sorted(allowed_top)} (an environment feature "
                          "bmh does not support is refused, not ignored)")
    for k in ("meta", "seat", "contacts", "pulse", "simulation"):
        _table(raw, k, "")
    name, root_fixed, relaxed = _parse_env_meta(raw["meta"])
    seat = raw["seat"]
    _check_keys(seat, "seat", {"planes", "surfaces", "bodies", "foams"}, set())
    if not root_fixed and not seat.get("planes") and not seat.get("surfaces"):
        raise _err("seat", "no planes or surfaces, expected [seat.planes.NAME] or [seat.surfaces.NAME]")

    # foam laws of the seat (same law registry as the occupant's contact laws)
    foams = []
    for fname, fl in seat.get("foams", {}).items():
        foams.append(_contact_law(fname, fl, f"seat.foams.{fname}", params, src))
    foam_names = {f.name for f in foams}

    # environment bodies on hinges fixed to the sled
    bodies: list[EnvBodySpec] = []
    for bname, bd in seat.get("bodies", {}).items():
        bodies.append(_parse_env_body(bname, bd, bodies, params, src))
    body_names = {b.name for b in bodies}

    planes = [_parse_plane(pname, pl, params) for pname, pl in seat.get("planes", {}).items()]
    for sname, sf in seat.get("surfaces", {}).items():
        planes.append(_parse_surface(sname, sf, planes, body_names, foam_names, params))

    hr = None
    if "head_restraint" in raw:
        hr = _parse_head_restraint(raw["head_restraint"], params, body_names, foam_names)
    if hr is not None and hr.active is not None:  # the active head restraint's own body
        ah = hr.active
        par = next(b for b in bodies if b.name == ah.parent)
        # hinge and CG are placeholders: the pivot and the pad centre are known only when the
        # pad is placed for the seated occupant (bmh.core.assemble.place_head_restraint)
        bodies.append(EnvBodySpec(ah.body, "head_restraint", par.hinge, ah.mass, par.hinge, ah.inertia,
                                  "active_head_restraint", (), None, ah.parent))
    pairs = _parse_contact_pairs(raw["contacts"], {pl.name for pl in planes} | ({hr.name} if hr else set()), hr)
    posture = []
    for jname in raw.get("posture", {}):
        posture.append((jname, _quantity(raw["posture"], jname, "posture", ("angle", "scalar", "any"), params)))
    frames = []
    for fname in raw.get("frames", {}):
        if fname not in ("t1_accelerometer", "t1_anatomical", "head"):
            raise _err(f"frames.{fname}", "unknown frame, expected t1_accelerometer, t1_anatomical or head")
        frames.append((fname, _quantity(raw["frames"], fname, "frames", ("angle", "scalar", "any"), params)))
    duration, dt, out_dt, integrator = _parse_simulation(raw["simulation"], params)

    pulse_spec = _parse_pulse(raw["pulse"], params, pulse, src)
    seating = None
    if "seating" in raw:
        seating = _parse_seating(raw["seating"], params, planes, root_fixed)
    belt = _parse_belt(raw["belt"], params, body_names) if "belt" in raw else []
    return EnvironmentSpec(
        name, tuple(planes), tuple(pairs), tuple(posture), pulse_spec, tuple(frames),
        duration, dt, out_dt, integrator, tuple(params), src, tuple(bodies), tuple(foams), hr,
        root_fixed, tuple(relaxed), seating, tuple(belt),
    )


def _parse_belt(b: Any, params: list[Parameter], body_names: set[str]) -> list[BeltSegmentSpec]:
    """[belt]: the webbing's EA (force per unit strain) and damping, and its straight segments
    [belt.segments.<name>]: the occupant landmark role it runs to, the anchor (sled frame, or on
    a seat body at its design position), optionally the buckle it runs on to over the landmark,
    the strands in parallel, the webbing length that
    stretches, the slack and whether a retractor takes up slack."""
    if not isinstance(b, Mapping):
        raise _err("belt", f"{b!r}, expected a table")
    _check_keys(b, "belt", {"webbing_ea", "damping", "segments"}, {"webbing_ea", "damping", "segments"})
    ea = _quantity(b, "webbing_ea", "belt", ("force", "scalar", ">0"), params)
    c = _quantity(b, "damping", "belt", ("lin_damping", "scalar", ">=0"), params)
    segs = b["segments"]
    if not isinstance(segs, Mapping) or not segs:
        raise _err("belt.segments", f"{segs!r}, expected a table of segments [belt.segments.NAME]")
    out = []
    for name, sg in segs.items():
        p = f"belt.segments.{name}"
        if not isinstance(sg, Mapping):
            raise _err(p, f"{sg!r}, expected a table")
        keys = {"landmark", "over", "anchor", "anchor_body", "buckle", "buckle_body", "strands", "webbing_length",
                "slack", "retractor"}
        _check_keys(sg, p, keys, keys - {"anchor_body", "buckle", "buckle_body", "over"})
        lm = _str(sg, "landmark", p)
        if lm not in BELT_LANDMARK_ROLES:
            raise _err(f"{p}.landmark", f"{lm!r}, expected one of the occupant's belt landmark roles {list(BELT_LANDMARK_ROLES)}")
        lm2 = _str(sg, "over", p) if "over" in sg else None
        if lm2 is not None and (lm2 not in BELT_LANDMARK_ROLES or lm2 == lm):
            raise _err(f"{p}.over", f"{lm2!r}, expected another of the belt landmark roles {list(BELT_LANDMARK_ROLES)} "
                                    "(the second point the webbing runs over)")
        anchor = _xz_to_xh(_quantity(sg, "anchor", p, ("length", "vec2", "any"), params))
        ab = sg.get("anchor_body", "sled")
        if ab != "sled" and ab not in body_names:
            raise _err(f"{p}.anchor_body", f"{ab!r}, expected 'sled' or one of the seat bodies {sorted(body_names)}")
        buckle = _xz_to_xh(_quantity(sg, "buckle", p, ("length", "vec2", "any"), params)) if "buckle" in sg else None
        bb = sg.get("buckle_body", "sled")
        if "buckle_body" in sg and buckle is None:
            raise _err(f"{p}.buckle_body", "given without a buckle, expected a buckle = { value = [x, z], ... } too")
        if bb != "sled" and bb not in body_names:
            raise _err(f"{p}.buckle_body", f"{bb!r}, expected 'sled' or one of the seat bodies {sorted(body_names)}")
        strands = sg["strands"]
        if isinstance(strands, bool) or not isinstance(strands, int) or strands not in (1, 2):
            raise _err(f"{p}.strands", f"{strands!r}, expected 1 or 2 (webbing strands pulling in parallel)")
        length = _quantity(sg, "webbing_length", p, ("length", "scalar", ">0"), params)
        slack = _quantity(sg, "slack", p, ("length", "scalar", ">=0"), params)
        if slack > 0.2:
            raise _err(f"{p}.slack.value", f"{slack * 1e3:.4g} mm, expected at most 200 mm (a belt that loose "
                                           "restrains nothing: a unit slip, m for mm?)")
        retractor = sg["retractor"]
        if not isinstance(retractor, bool):
            raise _err(f"{p}.retractor", f"{retractor!r}, expected true or false")
        out.append(BeltSegmentSpec(name, lm, anchor, None if ab == "sled" else ab, strands * ea / length, c,
                                   slack, retractor, buckle, None if bb == "sled" else bb, lm2))
    return out


def _parse_env_meta(meta: Mapping[str, Any]) -> tuple[str, bool, list[str]]:
    """``[meta]``: (name, root_fixed, relaxed_joints)."""
    _check_keys(meta, "meta", {"name", "description", "root_fixed", "model", "relaxed_joints"}, {"name"})
    name = _str(meta, "name", "meta")
    root_fixed = meta.get("root_fixed", False)
    if not isinstance(root_fixed, bool):
        raise _err("meta.root_fixed", f"{root_fixed!r}, expected true or false")
    relaxed = meta.get("relaxed_joints", [])
    if (not isinstance(relaxed, list) or not all(isinstance(j, str) and j.strip() for j in relaxed)
            or len(set(relaxed)) != len(relaxed)):
        raise _err("meta.relaxed_joints", f"{relaxed!r}, expected a list of distinct joint names")
    if relaxed and root_fixed:
        raise _err("meta.relaxed_joints", f"{relaxed!r} with root_fixed = true; expected relaxed joints only "
                   "with a seat equilibrium (a fixed root solves none)")
    return name, root_fixed, relaxed


def _parse_env_body(bname: str, bd: Any, bodies: Sequence[EnvBodySpec], params: list[Parameter],
                    src: str) -> EnvBodySpec:
    """``[seat.bodies.NAME]``: a seat body on a hinge (to the sled or to a body defined before it)."""
    p = f"seat.bodies.{bname}"
    if not isinstance(bd, Mapping):
        raise _err(p, f"{bd!r}, expected a table")
    lawname = bd.get("law")
    if lawname == "active_head_restraint":
        raise _err(f"{p}.law", f"{lawname!r}: an active head restraint is given as [head_restraint.active], "
                   "expected a seat-back law (recliner, recliner_curve)")
    if not isinstance(lawname, str) or lawname not in HINGE_LAWS:
        raise _err(f"{p}.law", f"{lawname!r}, expected one of the hinge laws "
                   f"{sorted(k for k in HINGE_LAWS if k != 'active_head_restraint')}")
    schema = HINGE_LAWS[lawname].schema
    base = {"role", "hinge", "mass", "cg", "inertia", "law", "top", "parent"}
    _check_keys(bd, p, base | set(schema), (base - {"top", "parent"}) | set(schema))
    parent = bd.get("parent", "sled")
    if parent != "sled" and (not isinstance(parent, str) or parent not in {b.name for b in bodies}):
        raise _err(f"{p}.parent", f"{parent!r}, expected 'sled' or a seat body defined before it "
                   f"{sorted(b.name for b in bodies)}")
    role = _role(bd, p, PART_ROLES)
    hinge = _xz_to_xh(_quantity(bd, "hinge", p, ("length", "vec2", "any"), params))
    mass = _quantity(bd, "mass", p, ("mass", "scalar", ">0"), params)
    cg = _xz_to_xh(_quantity(bd, "cg", p, ("length", "vec2", "any"), params))
    inertia = _quantity(bd, "inertia", p, ("inertia", "scalar", ">0"), params)
    top = _xz_to_xh(_quantity(bd, "top", p, ("length", "vec2", "any"), params)) if "top" in bd else None
    lp = {k: _quantity(bd, k, p, sc, params) for k, sc in schema.items() if sc[1] != "curve"}
    curve = None
    for k, sc in schema.items():
        if sc[1] == "curve":
            curve = _curve_entry(bd, k, p, sc[0], params, src)
            if max(len(curve.loading[0]), len(curve.unloading[0])) > N_RECLINER_PTS:
                raise _err(f"{p}.{k}", f"{Path(curve.file).name}: {len(curve.loading[0])} loading and "
                           f"{len(curve.unloading[0])} unloading points, expected at most {N_RECLINER_PTS} per "
                           "branch (resample the curve: the compiled joint row holds that many)")
    if lawname == "recliner" and not lp["post_yield_stiffness"] < lp["stiffness"]:
        raise _err(f"{p}.post_yield_stiffness",
                   f"{bd['post_yield_stiffness']['value']!r} {bd['post_yield_stiffness']['unit']}, "
                   "expected less than the elastic stiffness (a yielding back softens)")
    return EnvBodySpec(bname, role, hinge, mass, cg, inertia, lawname, tuple(lp.items()), top,
                       None if parent == "sled" else parent, curve)


def _normal_angle(tbl: Mapping[str, Any], p: str, params: list[Parameter]) -> float:
    """A face's ``normal_angle`` [rad], refused outside (-180, 180] deg: beyond a half turn
    it names a direction an angle inside the range names too, so it is most likely a wrong
    unit or a slip (e.g. 400 deg for 40)."""
    ang = _quantity(tbl, "normal_angle", p, ("angle", "scalar", "any"), params)
    if not -math.pi < ang <= math.pi:
        q = tbl["normal_angle"]
        unit = q.get("unit") if isinstance(q, Mapping) else None
        hint = " -- is the unit deg?" if unit == "rad" else ""
        raise _err(f"{p}.normal_angle.value", f"{q.get('value') if isinstance(q, Mapping) else q!r} {unit}, expected "
                   f"an angle in (-180, 180] deg (from +x: 0 = facing forward, 90 = facing up){hint}")
    return ang


def _parse_plane(pname: str, pl: Any, params: list[Parameter]) -> PlaneSpec:
    """``[seat.planes.NAME]``: a rigid plane fixed to the sled (optionally bounded by ``extent``)."""
    p = f"seat.planes.{pname}"
    if not isinstance(pl, Mapping):
        raise _err(p, f"{pl!r}, expected a table")
    _check_keys(pl, p, {"point", "normal_angle", "extent", "role"}, {"point", "normal_angle"})
    pt = _xz_to_xh(_quantity(pl, "point", p, ("length", "vec2", "any"), params))
    ang = _normal_angle(pl, p, params)
    ext = None
    if "extent" in pl:
        ext = _quantity(pl, "extent", p, ("length", "vec2", "any"), params)
        if not ext[0] < ext[1]:
            raise _err(f"{p}.extent.value", f"{list(pl['extent']['value'])}, expected [lower, upper] with lower < upper")
    role = _role(pl, p, PART_ROLES, default=pname if pname in PART_ROLES else "")
    return PlaneSpec(pname, pt, ang, ext, role)


def _parse_surface(sname: str, sf: Any, planes: Sequence[PlaneSpec], body_names: set[str], foam_names: set[str],
                   params: list[Parameter]) -> PlaneSpec:
    """``[seat.surfaces.NAME]``: a bounded face on the sled or on a seat body, with an optional foam."""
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
    ang = _normal_angle(sf, p, params)
    ext = _quantity(sf, "extent", p, ("length", "vec2", "any"), params)
    if not ext[0] < ext[1]:
        raise _err(f"{p}.extent.value", f"{list(sf['extent']['value'])}, expected [lower, upper] with lower < upper")
    foam = sf.get("foam")
    if foam is not None and (not isinstance(foam, str) or foam not in foam_names):
        raise _err(f"{p}.foam", f"{foam!r}, expected one of the seat foams {sorted(foam_names)}")
    return PlaneSpec(sname, pt, ang, ext, role, None if body == "sled" else body, True, foam)


def _parse_contact_pairs(contacts: Mapping[str, Any], plane_names: set[str],
                         hr: HeadRestraintSpec | None) -> list[tuple[str, str]]:
    """``[contacts] pairs``: [occupant surface, seat plane] pairs (the head restraint's excepted)."""
    _check_keys(contacts, "contacts", {"pairs"}, {"pairs"})
    pairs = []
    for i, pair in enumerate(contacts["pairs"]):
        if not (isinstance(pair, Sequence) and not isinstance(pair, str) and len(pair) == 2
                and all(isinstance(x, str) for x in pair)):
            raise _err(f"contacts.pairs[{i}]", f"{pair!r}, expected [surface, plane]")
        if pair[1] not in plane_names and not pair[1].startswith(OCCUPANT_PLANE_PREFIX):
            raise _err(f"contacts.pairs[{i}]", f"plane {pair[1]!r}, expected one of {sorted(plane_names)} or a "
                       f"plane of the occupant model, {OCCUPANT_PLANE_PREFIX}NAME (its [contact_planes])")
        if hr is not None and pair[1] == hr.name:
            raise _err(f"contacts.pairs[{i}]", f"{pair!r}: the head restraint's pairs are set by head_restraint.surfaces")
        pairs.append((pair[0], pair[1]))
    return pairs


def _parse_simulation(sim: Mapping[str, Any], params: list[Parameter]) -> tuple[float, float, float, Any]:
    """``[simulation]``: (duration, dt, output_interval [s], integrator), checked together."""
    _check_keys(sim, "simulation", {"duration", "dt", "output_interval", "integrator"}, {"duration", "dt", "output_interval", "integrator"})
    duration = _quantity(sim, "duration", "simulation", ("time", "scalar", ">0"), params)
    dt = _quantity(sim, "dt", "simulation", ("time", "scalar", ">0"), params)
    out_dt = _quantity(sim, "output_interval", "simulation", ("time", "scalar", ">0"), params)
    integrator = sim["integrator"]
    check_sim_settings(duration, dt, out_dt, integrator)
    return duration, dt, out_dt, integrator


def _parse_seating(st: Any, params: list[Parameter], planes: list[PlaneSpec], root_fixed: bool) -> SeatingSpec:
    """``[seating]``: back_angle (seat-back face from vertical) and cushion_angle (cushion
    from horizontal, + front up) the ``[posture]`` is set up for; each needs a plane of
    that role (seat_back, seat_pan)."""
    p = "seating"
    if not isinstance(st, Mapping):
        raise _err(p, f"{st!r}, expected a table")
    _check_keys(st, p, {"back_angle", "cushion_angle"}, set())
    if root_fixed:
        raise _err(p, "with root_fixed = true; expected a seating only with a seat equilibrium")
    out: dict[str, float | None] = {"back_angle": None, "cushion_angle": None}
    for key, role, lim in (("back_angle", "seat_back", (-30.0, 60.0)), ("cushion_angle", "seat_pan", (-20.0, 40.0))):
        if key not in st:
            continue
        v = _quantity(st, key, p, ("angle", "scalar", "any"), params)
        if not math.radians(lim[0]) <= v <= math.radians(lim[1]):
            raise _err(f"{p}.{key}.value", f"{st[key]['value']!r} {st[key]['unit']}, expected {lim[0]:g}..{lim[1]:g} deg")
        if not any(pl.role == role for pl in planes):
            raise _err(f"{p}.{key}", f"given, but the seat has no plane or surface with the role {role!r}; "
                       "expected one (the angle is that plane's)")
        out[key] = float(v)
    return SeatingSpec(out["back_angle"], out["cushion_angle"])


def _parse_head_restraint(h: Any, params: list[Parameter], body_names: set[str],
                          foam_names: set[str]) -> HeadRestraintSpec | None:
    p = "head_restraint"
    if not isinstance(h, Mapping):
        raise _err(p, f"{h!r}, expected a table")
    keys = {"enabled", "role", "body", "backset", "height", "normal_angle", "pad_height", "thickness",
            "round_radius", "max_reach", "foam", "surfaces", "active"}
    _check_keys(h, p, keys, keys - {"enabled", "foam", "role", "active"})
    enabled = h.get("enabled", True)
    if not isinstance(enabled, bool):
        raise _err(f"{p}.enabled", f"{enabled!r}, expected true or false")
    _role(h, p, ("head_restraint",), default="head_restraint")
    body = _str(h, "body", p)
    if body != "sled" and body not in body_names:
        raise _err(f"{p}.body", f"{body!r}, expected 'sled' or one of the seat bodies {sorted(body_names)}")
    backset = _quantity(h, "backset", p, ("length", "scalar", "any"), params)
    if not backset >= 0:
        raise _err(f"{p}.backset.value", f"{h['backset']['value']!r} {h['backset']['unit']}, expected >= 0 "
                   "(horizontal distance from the back of the head rearward to the head restraint; "
                   "less than 0 puts the head restraint into the head, 0 touches it)")
    height = _quantity(h, "height", p, ("length", "scalar", "any"), params)
    ang = _normal_angle(h, p, params)
    pad = _quantity(h, "pad_height", p, ("length", "scalar", ">0"), params)
    thick = _quantity(h, "thickness", p, ("length", "scalar", ">0"), params)
    rr = _quantity(h, "round_radius", p, ("length", "scalar", ">=0"), params)
    if not 2 * rr < pad:
        raise _err(f"{p}.round_radius.value", f"{h['round_radius']['value']!r}, expected less than half the pad_height")
    if not rr <= thick:
        raise _err(f"{p}.round_radius.value", f"{h['round_radius']['value']!r}, expected at most the thickness")
    reach = _quantity(h, "max_reach", p, ("length", "scalar", ">=0"), params)
    foam = h.get("foam")
    if foam is not None and (not isinstance(foam, str) or foam not in foam_names):
        raise _err(f"{p}.foam", f"{foam!r}, expected one of the seat foams {sorted(foam_names)}")
    surfs = h["surfaces"]
    if not (isinstance(surfs, Sequence) and not isinstance(surfs, str) and surfs and all(isinstance(x, str) for x in surfs)):
        raise _err(f"{p}.surfaces", f"{surfs!r}, expected a list of occupant surface or contour names")
    if not enabled:
        return None
    active = None
    if "active" in h:
        active = _parse_active_head_restraint(h["active"], params, body)
    return HeadRestraintSpec("head_restraint", None if body == "sled" else (active.body if active else body),
                             backset, height, ang, pad, thick, rr, reach, foam, tuple(surfs), active)


#: name of the body an active head restraint becomes (hinged to head_restraint.body)
ACTIVE_HR_BODY = "head_restraint_active"
#: largest travel [m] and tilt [rad] of an active head restraint that is accepted: estimate --
#: twice the ~30-60 mm assumed for reactive designs (an estimate, unsourced), a tilt well short of a quarter turn
ACTIVE_HR_MAX_TRAVEL = 0.15
ACTIVE_HR_MAX_TILT = math.radians(45.0)


def _parse_active_head_restraint(a: Any, params: list[Parameter], body: str) -> Any:
    from bmh.model.spec import ActiveHeadRestraintSpec

    p = "head_restraint.active"
    if not isinstance(a, Mapping):
        raise _err(p, f"{a!r}, expected a table")
    keys = {"mode", "trigger_load", "trigger_time", "travel_forward", "travel_up", "forward_tilt",
            "deployment_time", "mass", "inertia"}
    _check_keys(a, p, keys, {"mode", "travel_forward", "travel_up", "forward_tilt", "deployment_time",
                             "mass", "inertia"})
    if body == "sled":
        raise _err("head_restraint.body", "'sled' with [head_restraint.active]; expected the seat body the "
                   "active head restraint's linkage is mounted on (the seat back)")
    mode = a["mode"]
    if mode not in ("reactive", "pyrotechnic"):
        raise _err(f"{p}.mode", f"{mode!r}, expected 'reactive' (triggered by the occupant's load on the seat "
                   "back) or 'pyrotechnic' (triggered at trigger_time)")
    need, other = ("trigger_load", "trigger_time") if mode == "reactive" else ("trigger_time", "trigger_load")
    if need not in a:
        raise _err(f"{p}.{need}", f"missing, expected it with mode = {mode!r}")
    if other in a:
        raise _err(f"{p}.{other}", f"given with mode = {mode!r}; expected only {need}")
    load = _quantity(a, "trigger_load", p, ("force", "scalar", ">0"), params) if mode == "reactive" else None
    tfire = _quantity(a, "trigger_time", p, ("time", "scalar", ">0"), params) if mode == "pyrotechnic" else None
    dx = _quantity(a, "travel_forward", p, ("length", "scalar", ">=0"), params)
    dz = _quantity(a, "travel_up", p, ("length", "scalar", ">=0"), params)
    tilt = _quantity(a, "forward_tilt", p, ("angle", "scalar", ">0"), params)
    tdep = _quantity(a, "deployment_time", p, ("time", "scalar", ">0"), params)
    mass = _quantity(a, "mass", p, ("mass", "scalar", ">0"), params)
    inertia = _quantity(a, "inertia", p, ("inertia", "scalar", ">0"), params)
    if not 0.0 < math.hypot(dx, dz) <= ACTIVE_HR_MAX_TRAVEL:
        raise _err(f"{p}.travel_forward", f"{a['travel_forward']['value']!r} {a['travel_forward']['unit']} with "
                   f"travel_up {a['travel_up']['value']!r} {a['travel_up']['unit']}, expected a travel of "
                   f"0 < sqrt(forward^2 + up^2) <= {ACTIVE_HR_MAX_TRAVEL * 1e3:g} mm")
    if not tilt <= ACTIVE_HR_MAX_TILT:
        raise _err(f"{p}.forward_tilt.value", f"{a['forward_tilt']['value']!r} {a['forward_tilt']['unit']}, "
                   f"expected at most {math.degrees(ACTIVE_HR_MAX_TILT):g} deg")
    return ActiveHeadRestraintSpec(ACTIVE_HR_BODY, body, mode, load, tfire, dx, dz, tilt, tdep, mass, inertia)


INTEGRATORS = ("euler", "rk4")


#: names of the simulation settings in an environment file (the default of
#: :func:`check_sim_settings`) and on the command line
SIM_SETTING_NAMES = {"duration": "simulation.duration", "dt": "simulation.dt",
                     "output_interval": "simulation.output_interval", "integrator": "simulation.integrator"}
CLI_SETTING_NAMES = {"duration": "--duration", "dt": "--dt", "output_interval": "--output-interval",
                     "integrator": "--integrator"}


def check_sim_settings(duration: float, dt: float, out_dt: float, integrator: Any, *,
                       names: Mapping[str, str] | None = None) -> None:
    """Validate simulation settings (also used for CLI overrides); ``names`` says what to
    call each setting in a message (default :data:`SIM_SETTING_NAMES`; the CLI's are
    :data:`CLI_SETTING_NAMES`). Every time must be a finite number > 0 (0, negative, NaN
    and inf are refused before any division)."""
    nm = dict(SIM_SETTING_NAMES, **(names or {}))

    def fail(path: str, msg: str) -> BmhError:  # a file's setting: ModelDefinitionError; an option: InputError
        return _err(path, msg) if names is None else InputError(f"{path}: {msg}")

    if integrator not in INTEGRATORS:
        raise fail(nm["integrator"], f"{integrator!r}, expected one of {list(INTEGRATORS)}")
    for key, v in (("dt", dt), ("output_interval", out_dt), ("duration", duration)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            shown = f"{v * 1e3:.6g} ms" if isinstance(v, (int, float)) and not isinstance(v, bool) else repr(v)
            raise fail(nm[key], f"{shown}, expected a finite time > 0")
    if not 1e-7 <= dt <= 2e-3:
        raise fail(nm["dt"], f"{dt * 1e3:.6g} ms, expected 0.0001 ms <= dt <= 2 ms")
    ratio = out_dt / dt
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise fail(
            nm["output_interval"],
            f"{out_dt * 1e3:.6g} ms, expected a whole multiple of dt = {dt * 1e3:.6g} ms",
        )
    if not duration >= 10 * dt:
        raise fail(nm["duration"], f"{duration * 1e3:.6g} ms, expected at least 10 steps of dt "
                   f"({10 * dt * 1e3:.6g} ms)")
    if not duration >= out_dt:
        raise fail(nm["output_interval"], f"{out_dt * 1e3:.6g} ms, expected at most the duration "
                   f"({duration * 1e3:.6g} ms)")


def _pulse_file(name: Any, src: str) -> Path:
    """A pulse CSV named in an environment file: relative to that file (a built-in's to
    the bmh.data folder it lives in), as every data file a data file names."""
    from bmh.model.curves import data_file

    return data_file(name, src)


def _parse_pulse(p: Mapping[str, Any], params: list[Parameter], override: Any, src: str = "") -> PulseSpec:
    if override is not None:
        if isinstance(override, (str, Path)):
            t, a = pulse_mod.read_pulse_csv(override)
            name = f"csv:{Path(override).name}"
        else:
            import numpy as np

            try:
                t_in, a_in = override
                t = np.asarray(list(map(float, t_in)), dtype=float)
                a = np.asarray(list(map(float, a_in)), dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"pulse: {type(override).__name__}, expected (time_s, accel_m_s2): two sequences "
                                 "of numbers, or a CSV file") from None
            if t.size != a.size:
                raise InputError(f"pulse: {t.size} times and {a.size} accelerations, expected as many of each")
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
        try:  # refuses a pulse too long to tabulate before allocating it (MAX_PULSE_END_S)
            t, a = pulse_mod.power_triangle(dv, peak, mean, frac, start_s=start)
        except Exception as exc:  # InputError -> model definition error; the message names pulse.<key>
            msg = str(exc)
            raise (ModelDefinitionError(msg) if msg.startswith("pulse.") else _err("pulse", msg)) from None
        return PulseSpec("power_triangle", tuple(t.tolist()), tuple(a.tolist()), "built-in power_triangle")
    if shape == "csv":
        _check_keys(p, "pulse", {"shape", "file"}, {"shape", "file"})
        f = _pulse_file(p["file"], src)
        t, a = pulse_mod.read_pulse_csv(f)
        return PulseSpec(f"csv:{f}", tuple(t.tolist()), tuple(a.tolist()), "csv")
    raise _err("pulse.shape", f"{shape!r}, expected 'power_triangle' or 'csv'")




# --------------------------------------------------------------------------- head restraint
#: Plausible head-restraint placement [m] (checked before a run, :func:`head_restraint_problems`;
#: ``--force`` runs anyway). Sources: the protocols' geometry rules (Euro NCAP 2026 whiplash
#: assessment and its rating calculator, the U.S. static rule and the IIHS guidance; docs/references.md):
#: - backset (>= 0 by construction; 0 = touching the back of the head): front seats are rated up to 70 mm (Euro NCAP 2026,
#:   lowest/rearmost position), the U.S. static rule allows 56 mm, IIHS relates > ~102 mm to more neck injuries,
#:   female volunteer tests ran 100 and 150 mm, and the largest backset any protocol rates is
#:   Euro NCAP's rear-seat limit 7.128 x torso angle + 153 mm = 331 mm at 25 deg. Upper
#:   limit 350 mm: above every rated seat; beyond it the head restraint is effectively
#:   absent (use ``enabled = false``) or the unit is wrong.
#: - height (top of the head restraint relative to the top of the head, + up): IIHS asks
#:   for a top at least as high as the head CG, ~89 mm below the top of the head (lower
#:   tops rate worse, in four zones); an adjustable restraint spans 80-100 mm (estimate)
#:   and the occupants from the 5th female to the 95th male move the head top by about
#:   +-100 mm against the seat. Limits +-250 mm leave a factor of about 2 beyond the worst
#:   real placement; a head restraint 250 mm below the top of the head sits behind the
#:   shoulders (and -2000 mm would be below the floor).
HEAD_RESTRAINT_PLAUSIBLE = {"backset": (0.0, 0.35), "height": (-0.25, 0.25)}
_HR_MEANING = {"backset": "horizontal distance from the back of the head rearward to the head restraint",
               "height": "top of the head restraint above the top of the head, + up, - below"}


def head_restraint_problems(env: EnvironmentSpec) -> list[str]:
    """One message per head-restraint placement value of ``env`` outside
    :data:`HEAD_RESTRAINT_PLAUSIBLE`, with the value as written, its meaning and the likely
    cause (a unit or a sign); [] without a head restraint."""
    hr = env.head_restraint
    if hr is None:
        return []
    written = {p.path: p for p in env.parameters}
    out = []
    for key, (lo, hi) in HEAD_RESTRAINT_PLAUSIBLE.items():
        v = float(getattr(hr, key))
        if lo <= v <= hi:
            continue
        par = written.get(f"head_restraint.{key}")
        as_written = f"{par.value!r} {par.unit}" if par is not None else f"{v:.6g} m"
        hints = []
        if par is not None and isinstance(par.value, (int, float)) and par.unit != "mm":
            if lo <= float(par.value) * 1e-3 <= hi:
                hints.append(f"is the unit mm? ({par.value!r} mm would be plausible)")
        if lo <= -v <= hi:
            hints.append("is the sign wrong? (+ is up for the height)" if key == "height" else
                         "is the sign wrong?")
        if key == "height" and abs(v) > 0.5:
            hints.append("the height is measured from the top of the head, not from the floor, the seat "
                         "or the H-point")
        hint = "; " + " ".join(hints) if hints else ""
        if par is None or par.unit != "mm":
            as_written += f" = {v * 1e3:.6g} mm"
        out.append(f"head_restraint.{key}: {as_written}, expected {lo * 1e3:.4g} to "
                   f"{hi * 1e3:.4g} mm ({_HR_MEANING[key]}; the plausible range of real seats: "
                   f"bmh.model.environment_file.HEAD_RESTRAINT_PLAUSIBLE){hint}")
    return out
