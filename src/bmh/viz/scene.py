"""The drawable scene of a responses dataset (dataset side; numpy only, no matplotlib).

:func:`scene` reads the stick-figure data of a responses dataset (``node_x_m``,
``node_z_m``, ``node``; attributes ``stick_edges``, ``seat_lines`` and, when present,
``body_shapes``, ``contact_surfaces``, ``landmarks``, ``seat_parts``,
``seat_back_pivot_m`` and the channel ``seatback_rot_deg``; see
:mod:`bmh.viz.geometry` and ``docs/conventions.md``) and returns a :class:`Scene` that
gives every outline at any sample, in mm in the sled frame (x forward, z down).
Parts of any other frame (a body of the environment the drawing does not know how to
move) are drawn at their t = 0 position and say so in the legend.

Environment parts (``seat_parts``: ``[{name, role, frame: "sled" | "seat_back",
kind: "line" | "polygon", x_m, z_m}]`` at t = 0) of frame ``seat_back`` turn with the seat
back: a point (x, z) relative to ``seat_back_pivot_m`` goes to
``x' = x cos(phi) + z sin(phi)``, ``z' = -x sin(phi) + z cos(phi)`` with
``phi = seatback_rot_deg`` (SAE positive = rearward: the top of the seat back, above the
pivot (z < 0), moves to -x). Without ``seat_parts`` the static ``seat_lines`` are drawn as
solid parts on the side opposite the planes' normals; a two-point ``line`` part is drawn
the same way.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh.errors import InputError
from bmh.viz._common import (
    _HEAD_CG_NAMES,
    _MM,
    _MS,
    _TIME,
    _json_attr,
    _norm_name,
    _time_s,
)

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr

__all__ = ["Carried", "Scene", "SeatPart", "scene"]

SEAT_SOLID_MM = 30.0
"""Drawn thickness of a seat part given only as a line (its surface) [mm]."""


@dataclass(frozen=True)
class Carried:
    """An outline carried rigidly by two nodes of one body (mm, reference posture)."""

    name: str
    kind: str  # torso | head | neck | limb | contact
    layer: str  # near | far
    ia: int
    ib: int
    ref: np.ndarray  # (2, 2): reference positions of nodes a and b [mm] (x, z)
    pts: np.ndarray  # (k, 2) [mm]


@dataclass(frozen=True)
class SeatPart:
    """An environment part (mm, t = 0)."""

    name: str
    role: str
    frame: str  # sled | seat_back
    kind: str  # line | polygon
    pts: np.ndarray  # (k, 2) [mm]


@dataclass(frozen=True)
class Scene:
    """Stick-figure and outline data of a dataset, in display units (s, mm)."""

    t_s: np.ndarray  # (nt,)
    x_mm: np.ndarray  # (nt, nnode)
    z_mm: np.ndarray  # (nt, nnode)
    nodes: list[str]
    edges: np.ndarray  # (nedge, 2) node indices
    head: int | None  # index of the head CG node
    shapes: list[Carried]
    surfaces: list[Carried]
    landmarks: list[tuple[str, int]]  # (label, node index)
    seats: list[SeatPart]
    pivot_mm: np.ndarray | None  # (2,)
    seat_rot_rad: np.ndarray | None  # (nt,)
    limits: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 1.0)  # x0, x1, z0, z1 (mm)
    _packs: dict[int, tuple] = field(default_factory=dict, repr=False, compare=False)

    # ----------------------------------------------------------------- geometry at a sample

    def segments(self, i: int) -> np.ndarray:
        """Skeleton line segments ``(nedge, 2, 2)`` at sample ``i``."""
        a, b = self.edges[:, 0], self.edges[:, 1]
        seg = np.empty((self.edges.shape[0], 2, 2))
        seg[:, 0, 0], seg[:, 0, 1] = self.x_mm[i, a], self.z_mm[i, a]
        seg[:, 1, 0], seg[:, 1, 1] = self.x_mm[i, b], self.z_mm[i, b]
        return seg

    def carried(self, items: list[Carried], i: int) -> list[np.ndarray]:
        """Outlines of ``items`` at sample ``i`` [mm]: the rigid motion of their two nodes."""
        if not items:
            return []
        key = id(items)
        pack = self._packs.get(key)
        if pack is None or pack[0] is not items:
            ia = np.array([c.ia for c in items])
            ib = np.array([c.ib for c in items])
            ref = np.array([c.ref for c in items])  # (m, 2, 2)
            th0 = np.arctan2(ref[:, 1, 1] - ref[:, 0, 1], ref[:, 1, 0] - ref[:, 0, 0])
            sizes = [c.pts.shape[0] for c in items]
            owner = np.repeat(np.arange(len(items)), sizes)
            rel = np.concatenate([c.pts - c.ref[0] for c in items])
            pack = (items, ia, ib, th0, owner, rel, np.cumsum(sizes)[:-1])
            self._packs[key] = pack
        _, ia, ib, th0, owner, rel, splits = pack
        xa, za = self.x_mm[i, ia], self.z_mm[i, ia]
        th = np.arctan2(self.z_mm[i, ib] - za, self.x_mm[i, ib] - xa) - th0
        cs, sn = np.cos(th)[owner], np.sin(th)[owner]
        p = np.column_stack([cs * rel[:, 0] - sn * rel[:, 1] + xa[owner], sn * rel[:, 0] + cs * rel[:, 1] + za[owner]])
        return np.split(p, splits)

    def seat_rot(self, i: int) -> float:
        return 0.0 if self.seat_rot_rad is None else float(self.seat_rot_rad[i])

    def seat_points(self, i: int) -> list[np.ndarray]:
        """Environment parts at sample ``i`` [mm] (seat-back parts turned, module docstring)."""
        phi = self.seat_rot(i)
        out = []
        for part in self.seats:
            p = part.pts.copy()
            if part.frame == "seat_back" and self.pivot_mm is not None and phi != 0.0:
                rx, rz = p[:, 0] - self.pivot_mm[0], p[:, 1] - self.pivot_mm[1]
                c, s = math.cos(phi), math.sin(phi)
                p = np.column_stack([rx * c + rz * s, -rx * s + rz * c]) + self.pivot_mm
            out.append(p)
        return out


def _nearest_indices(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the sample of ``t`` (sorted) nearest to each of ``times``."""
    if t.size == 1:
        return np.zeros(times.shape, dtype=int)
    i = np.clip(np.searchsorted(t, times), 1, t.size - 1)
    return np.where(np.abs(times - t[i - 1]) <= np.abs(t[i] - times), i - 1, i)


