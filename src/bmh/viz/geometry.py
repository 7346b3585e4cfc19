"""Drawing geometry of a model and its environment (model side; no matplotlib).

:func:`stick_nodes` lists the nodes whose positions the responses record (hinge centres and
landmark points) and the stick-figure edges between them; :func:`seat_lines` and
:func:`shape_attrs` give the JSON attributes of the responses dataset from which
:mod:`bmh.viz.scene` rebuilds the figure at every instant:

``stick_edges``
    ``[[node_a, node_b], ...]``: the skeleton.
``seat_lines``
    ``[{name, x_m: [x0, x1], z_m: [z0, z1]}, ...]``: each seat plane's drawn part, running
    along the plane's tangent (its outward normal turned +90 deg), so the seat material
    lies on the right-hand side of the direction of travel seen with x right and z down
    (the side opposite the normal).
``body_shapes``
    ``[{body, kind, layer, nodes: [a, b], ref_x_m: [xa, xb], ref_z_m: [za, zb], x_m: [...],
    z_m: [...]}, ...]``: closed outlines in the model's reference posture. Each outline
    belongs to one rigid body and is carried by two nodes of that body (``nodes``, whose
    reference positions are ``ref_*``): at any instant the outline is moved by the rigid
    motion that takes the two reference nodes to their recorded positions.
    ``kind`` is ``"torso"``, ``"head"``, ``"neck"`` or ``"limb"``; ``layer`` is ``"near"``
    or ``"far"`` (the arms: beside the torso and seat back in 3-D, drawn lighter because
    the sagittal projection overlaps them).
``contact_surfaces``
    ``[{name, body, nodes, ref_x_m, ref_z_m, x_m: [top, bottom], z_m: [...]}, ...]``: the
    model's contact surfaces (edge-on segments), carried like ``body_shapes``.
``landmarks``
    ``{label: node}``: labelled points (T1, OC, head CG, IC, hip joint ~ H-point).

Every outline is a display estimate, not model data: torso segments are the boxes their
inertia estimates assume (back = the contact surfaces, or 60 mm behind the joint line where
a segment has none; front = the back mirrored about the segment's centre of gravity); limbs
and the neck are tubes of the radius of a water-density cylinder of the segment's mass and
length; the head is a generic sagittal head profile scaled to the CG-vertex distance.
Coordinates are SAE (x forward, z down) in metres.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from bmh.core.assemble import RawResult
    from bmh.model.spec import EnvironmentSpec, ModelSpec

__all__ = ["body_shapes", "contact_surfaces", "landmarks", "seat_lines", "shape_attrs", "stick_nodes"]

#: label -> landmark role of the points drawn with a label (points are found by their
#: ``role``, or by the shipped point names of :data:`_DEFAULT_ROLE` when they have none)
LANDMARKS: dict[str, str] = {"T1": "t1", "OC": "oc", "head CG": "head_cg", "IC": "ic"}
#: the hip joint centre (origin of the model, ~ the H-point) is labelled too
HIP_LABEL, HIP_JOINT = "hip (H-point)", "hip"
_DEFAULT_ROLE = {"t1sp": "t1", "oc": "oc", "head_cg": "head_cg", "ic": "ic", "head_top": "head_top"}

_DEFAULT_EXTENT = (-0.35, 0.35)  # drawn part of a plane without an extent [m]
_TISSUE_DENSITY = 1000.0  # [kg/m^3] water: radius of a limb tube of the segment's mass
_BACK_OFFSET = 0.06  # [m] back surface behind the joint line where a torso segment has none
_HULL_CIRCLE = 16  # vertices of a circle in a tube outline

# generic sagittal head profile, (forward, up) about the head CG, for a CG-vertex distance
# of 117 mm (the shipped bmh50m); head length ~200 mm, vertex-menton ~230 mm (50th male,
# display estimate)
_HEAD_VERTEX_MM = 117.0
_HEAD_FACE_MM = np.array(
    [(-34.0, -52.0), (-10.0, -78.0), (20.0, -96.0), (60.0, -112.0), (82.0, -108.0),
     (96.0, -80.0), (100.0, -62.0), (112.0, -40.0), (118.0, -22.0), (104.0, 8.0), (100.0, 22.0)]
)


# --------------------------------------------------------------------------- stick nodes


def stick_nodes(raw: RawResult) -> tuple[list[str], list[int], np.ndarray, list[list[str]]]:
    """Nodes of the stick figure and their edges.

    Returns
    -------
    names
        Node names: every hinge centre (named by its joint), then every landmark point.
    bodies
        Index of the body each node is fixed to (a hinge centre: its child body).
    local
        ``(nnode, 2)`` node position in its body frame [m] (x, h).
    edges
        ``[[a, b], ...]``: every hinge to its parent's hinge, landmark points to their
        body's hinge, and the root body as a ring through its child hinges and points.
    """
    cm = raw.cm
    names, bodies, local = [], [], []
    for i, j in enumerate(cm.model.joints, start=1):  # hinge centres = body origins
        names.append(j.name)
        bodies.append(i)
        local.append((0.0, 0.0))
    for p in cm.model.points:
        names.append(p.name)
        b = cm.body_names.index(p.body)
        bodies.append(b)
        local.append(tuple(np.asarray(p.at) - cm.origin_ref[b]))
    # draw the tree: every hinge to its parent's hinge, plus landmark points to their hinge
    edges = []
    hinge_of = {cm.body_names[i]: j.name for i, j in enumerate(cm.model.joints, start=1)}
    for j in cm.model.joints:
        if j.parent in hinge_of:
            edges.append([hinge_of[j.parent], j.name])
    for p in cm.model.points:
        if p.body in hinge_of and p.name not in ("oc",):
            edges.append([hinge_of[p.body], p.name])
    # the root body has no hinge of its own: draw it as a ring through its child hinges
    # and its landmark points
    root = cm.body_names[0]
    ring = [j.name for j in cm.model.joints if j.parent == root]
    ring += [p.name for p in cm.model.points if p.body == root]
    edges += [[a, b] for a, b in zip(ring, ring[1:] + ring[:1]) if a != b]
    return names, bodies, np.array(local), edges


# --------------------------------------------------------------------------- seat


def seat_lines(env: EnvironmentSpec) -> list[dict]:
    """Seat planes as drawable segments.

    Each plane's ``extent`` (default +-0.35 m along its tangent from its point), minus the
    part lying inside another seat plane. A segment runs along the tangent (normal turned
    +90 deg), in SAE coordinates [m].
    """
    lines = []
    for pl in env.planes:
        px, ph = pl.point
        nx, nh = math.cos(pl.normal_angle), math.sin(pl.normal_angle)
        tx, th = -nh, nx
        lo, hi = pl.extent if pl.extent is not None else _DEFAULT_EXTENT
        for other in env.planes:
            if other is pl:
                continue
            ox, oh = other.point
            mx, mh = math.cos(other.normal_angle), math.sin(other.normal_angle)
            # signed distance from the other plane along our segment: d(s) = d0 + s*dd
            d0 = (px - ox) * mx + (ph - oh) * mh
            dd = tx * mx + th * mh
            if abs(dd) < 1e-9:
                continue
            s_cross = -d0 / dd
            # only where the crossing lies on the drawn part of the other plane (a corner)
            cx, ch = px + s_cross * tx, ph + s_cross * th
            o_lo, o_hi = other.extent if other.extent is not None else _DEFAULT_EXTENT
            s_other = (cx - ox) * (-mh) + (ch - oh) * mx
            if not o_lo <= s_other <= o_hi:
                continue
            if dd > 0:  # inside the other seat part for s < s_cross
                lo = max(lo, s_cross)
            else:
                hi = min(hi, s_cross)
        if hi <= lo:
            continue
        x0, x1 = px + lo * tx, px + hi * tx
        h0, h1 = ph + lo * th, ph + hi * th
        lines.append({"name": pl.name, "x_m": [x0, x1], "z_m": [-h0, -h1]})
    return lines


# --------------------------------------------------------------------------- bodies


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise in x-h) of ``points`` ``(n, 2)``."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.unique(np.round(points, 9), axis=0)
    if pts.shape[0] < 3:
        return pts
    try:
        return pts[ConvexHull(pts).vertices]
    except QhullError:  # collinear points: keep the two extremes
        k = np.argsort(pts @ (pts[-1] - pts[0]))
        return pts[[k[0], k[-1]]]


def _circle(c: np.ndarray, r: float) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, _HULL_CIRCLE, endpoint=False)
    return np.column_stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)])


def _tube(a: np.ndarray, b: np.ndarray, ra: float, rb: float, extra: np.ndarray | None = None) -> np.ndarray:
    parts = [_circle(a, ra) if ra > 0 else a[None], _circle(b, rb) if rb > 0 else b[None]]
    if extra is not None and extra.size:
        parts.append(extra)
    return _hull(np.concatenate(parts))


def _node_table(model: ModelSpec) -> tuple[dict[str, np.ndarray], dict[str, list[str]]]:
    """Reference position (x, h) of every node, and the nodes fixed to each body."""
    pos: dict[str, np.ndarray] = {}
    on: dict[str, list[str]] = {b.name: [] for b in model.bodies}
    for j in model.joints:  # a hinge centre is fixed to both its parent and its child
        pos[j.name] = np.asarray(j.centre, dtype=float)
        on[j.child].append(j.name)
        on[j.parent].append(j.name)
    for p in model.points:
        pos[p.name] = np.asarray(p.at, dtype=float)
        on[p.body].append(p.name)
    return pos, on


def _spine_chain(model: ModelSpec, head_body: str | None) -> list[str]:
    """Bodies from the root up to the head body (empty without a head)."""
    if head_body is None:
        return []
    parent = {j.child: j.parent for j in model.joints}
    chain = [head_body]
    while chain[-1] in parent:
        chain.append(parent[chain[-1]])
    return chain[::-1]


def _point(model: ModelSpec, role: str) -> Any:
    """The point with landmark role ``role`` (its ``role``, else the shipped name), or None."""
    for p in model.points:
        if (getattr(p, "role", "") or _DEFAULT_ROLE.get(p.name, "")) == role:
            return p
    return None


def _body_of_point(model: ModelSpec, role: str) -> str | None:
    p = _point(model, role)
    return None if p is None else p.body


def _anchor(nodes: list[str], pos: dict[str, np.ndarray]) -> tuple[str, str] | None:
    """The two nodes of a body farthest apart (they carry its outlines)."""
    best, pair = 0.0, None
    for i, a in enumerate(nodes):
        for b in nodes[i + 1 :]:
            d = float(np.hypot(*(pos[a] - pos[b])))
            if d > best + 1e-9:
                best, pair = d, (a, b)
    return pair if best > 1e-6 else None


def _entry(body: str, pair: tuple[str, str], pos: dict[str, np.ndarray], xh: np.ndarray, **kw: Any) -> dict:
    a, b = pair
    return {
        "body": body,
        **kw,
        "nodes": [a, b],
        "ref_x_m": [float(pos[a][0]), float(pos[b][0])],
        "ref_z_m": [float(-pos[a][1]), float(-pos[b][1])],
        "x_m": [float(v) for v in xh[:, 0]],
        "z_m": [float(-v) for v in xh[:, 1]],
    }


def _tube_radius(mass_per_side: float, length: float) -> float:
    return math.sqrt(max(mass_per_side, 0.0) / (_TISSUE_DENSITY * math.pi * max(length, 1e-3)))


def body_shapes(model: ModelSpec) -> list[dict]:
    """Outlines of the bodies in the reference posture (see the module docstring)."""
    pos, on = _node_table(model)
    surf_pts: dict[str, list[np.ndarray]] = {b.name: [] for b in model.bodies}
    for s in model.surfaces:
        surf_pts[s.body] += [np.asarray(s.top, float), np.asarray(s.bottom, float)]
    head_body = _body_of_point(model, "head_cg")
    t1_body = _body_of_point(model, "t1")
    top = _point(model, "head_top")
    chain = _spine_chain(model, head_body)
    torso = chain[: chain.index(t1_body) + 1] if t1_body in chain else []
    neck = [b for b in chain if b not in torso and b != head_body]
    own_hinge = {j.child: j.name for j in model.joints}
    children = {b.name: [j.name for j in model.joints if j.parent == b.name] for b in model.bodies}
    parent = {j.child: j.parent for j in model.joints}
    # torso bodies' child joint along the spine (their "top")
    spine_top = {b: next(j.name for j in model.joints if j.parent == b and j.child == nxt)
                 for b, nxt in itertools.pairwise(chain)}
    root = model.bodies[0].name

    def arm(body: str) -> bool:  # a limb hanging from a torso body above the root
        while body in parent and body not in chain:
            body = parent[body]
        return body in chain and body != root

    shapes: list[dict] = []
    for b in model.bodies:
        nodes = on[b.name]
        pair = _anchor(nodes, pos)
        if pair is None:
            continue
        cg = np.asarray(b.cg, float)
        if b.name == head_body and top is not None:
            up = pos[top.name] - cg
            scale = float(np.hypot(*up)) / _HEAD_VERTEX_MM * 1e3  # m per reference mm
            u = up / np.hypot(*up)
            f = np.array([u[1], -u[0]])  # forward = up turned -90 deg (x-h)
            if f[0] < 0:
                f = -f
            ang = np.radians(np.linspace(10.0, 250.0, 40))
            cran = np.column_stack([100.0 * np.cos(ang), 30.0 + 87.0 * np.sin(ang)])
            prof = np.concatenate([cran, _HEAD_FACE_MM])  # (forward, up) mm
            xh = cg + scale * 1e-3 * (prof[:, :1] * f + prof[:, 1:] * u)
            shapes.append(_entry(b.name, pair, pos, xh, kind="head", layer="near"))
            continue
        if b.name in torso:
            pts = [pos[n] for n in nodes] + surf_pts[b.name]
            if b.name != root and b.name in own_hinge and b.name in spine_top:
                lo, hi = pos[own_hinge[b.name]], pos[spine_top[b.name]]
                ax = (hi - lo) / max(float(np.hypot(*(hi - lo))), 1e-9)
                n = np.array([ax[1], -ax[0]])  # axis turned -90 deg
                if n[0] > 0:
                    n = -n  # n points rearward
                back = surf_pts[b.name] or [lo + _BACK_OFFSET * n, hi + _BACK_OFFSET * n]
                back += [q for q in (pos[k] for k in nodes) if (q - cg) @ n > 0]  # e.g. T1sp
                pts += back
                pts += [q + 2.0 * ((cg - q) @ n) * n for q in back]  # front: back mirrored
            xh = _hull(np.array(pts))
            shapes.append(_entry(b.name, pair, pos, xh, kind="torso", layer="near"))
            continue
        # neck and limbs: tubes along a spanning tree from the body's hinge
        start = own_hinge.get(b.name, nodes[0])
        length = max(float(np.hypot(*(pos[n] - pos[start]))) for n in nodes)
        r = _tube_radius(b.mass / max(b.sides, 1), length)
        kind = "neck" if b.name in neck else "limb"
        layer = "far" if kind == "limb" and arm(b.name) else "near"
        hinges = {start, *children[b.name]}
        on_surface = [n for n in nodes if any(np.allclose(pos[n], q) for q in surf_pts[b.name])]
        tree = [start]
        rest = [n for n in nodes if n != start]
        bones: list[tuple[str, str]] = []
        while rest:
            _, a, c = min((float(np.hypot(*(pos[x] - pos[y]))), x, y) for x in tree for y in rest)
            bones.append((a, c))
            tree.append(c)
            rest.remove(c)
        leaves = {c for _, c in bones} - {a for a, _ in bones}

        radius = {n: r if n in hinges else 0.0 if n in on_surface else 0.25 * r if n in leaves else 0.6 * r
                  for n in nodes}

        extra: dict[tuple[str, str], list[np.ndarray]] = {bone: [] for bone in bones}
        for q in surf_pts[b.name]:  # a surface point joins the bone nearest to it
            near = min(bones, key=lambda bo: min(np.hypot(*(q - pos[bo[0]])), np.hypot(*(q - pos[bo[1]]))))
            extra[near].append(q)
        for a, c in bones:
            if float(np.hypot(*(pos[a] - pos[c]))) < 1e-6:
                continue
            ex = np.array(extra[(a, c)]).reshape(-1, 2)
            xh = _tube(pos[a], pos[c], radius[a], radius[c], ex)
            shapes.append(_entry(b.name, pair, pos, xh, kind=kind, layer=layer))
    return shapes


def contact_surfaces(model: ModelSpec) -> list[dict]:
    """The model's contact surfaces as carried segments (see the module docstring)."""
    pos, on = _node_table(model)
    out = []
    for s in model.surfaces:
        pair = _anchor(on[s.body], pos)
        if pair is None:
            continue
        xh = np.array([s.top, s.bottom], dtype=float)
        out.append({"name": s.name, **_entry(s.body, pair, pos, xh)})
    return out


