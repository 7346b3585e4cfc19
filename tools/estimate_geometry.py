"""How the estimated reference geometry of bmh50m.toml was built (prints the numbers).

The UMTRI joint coordinates the paper used are not available as numbers, so the
reference (normal driving) posture is an estimate assembled from:
- a seated, C-shaped spine: the column angle from vertical (rearward +) decreases from
  the sacrum to T1 (posteriorly tilted pelvis, flattened lumbar spine, thoracic kyphosis),
  chosen so that the hip-to-C7/T1 line is ~25 deg from vertical (seed paper §3.1);
- vertebral-column segment lengths of a 50th-percentile male (estimate);
- the Mortensen 2014 neck joint spacing (literature-2 §1.3), tilted 15 deg forward;
- de Leva 1996 limb lengths and CoM fractions (literature-2 §3.1);
- torso-segment CG and inertia from a uniform-density box over each segment (seed §3.1).

Run ``python tools/estimate_geometry.py`` to print the coordinates (mm, SAE x forward,
z down, origin hip joint centre) written into the model file.
"""

from __future__ import annotations

import numpy as np

DEG = np.pi / 180


def up(angle_deg: float) -> np.ndarray:
    """Unit vector pointing up and rearward by angle_deg from vertical (x fwd, h up)."""
    return np.array([-np.sin(angle_deg * DEG), np.cos(angle_deg * DEG)])


def main() -> None:
    P: dict[str, np.ndarray] = {"hip": np.zeros(2)}
    P["l5_s1"] = np.array([-0.061, 0.079])
    # (name of upper joint, column angle from vertical [deg], length [m]) bottom to top
    column = [("l3_l4", 40.0, 0.075), ("t11_t12", 30.0, 0.127), ("t5", 20.0, 0.142),
              ("t3", 8.0, 0.043), ("c7_t1", 0.0, 0.059)]
    prev = "l5_s1"
    for name, ang, length in column:
        P[name] = P[prev] + length * up(ang)
        prev = name
    mort = {"c6_c7": (7.0, 19.7), "c5_c6": (7.5, 34.8), "c4_c5": (10.5, 51.8), "c3_c4": (13.0, 71.6),
            "c2_c3": (13.6, 87.0), "c1_c2": (15.2, 122.5), "oc_c1": (16.2, 134.9)}
    a = -15 * DEG
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    for k, v in mort.items():
        P[k] = P["c7_t1"] + R @ (np.array(v) / 1000)
    P["head_cg"] = P["oc_c1"] + np.array([0.01638, 0.05965])
    P["head_top"] = P["oc_c1"] + np.array([0.025, 0.177])
    sb = 0.060  # spine joint line to back surface [m]

    def show(name: str, p: np.ndarray) -> None:
        print(f"{name:22s} [{p[0] * 1000:7.1f}, {-p[1] * 1000:7.1f}]")

    print("# joint centres")
    for k in ["l3_l4", "t11_t12", "t5", "t3", "c7_t1", *mort]:
        show(k, P[k])
    print("# torso segments: cg, inertia (uniform box L x D), back surface top/bottom")
    segs = [("ts4", "l3_l4", "t11_t12", 8.365, 0.21), ("ts3", "t11_t12", "t5", 10.2, 0.22),
            ("ts2", "t5", "t3", 2.3, 0.18), ("ts1", "t3", "c7_t1", 2.6, 0.15)]
    back = {}
    for name, lo, hi, m, depth in segs:
        u = P[hi] - P[lo]
        L = np.linalg.norm(u)
        u /= L
        na = np.array([u[1], -u[0]])  # anterior normal
        cg = (P[lo] + P[hi]) / 2 + (depth / 2 - sb) * na
        inertia = m * (L**2 + depth**2) / 12
        show(f"{name} cg", cg)
        print(f"{name} inertia {inertia:.5f} (L = {L * 1000:.1f} mm, D = {depth * 1000:.0f} mm)")
        back[name] = (P[hi] - sb * na, P[lo] - sb * na)
        show(f"{name} back top", back[name][0])
        show(f"{name} back mid", (back[name][0] + back[name][1]) / 2)
        show(f"{name} back bottom", back[name][1])
    # TS5 (L4-S1 + pelvis): back of the lumbar segment, sacrum, buttocks
    u = P["l3_l4"] - P["l5_s1"]
    u /= np.linalg.norm(u)
    na = np.array([u[1], -u[0]])
    show("ts5 back top (L3-L4)", P["l3_l4"] - sb * na)
    show("ts5 sacrum", P["l5_s1"] - (sb + 0.02) * na)
    # T1 spinous process: 65 mm posterior, 15 mm inferior of C7-T1 along TS1
    u = P["c7_t1"] - P["t3"]
    u /= np.linalg.norm(u)
    na = np.array([u[1], -u[0]])
    show("t1sp", P["c7_t1"] - 0.015 * u - 0.065 * na)
    show("shoulder", P["c7_t1"] + np.array([0.060, -0.062]))
    for k in ["oc_c1", "head_cg", "head_top"]:
        show(k, P[k])
    # neck vertebra CGs: midway between their joints, 8 mm anterior
    order = ["c7_t1", "c6_c7", "c5_c6", "c4_c5", "c3_c4", "c2_c3", "c1_c2", "oc_c1"]
    for i, n in enumerate(["c7", "c6", "c5", "c4", "c3", "c2", "c1"]):
        lo, hi = P[order[i]], P[order[i + 1]]
        u = (hi - lo) / np.linalg.norm(hi - lo)
        show(f"{n} cg", (lo + hi) / 2 + 0.008 * np.array([u[1], -u[0]]))
    S = P["c7_t1"] + np.array([0.060, -0.062])
    E = S + 0.2817 * np.array([np.sin(15 * DEG), -np.cos(15 * DEG)])
    W = E + 0.2689 * np.array([np.cos(-10 * DEG), np.sin(-10 * DEG)])
    show("elbow", E)
    show("wrist", W)
    show("hand_end", W + 0.0862 * (W - E) / np.linalg.norm(W - E))
    show("upper_arm cg", S + 0.5772 * (E - S))
    show("forearm cg", E + 0.4574 * (W - E))
    show("hand cg", W + 0.79 * 0.0862 * (W - E) / np.linalg.norm(W - E))


if __name__ == "__main__":
    main()