def _time_label(t_s: float, step_s: float) -> str:
    """``"t = 120 ms"``, with enough decimals that successive frames differ."""
    step_ms = step_s * _MS
    decimals = 0 if step_ms >= 1.0 - 1e-9 else min(6, math.ceil(-math.log10(step_ms) - 1e-9))
    return f"t = {t_s * _MS:.{decimals}f} ms"


def _points(entry: Any, what: str, k: int, n_min: int = 2, n_exact: int | None = None) -> np.ndarray:
    try:
        x = np.asarray(entry["x_m"], dtype=float) * _MM
        z = np.asarray(entry["z_m"], dtype=float) * _MM
    except (TypeError, KeyError, ValueError) as exc:
        raise InputError(f"attribute '{what}': entry {k} must have numeric 'x_m' and 'z_m' lists") from exc
    if x.ndim != 1 or x.shape != z.shape or x.size < n_min or (n_exact is not None and x.size != n_exact):
        need = f"{n_exact}" if n_exact is not None else f"at least {n_min}"
        raise InputError(f"attribute '{what}': entry {k} must have {need} values in 'x_m' and in 'z_m'")
    return np.column_stack([x, z])


def _carried(raw: Any, what: str, index: dict[str, int]) -> list[Carried]:
    if not isinstance(raw, list):
        raise InputError(f"attribute '{what}' must be a JSON list of outline objects")
    out = []
    for k, e in enumerate(raw):
        try:
            a, b = (str(n) for n in e["nodes"])
            ref = np.column_stack([np.asarray(e["ref_x_m"], float), np.asarray(e["ref_z_m"], float)]) * _MM
        except (TypeError, KeyError, ValueError) as exc:
            raise InputError(f"attribute '{what}': entry {k} needs 'nodes' [a, b], 'ref_x_m', 'ref_z_m'") from exc
        for n in (a, b):
            if n not in index:
                raise InputError(f"attribute '{what}': entry {k} names node '{n}', which is not in the 'node' coordinate")
        if ref.shape != (2, 2):
            raise InputError(f"attribute '{what}': entry {k}: 'ref_x_m'/'ref_z_m' must hold 2 values each")
        out.append(Carried(str(e.get("name", e.get("body", f"{what}{k}"))), str(e.get("kind", "contact")),
                           str(e.get("layer", "near")), index[a], index[b], ref, _points(e, what, k, 2)))
    return out