def landmarks(model: ModelSpec) -> dict[str, str]:
    """Labelled landmarks present in ``model`` (label -> node name)."""
    out = {label: p.name for label, role in LANDMARKS.items() if (p := _point(model, role)) is not None}
    if any(j.name == HIP_JOINT for j in model.joints):
        out[HIP_LABEL] = HIP_JOINT
    return out


#: shape_attrs of the models seen in this process, by identity (a ModelSpec is frozen; the
#: model is kept with its entry so that its id cannot be reused): the outlines take ~20 ms
#: to compute (convex hulls), as much as a whole simulation, and do not change between runs
_SHAPE_CACHE: dict[int, tuple[ModelSpec, dict[str, str]]] = {}
_SHAPE_CACHE_MAX = 16


def shape_attrs(model: ModelSpec) -> dict[str, str]:
    """JSON attributes ``body_shapes``, ``contact_surfaces`` and ``landmarks`` of the
    responses dataset (module docstring); computed once per model object."""
    hit = _SHAPE_CACHE.get(id(model))
    if hit is not None and hit[0] is model:
        return dict(hit[1])
    attrs = _shape_attrs(model)
    if len(_SHAPE_CACHE) >= _SHAPE_CACHE_MAX:
        _SHAPE_CACHE.pop(next(iter(_SHAPE_CACHE)))
    _SHAPE_CACHE[id(model)] = (model, attrs)
    return dict(attrs)


def _shape_attrs(model: ModelSpec) -> dict[str, str]:
    import json

    return {
        "body_shapes": json.dumps(body_shapes(model)),
        "contact_surfaces": json.dumps(contact_surfaces(model)),
        "landmarks": json.dumps(landmarks(model)),
    }
