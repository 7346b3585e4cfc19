"""How the estimated reference geometry of the bmh50m model files is built.

The UMTRI joint coordinates the paper used are not available as numbers, so the
reference (normal driving) posture is an estimate assembled from:
- a seated, C-shaped spine: the column angle from vertical (rearward +) decreases from
  the sacrum to T1, chosen so that the hip-to-C7/T1 line is ~25 deg from vertical
  (seed paper §3.1). See COLUMN for the angles and why;
- vertebral-column segment lengths of a 50th-percentile male (estimate);
- the Mortensen 2014 neck joint spacing (literature-2 §1.3), tilted 15 deg forward;
- de Leva 1996 limb lengths and CoM fractions (literature-2 §3.1);
- torso-segment CG and inertia from a uniform-density box over each segment (seed §3.1).

``python tools/estimate_geometry.py`` prints the coordinates (mm, SAE x forward, z down,
origin hip joint centre); ``--write`` puts them into the first-estimate files (joint
centres, CGs, torso inertias, landmark points, back contact surfaces of
bmh50m_first_estimate.toml; the seat back of jari_rigid_seat_first_estimate.toml, moved
so that it stays tangent to the back). Only the ``value`` of each entry changes; units,
sources and comments stay as they are. The shipped bmh50m / jari_rigid_seat files are the
calibration of these (docs/calibration.md): after a geometry change, recalibrate.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import numpy as np

from bmh.tomledit import literal
from bmh.tomledit import set_entries as _set_fields

DEG = np.pi / 180
DATA = Path(__file__).resolve().parents[1] / "src" / "bmh" / "data"
MODEL_FILES = [DATA / "models" / "bmh50m_first_estimate.toml"]
ENV_FILES = [DATA / "environments" / "jari_rigid_seat_first_estimate.toml"]

#: L5-S1 joint centre relative to the hip joint centre (x forward, h up) [m]: posteriorly
#: tilted seated pelvis
L5_S1 = (-0.061, 0.079)
#: (upper joint, column angle from vertical [deg, + = top rearward], length [m]), bottom up.
#: - L5-S1..T11-T12 at 45 deg, one straight line: the lordosis of standing is gone in a
#:   relaxed seated posture on a rigid reclined seat (posteriorly rotated pelvis);
#: - T11-T12..T5 15 deg, T5..T3 -5 deg, T3..C7-T1 -20 deg: the thoracic kyphosis (40-50 deg
#:   T1-T12 when standing) plus the upper-thoracic flexion that brings the neck forward so
#:   that the subject, pressed into a 25-degree seat back, sits upright and looks ahead
#:   (SEED §3.1: "sit upright, with their back pressed against the seat back and the head
#:   looking forwards"). 65 deg of curvature from T12 to T1 in all.
COLUMN = [("l3_l4", 45.0, 0.075), ("t11_t12", 45.0, 0.127), ("t5", 15.0, 0.142),
          ("t3", -5.0, 0.043), ("c7_t1", -20.0, 0.059)]
#: Mortensen 2014 neck joints relative to C7-T1 (x forward, h up) [mm], tilted NECK_TILT
MORTENSEN = {"c6_c7": (7.0, 19.7), "c5_c6": (7.5, 34.8), "c4_c5": (10.5, 51.8), "c3_c4": (13.0, 71.6),
             "c2_c3": (13.6, 87.0), "c1_c2": (15.2, 122.5), "oc_c1": (16.2, 134.9)}
NECK_TILT = 15.0  # [deg] forward
BACK_DEPTH = 0.060  # [m] spine joint line to back surface
#: torso segments: (body, lower joint, upper joint, mass [kg], depth [m], back surfaces)
SEGMENTS = [("ts4", "l3_l4", "t11_t12", 8.365, 0.21, ("s3", "s4")),
            ("ts3", "t11_t12", "t5", 10.2, 0.22, ("s1", "s2")),
            ("ts2", "t5", "t3", 2.3, 0.18, ()),
            ("ts1", "t3", "c7_t1", 2.6, 0.15, ())]
NECK_BODIES = ["c7", "c6", "c5", "c4", "c3", "c2", "c1"]
NECK_JOINTS = ["c7_t1", "c6_c7", "c5_c6", "c4_c5", "c3_c4", "c2_c3", "c1_c2", "oc_c1"]


def up(angle_deg: float) -> np.ndarray:
    """Unit vector pointing up and rearward by angle_deg from vertical (x fwd, h up)."""
    return np.array([-np.sin(angle_deg * DEG), np.cos(angle_deg * DEG)])


def anterior(u: np.ndarray) -> np.ndarray:
    """Anterior normal of a column direction u (x fwd, h up)."""
    return np.array([u[1], -u[0]])


def geometry() -> tuple[dict[str, np.ndarray | float], list[np.ndarray]]:
    """Model-file entries {path: value} (points in m, x fwd / h up) and the seat-facing
    back points (for the seat-back tangent)."""
    P: dict[str, np.ndarray] = {"l5_s1": np.array(L5_S1)}
    prev = "l5_s1"
    for name, ang, length in COLUMN:
        P[name] = P[prev] + length * up(ang)
        prev = name
    a = -NECK_TILT * DEG
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    for k, v in MORTENSEN.items():
        P[k] = P["c7_t1"] + R @ (np.array(v) / 1000)
    out: dict[str, np.ndarray | float] = {}
    for k in [c[0] for c in COLUMN] + list(MORTENSEN):
        out[f"joints.{k}.centre"] = P[k]
    head_cg = P["oc_c1"] + np.array([0.01638, 0.05965])  # Mortensen 2014 skull CoM
    out["bodies.head.cg"] = out["points.head_cg.at"] = head_cg
    out["points.oc.at"] = P["oc_c1"]
    out["points.head_top.at"] = P["oc_c1"] + np.array([0.025, 0.177])
    backs: list[np.ndarray] = []
    for name, lo, hi, m, depth, surfaces in SEGMENTS:
        u = P[hi] - P[lo]
        L = float(np.linalg.norm(u))
        na = anterior(u / L)
        out[f"bodies.{name}.cg"] = (P[lo] + P[hi]) / 2 + (depth / 2 - BACK_DEPTH) * na
        out[f"bodies.{name}.inertia"] = m * (L**2 + depth**2) / 12
        top, bottom = P[hi] - BACK_DEPTH * na, P[lo] - BACK_DEPTH * na
        mid = (top + bottom) / 2
        if surfaces:
            s_up, s_lo = surfaces
            out[f"contact_surfaces.{s_up}.top"], out[f"contact_surfaces.{s_up}.bottom"] = top, mid
            out[f"contact_surfaces.{s_lo}.top"], out[f"contact_surfaces.{s_lo}.bottom"] = mid, bottom
            backs += [top, mid, bottom]
    # TS5 (L4-S1 + pelvis): the top of its back surface follows the lumbar column
    u = P["l3_l4"] - P["l5_s1"]
    out["contact_surfaces.s5.top"] = P["l3_l4"] - BACK_DEPTH * anterior(u / np.linalg.norm(u))
    backs.append(out["contact_surfaces.s5.top"])
    # T1 spinous process (skin over it): 65 mm posterior, 15 mm inferior of C7-T1 along TS1
    u = P["c7_t1"] - P["t3"]
    u /= np.linalg.norm(u)
    out["points.t1sp.at"] = P["c7_t1"] - 0.015 * u - 0.065 * anterior(u)
    # arms (de Leva lengths, estimated angles), relative to C7-T1
    S = P["c7_t1"] + np.array([0.060, -0.062])
    E = S + 0.2817 * np.array([np.sin(15 * DEG), -np.cos(15 * DEG)])
    W = E + 0.2689 * np.array([np.cos(-10 * DEG), np.sin(-10 * DEG)])
    d = (W - E) / np.linalg.norm(W - E)
    out["joints.shoulder.centre"] = S
    out["joints.elbow.centre"] = E
    out["points.wrist.at"] = W
    out["points.hand_end.at"] = W + 0.0862 * d
    out["bodies.upper_arm.cg"] = S + 0.5772 * (E - S)
    out["bodies.forearm_hand.parts.forearm.cg"] = E + 0.4574 * (W - E)
    out["bodies.forearm_hand.parts.hand.cg"] = W + 0.79 * 0.0862 * d
    # neck vertebra CGs: midway between their joints, 8 mm anterior
    for i, n in enumerate(NECK_BODIES):
        lo, hi = P[NECK_JOINTS[i]], P[NECK_JOINTS[i + 1]]
        out[f"bodies.{n}.cg"] = (lo + hi) / 2 + 0.008 * anterior((hi - lo) / np.linalg.norm(hi - lo))
    return out, backs


def seat_back_point(backs: list[np.ndarray], normal_angle_deg: float) -> np.ndarray:
    """The back point a plane with this outward normal angle touches first (the plane
    through it is tangent to the back)."""
    n = np.array([np.cos(normal_angle_deg * DEG), np.sin(normal_angle_deg * DEG)])
    return min(backs, key=lambda p: float(p @ n))


def _toml_value(v: np.ndarray | float) -> str:
    if isinstance(v, np.ndarray):  # point: mm, SAE z down
        return f"[{v[0] * 1000:.1f}, {-v[1] * 1000:.1f}]"
    return f"{v:.4g}"


def set_entries(text: str, values: dict[str, str]) -> tuple[str, list[str]]:
    """Replace the ``value`` of ``{ value, unit, source }`` entries by dotted path (TOML
    text of the new value); returns the text and the paths not found."""
    text, missing = _set_fields(text, {path: {"value": literal(v)} for path, v in values.items()})
    return text, sorted(missing)


def _normal_angle(text: str) -> float:
    return float(tomllib.loads(text)["seat"]["planes"]["seat_back"]["normal_angle"]["value"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="update the first-estimate model and JARI environment files")
    args = ap.parse_args()
    entries, backs = geometry()
    values = {k: _toml_value(v) for k, v in entries.items()}
    for k, v in values.items():
        print(f"{k:42s} {v}")
    c7 = entries["joints.c7_t1.centre"]
    print(f"# hip-C7/T1 line: {np.degrees(np.arctan2(-c7[0], c7[1])):.1f} deg from vertical")
    if not args.write:
        return
    for f in MODEL_FILES:
        text, missing = set_entries(f.read_text(), values)
        if missing:
            raise SystemExit(f"{f.name}: entries not found: {missing}")
        f.write_text(text)
        print(f"wrote {f}")
    for f in ENV_FILES:
        text = f.read_text()
        p = seat_back_point(backs, _normal_angle(text))
        text, missing = set_entries(text, {"seat.planes.seat_back.point": _toml_value(p)})
        if missing:
            raise SystemExit(f"{f.name}: entries not found: {missing}")
        f.write_text(text)
        print(f"wrote {f} (seat back through {_toml_value(p)} mm)")


if __name__ == "__main__":
    main()