def _solid(p0: np.ndarray, p1: np.ndarray) -> np.ndarray | None:
    """A seat surface line as a solid: the material on the right-hand side of the direction
    of travel (x right, z down), i.e. opposite the plane's outward normal
    (bmh.viz.geometry.seat_lines), :data:`SEAT_SOLID_MM` thick; None for a zero length."""
    d = p1 - p0
    length = float(np.hypot(*d))
    if length <= 0:
        return None
    off = SEAT_SOLID_MM * np.array([d[1], -d[0]]) / length
    return np.array([p0, p1, p1 + off, p0 + off])


def _seat_from_lines(raw: Any) -> list[SeatPart]:
    if not isinstance(raw, list):
        raise InputError("attribute 'seat_lines' must be a JSON list of {name, x_m, z_m} objects")
    parts = []
    for k, seg in enumerate(raw):
        p = _points(seg, "seat_lines", k, n_exact=2)
        solid = _solid(p[0], p[1])
        if solid is not None:
            name = str(seg.get("name", f"seat{k}"))
            parts.append(SeatPart(name, name, "sled", "polygon", solid))
    return parts


def _seat_parts(raw: Any, static: list[SeatPart]) -> list[SeatPart]:
    """``seat_parts`` entries; a two-point line becomes a solid like the static seat lines
    (the corner-trimmed one of ``static`` when it is the same sled-fixed plane)."""
    if not isinstance(raw, list):
        raise InputError("attribute 'seat_parts' must be a JSON list of {name, role, frame, kind, x_m, z_m} objects")
    trimmed = {p.name: p.pts for p in static}
    parts = []
    for k, e in enumerate(raw):
        if not isinstance(e, dict):
            raise InputError(f"attribute 'seat_parts': entry {k} is not an object")
        frame, kind = str(e.get("frame", "sled")), str(e.get("kind", "polygon"))
        if kind not in ("line", "polygon"):
            raise InputError(f"attribute 'seat_parts': entry {k} has kind '{kind}', expected 'line' or 'polygon'")
        pts = _points(e, "seat_parts", k, 2 if kind == "line" else 3)
        name = str(e.get("name", f"part{k}"))
        if kind == "line" and pts.shape[0] == 2:
            solid = trimmed.get(name) if frame == "sled" else None
            solid = solid if solid is not None else _solid(pts[0], pts[1])
            if solid is not None:
                kind, pts = "polygon", solid
        parts.append(SeatPart(name, str(e.get("role", name)), frame, kind, pts))
    return parts


def scene(ds: xr.Dataset, what: str) -> Scene:
    """Extract and check the drawable scene of ``ds`` (module docstring).

    Raises
    ------
    bmh.errors.InputError
        If a needed variable or attribute is missing or inconsistent (the message names it).
    """
    t = _time_s(ds, what)
    for var in ("node_x_m", "node_z_m"):
        if var not in ds.variables:
            raise InputError(f"responses dataset lacks variable '{var}' needed for {what}")
        if set(ds[var].dims) != {_TIME, "node"}:
            raise InputError(f"'{var}' must have dims ('{_TIME}', 'node'), got {ds[var].dims}")
    if "node" not in ds.coords:
        raise InputError(f"responses dataset has no 'node' coordinate (node names) needed for {what}")
    raw_nodes = np.asarray(ds["node"].values).tolist()
    nodes = [n.decode() if isinstance(n, bytes) else str(n) for n in raw_nodes]
    index = {n: i for i, n in enumerate(nodes)}
    x = np.asarray(ds["node_x_m"].transpose(_TIME, "node").values, dtype=float) * _MM
    z = np.asarray(ds["node_z_m"].transpose(_TIME, "node").values, dtype=float) * _MM

    edges_raw = _json_attr(ds, "stick_edges", what)
    if not isinstance(edges_raw, list):
        raise InputError("attribute 'stick_edges' must be a JSON list of [node_a, node_b] pairs")
    edges: list[tuple[int, int]] = []
    for pair in edges_raw:
        if not (isinstance(pair, list | tuple) and len(pair) == 2):
            raise InputError(f"attribute 'stick_edges': entry {pair!r} is not a [node_a, node_b] pair")
        for n in pair:
            if str(n) not in index:
                raise InputError(
                    f"attribute 'stick_edges' names node '{n}', which is not in the 'node' "
                    f"coordinate ({', '.join(nodes)})"
                )
        edges.append((index[str(pair[0])], index[str(pair[1])]))

    lines = _json_attr(ds, "seat_lines", what)
    seats = _seat_from_lines(lines)
    pivot = rot = None
    if "seat_parts" in ds.attrs:
        seats = _seat_parts(_json_attr(ds, "seat_parts", what), seats)
        if any(p.frame == "seat_back" for p in seats):
            pv = np.asarray(_json_attr(ds, "seat_back_pivot_m", what), dtype=float).ravel()
            if pv.shape != (2,) or not np.all(np.isfinite(pv)):
                raise InputError("attribute 'seat_back_pivot_m' must be [x, z] in m")
            pivot = pv * _MM
            if "seatback_rot_deg" in ds.variables:
                rot = np.radians(np.asarray(ds["seatback_rot_deg"].values, dtype=float))
    shapes = _carried(_json_attr(ds, "body_shapes", what), "body_shapes", index) if "body_shapes" in ds.attrs else []
    surfaces = (_carried(_json_attr(ds, "contact_surfaces", what), "contact_surfaces", index)
                if "contact_surfaces" in ds.attrs else [])
    marks: list[tuple[str, int]] = []
    if "landmarks" in ds.attrs:
        lm = _json_attr(ds, "landmarks", what)
        if not isinstance(lm, dict):
            raise InputError("attribute 'landmarks' must be a JSON object {label: node}")
        marks = [(str(k), index[str(v)]) for k, v in lm.items() if str(v) in index]

    normed = [_norm_name(n) for n in nodes]
    head = next((i for i, n in enumerate(normed) if n in _HEAD_CG_NAMES), None)
    if head is None:
        head = next((i for i, n in enumerate(normed) if n == "head"), None)

    sc = Scene(t, x, z, nodes, np.asarray(edges, dtype=int).reshape(-1, 2), head, shapes, surfaces,
               marks, seats, pivot, rot)
    # limits: every node, outline and seat part over the motion (outlines at a few instants)
    xs, zs = [x.ravel()], [z.ravel()]
    for i in np.unique(np.linspace(0, t.size - 1, min(t.size, 25)).astype(int)):
        for p in [*sc.carried(shapes, int(i)), *sc.seat_points(int(i))]:
            xs.append(p[:, 0])
            zs.append(p[:, 1])
    allx, allz = np.concatenate(xs), np.concatenate(zs)
    allx, allz = allx[np.isfinite(allx)], allz[np.isfinite(allz)]
    if allx.size == 0 or allz.size == 0:
        raise InputError(f"'node_x_m'/'node_z_m' hold no finite position (needed for {what})")
    x0, x1, z0, z1 = float(allx.min()), float(allx.max()), float(allz.min()), float(allz.max())
    pad = 0.04 * max(x1 - x0, z1 - z0, 100.0)
    object.__setattr__(sc, "limits", (x0 - pad, x1 + pad, z0 - pad, z1 + pad))
    return sc


def scene_json(sc: Scene) -> str:
    """The static part of a scene as JSON (for the viewer)."""

    def carried(items: list[Carried]) -> list[dict]:
        return [{"name": c.name, "kind": c.kind, "layer": c.layer, "a": c.ia, "b": c.ib,
                 "ref": np.round(c.ref, 2).tolist(), "pts": np.round(c.pts, 1).tolist()} for c in items]

    return json.dumps({
        "nodes": sc.nodes,
        "edges": sc.edges.tolist(),
        "head": sc.head,
        "shapes": carried(sc.shapes),
        "surfaces": carried(sc.surfaces),
        "landmarks": [[lab, i] for lab, i in sc.landmarks],
        "seats": [{"name": p.name, "role": p.role, "frame": p.frame, "kind": p.kind,
                   "pts": np.round(p.pts, 1).tolist()} for p in sc.seats],
        "pivot": None if sc.pivot_mm is None else sc.pivot_mm.tolist(),
        "limits": list(sc.limits),
    })
