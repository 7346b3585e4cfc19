"""Component validation: the model's joint laws against published segment tests.

Segment moment-angle (:func:`segment_comparison`)
-------------------------------------------------
Each joint law's static curve (:func:`bmh.laws.joint_static_torque` with the model's
parameters) against the in-vitro moment-rotation data of the matching spine segments
(``src/bmh/data/experiments/``, README there: provenance and licence):

- cervical: Panjabi et al. 2001 (C0-C1 ... C6-C7, to 1 N m) and Nightingale et al. 2007
  (O-C2, C4-C5, C6-C7, to 3.5 N m). OC-C1 + C1-C2 in series are compared with
  Nightingale's O-C2. No C7-T1 data: C6-C7 stands in (marked ``proxy``).
- lumbar: the model has one joint (L3-L4) between T12 and S1 (TS4 = T12-L3 and TS5 = L4-S1
  are rigid), so it is compared with the whole T12-L5 of Demetropoulos et al. 1998
  (flexion curves; their extension moments are doubtful, see the data README) and with
  Yamamoto et al. 1989's L1-L2 ... L4-L5 in series (rotations added at equal moment).
- thoracic: no flexion-extension data; T3, T5 and T11-T12 keep the paper's Table 3 ROMs
  and Table 5 stiffnesses and are not compared.

The model curve is the joint law as the simulation uses it: the static torque
``bmh.laws.joint_torque(code, e, row)`` (the BMH law: ``joint_static_torque``) minus the constant posture *tone* solved at the initial
equilibrium (``bmh.core.assemble.equilibrate``), with the deflection e measured from the
initial posture. Its unloaded position is e0 with ``joint_static_torque(e0) = tone``; the
curve is drawn relative to e0 (as the data are relative to the specimen's unloaded
position), so the end stops sit at ``rom - e0``. The data are moment-controlled, so the
difference is taken in rotation at the data's moments: RMS over the data points of
``theta_model(M) - theta_data(M)`` [deg].

Physiological per-level stiffness bounds (:func:`physiological_stiffness_bounds`)
-------------------------------------------------------------------------------
From each level's data (every source and both directions):

- lower = the smallest secant stiffness ``|M_max| / |theta(M_max)|`` (rotation from the
  unloaded neutral position, neutral zone included): the most compliant reading of the
  ligamentous segment. In vivo the neck cannot be more compliant than its ligaments.
- upper = ``IN_VIVO_FACTOR`` x the largest end tangent (slope between the last data point
  at or below half the largest moment and the largest moment): the stiffest part of the in-vitro curve,
  times a factor for the passive muscles and resting tone the in-vitro specimens lack.

``IN_VIVO_FACTOR = 2`` (estimate, reasoned): in vitro the muscles are removed; a relaxed
volunteer adds their passive stiffness and the resting tone. In the JARI volunteer series
tensing the neck muscles before the impact did not change the head-neck-torso kinematics
(Ono et al. 1997, Stapp, SAE 973340), so before the reflex the muscles add to the ligaments
something of their order, not a multiple of it: a factor 2 on the stiffest in-vitro value.
The active muscle response after the EMG onsets (59-120 ms after impact: Magnusson et al.
1999, Eur Spine J 8:118; Szabo & Welcher 1996, SAE 962432) acts through the model's time-
varying damping (seed paper §3.3), not through the stiffness.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# the head-neck pieces the summary schema, the calibration and the study fast path share live
# one layer down (bmh.head_neck); re-exported here under their old names
from bmh.head_neck import EXPERIMENTS as EXPERIMENTS
from bmh.head_neck import STEMPER_ATTRIBUTION as STEMPER_ATTRIBUTION
from bmh.head_neck import STEMPER_QUANTITIES as STEMPER_QUANTITIES
from bmh.head_neck import experiment_rows as _rows
from bmh.head_neck import head_neck_overrides as head_neck_overrides
from bmh.head_neck import stemper_corridors as stemper_corridors
from bmh.head_neck import stemper_key as stemper_key
from bmh.head_neck import stemper_model_curve as _model_curve
from bmh.head_neck import stemper_scores as stemper_scores
from bmh.head_neck import stemper_summary as stemper_summary
from bmh.laws import JL_HI, JL_K, JL_KEND, JL_KHARD, JL_LO, JOINT_BMH, joint_torque

#: in-vitro -> in-vivo factor on the upper stiffness bound (module docstring)
IN_VIVO_FACTOR = 2.0

#: model joint -> spine level of the data (proxy levels marked)
JOINT_LEVEL = {
    "oc_c1": "C0-C1", "c1_c2": "C1-C2", "c2_c3": "C2-C3", "c3_c4": "C3-C4", "c4_c5": "C4-C5",
    "c5_c6": "C5-C6", "c6_c7": "C6-C7", "c7_t1": "C6-C7",
}
PROXY_JOINTS = {"c7_t1": "no C7-T1 data: C6-C7 stands in"}

ATTRIBUTION = ("Data: Panjabi et al. 2001, Nightingale et al. 2007, Yamamoto et al. 1989, "
               "Demetropoulos et al. 1998, digitised by the SAFER HBM validation catalogue "
               "(github.com/saferhbm/validation, Apache-2.0)")


@dataclass(frozen=True)
class SegmentCurve:
    source: str  # "Panjabi2001", ...
    level: str  # "C4-C5", "T12-L5", "L1-L5 (series)"
    direction: str  # "flexion" | "extension"
    curve: str  # "mean", "1", ...
    moment_nm: np.ndarray  # flexion +
    rotation_deg: np.ndarray  # flexion +

    @property
    def label(self) -> str:
        c = "" if self.curve in ("mean", "") else f" #{self.curve}"
        return f"{self.source} {self.level} {self.direction}{c}"


def _curves(rows, source, key_level, key_curve=None, only_curve=None) -> list[SegmentCurve]:
    groups: dict[tuple[str, str, str], list[tuple[float, float]]] = {}
    for r in rows:
        cv = r[key_curve] if key_curve else ""
        if only_curve is not None and cv != only_curve:
            continue
        groups.setdefault((r[key_level], r["direction"], cv), []).append(
            (float(r["moment_Nm"]), float(r["rotation_deg"])))
    out = []
    for (lvl, d, cv), pts in groups.items():
        a = np.array(pts)
        out.append(SegmentCurve(source, lvl, d, cv or "mean", a[:, 0], a[:, 1]))
    return out


def load_segment_data() -> list[SegmentCurve]:
    """All spine moment-rotation curves of ``data/experiments`` (flexion +)."""
    curves = _curves(_rows("panjabi2001_cervical_flexion_extension.csv"), "Panjabi2001", "level")
    # Panjabi: the two zero-load points belong to both sides' curves (neutral-zone ends);
    # each side keeps its own zero-load point (its rotation is the neutral zone)
    curves += _curves(_rows("nightingale2007_cervical_flexion_extension.csv"), "Nightingale2007", "level",
                      "curve", only_curve="mean")
    curves += _curves(_rows("yamamoto1989_lumbar_flexion_extension.csv"), "Yamamoto1989", "level")
    curves += _curves(_rows("demetropoulos1998_lumbar_T12-L5_flexion_extension.csv"), "Demetropoulos1998",
                      "segment", "curve_id")
    # Yamamoto L1-L2 .. L4-L5 in series (the model's one lumbar joint L3-L4 between the
    # rigid TS4 = T12-L3 and TS5 = L4-S1): rotations added at equal moment
    for d in ("flexion", "extension"):
        parts = [c for c in curves if c.source == "Yamamoto1989" and c.direction == d
                 and c.level in ("L1-L2", "L2-L3", "L3-L4", "L4-L5")]
        if len(parts) == 4:
            m = parts[0].moment_nm
            rot = np.sum([p.rotation_deg for p in parts], axis=0)  # ((a + b) + c) + d, as sum()
            curves.append(SegmentCurve("Yamamoto1989", "L1-L5 (series)", d, "mean", m, rot))
    return curves


def _secant_and_tangent(c: SegmentCurve) -> tuple[float, float]:
    """Secant stiffness at the largest |moment| from the unloaded neutral (neutral zone
    included), and the end tangent (from the last point at or below half that moment)
    [N m/deg]."""
    m, r = np.abs(c.moment_nm), np.abs(c.rotation_deg)
    order = np.argsort(m)
    m, r = m[order], r[order]
    k_max = int(np.argmax(m))
    sec = m[k_max] / r[k_max]
    below = np.flatnonzero(m[:k_max] <= m[k_max] / 2)
    j = int(below[-1]) if below.size else 0
    dr = r[k_max] - r[j]
    tan = (m[k_max] - m[j]) / dr if dr > 1e-9 else math.inf
    return float(sec), float(tan)


def physiological_stiffness_bounds(curves: Sequence[SegmentCurve] | None = None, *,
                                   factor: float = IN_VIVO_FACTOR) -> dict[str, dict[str, Any]]:
    """Per cervical level (C0-C1 ... C6-C7): in-vivo stiffness bounds [N m/rad] from the
    in-vitro data (module docstring), with the contributing values."""
    curves = load_segment_data() if curves is None else curves
    out: dict[str, dict[str, Any]] = {}
    for lvl in sorted({v for v in JOINT_LEVEL.values()}):
        cs = [c for c in curves if c.level == lvl]
        vals = [(c.label, *_secant_and_tangent(c)) for c in cs]
        finite_tan = [t for _, _, t in vals if math.isfinite(t)]
        lo = min(s for _, s, _ in vals)
        hi_vitro = max(finite_tan)
        out[lvl] = {
            "lower_nm_per_rad": lo * 180.0 / math.pi,
            "upper_nm_per_rad": factor * hi_vitro * 180.0 / math.pi,
            "lower_nm_per_deg": lo, "upper_nm_per_deg": factor * hi_vitro,
            "in_vitro_max_tangent_nm_per_deg": hi_vitro, "factor": factor,
            "curves": [{"curve": lab, "secant_nm_per_deg": s, "end_tangent_nm_per_deg": t} for lab, s, t in vals],
        }
    return out


# ------------------------------------------------------------------ model side
def joint_laws(model: str | Path = "bmh50m", environment: str | Path = "jari", *,
               overrides: Mapping[str, Any] | None = None) -> dict[str, dict[str, Any]]:
    """Per joint: the static-law parameters (SI) and the posture tone of the initial
    equilibrium in ``environment`` [N m], with e0 (unloaded deflection) [rad]."""
    from bmh.core import assemble
    from bmh.core import dynamics as dyn
    from bmh.model import load_case

    mspec, espec = load_case(model, environment, overrides=overrides)
    cm = assemble.equilibrate(assemble.build(mspec, espec))
    out: dict[str, dict[str, Any]] = {}
    for i, j in enumerate(mspec.joints, start=1):
        tone = float(cm.jl[i, dyn.JL_TONE])
        law = {"k": j.stiffness, "lo": j.rom[0], "hi": j.rom[1], "kend": j.end_stiffness,
               "khard": j.end_hardening, "tone_nm": tone,
               "code": int(cm.joints.code[i]), "row": np.array(cm.jl[i], dtype=float)}
        law["e0_rad"] = _invert(law, tone, 0.0)
        out[j.name] = law
    return out


def _tau(law: Mapping[str, Any], e: np.ndarray) -> np.ndarray:
    """The joint law's static torque as the core evaluates it (bmh.laws.joint_torque)."""
    row = law.get("row")
    if row is None:  # a law given by its BMH parameters only
        row = np.zeros(max(JL_K, JL_LO, JL_HI, JL_KEND, JL_KHARD) + 1)
        row[JL_K], row[JL_LO], row[JL_HI], row[JL_KEND], row[JL_KHARD] = (
            law["k"], law["lo"], law["hi"], law["kend"], law["khard"])
    code = int(law.get("code", JOINT_BMH))
    rows = np.asarray(row, dtype=float).reshape(1, -1)
    return np.array([joint_torque(code, float(x), rows, 0, 0.0) for x in np.atleast_1d(e)])


_GRID = np.radians(np.linspace(-90.0, 90.0, 7201))


def _invert(law: Mapping[str, Any], torque: float, _e0: float) -> float:
    """Deflection e with joint_static_torque(e) = torque (the law is strictly increasing)."""
    tau = _tau(law, _GRID)
    return float(np.interp(torque, tau, _GRID))


def model_rotation_deg(laws: Sequence[Mapping[str, Any]], moment_nm: np.ndarray) -> np.ndarray:
    """Rotation [deg, flexion +] of the joints in series under a pure applied moment
    [N m, flexion +], each from its unloaded position e0 (tone included)."""
    m = np.asarray(moment_nm, dtype=float)
    total = np.zeros_like(m)
    for law in laws:
        tau = _tau(law, _GRID)
        t0 = float(np.interp(law["e0_rad"], _GRID, tau))
        # flexion moment M turns the child forward: phi = -theta; resisting R(phi) = -M
        phi = np.interp(t0 - m, tau, _GRID) - law["e0_rad"]
        total += -np.degrees(phi)
    return total


def model_moment_nm(laws: Sequence[Mapping[str, Any]], rotation_deg: np.ndarray) -> np.ndarray:
    """Inverse of :func:`model_rotation_deg` (numerically, on a moment grid)."""
    mg = np.linspace(-400.0, 400.0, 16001)
    rg = model_rotation_deg(laws, mg)
    return np.interp(np.asarray(rotation_deg, dtype=float), rg, mg)


# ------------------------------------------------------------------ comparison
def _comparisons(curves: Sequence[SegmentCurve]) -> list[tuple[tuple[str, ...], SegmentCurve, str]]:
    out: list[tuple[tuple[str, ...], SegmentCurve, str]] = []
    for joint, lvl in JOINT_LEVEL.items():
        for c in curves:
            if c.level == lvl:
                out.append(((joint,), c, PROXY_JOINTS.get(joint, "")))
    for c in curves:
        if c.level == "C0-C2":
            out.append((("oc_c1", "c1_c2"), c, "two model joints in series"))
        if c.source == "Yamamoto1989" and c.level == "L1-L5 (series)":
            out.append((("l3_l4",), c, "one model joint for L1-L5 (TS4, TS5 rigid); L1-L2..L4-L5 in series"))
        if c.source == "Demetropoulos1998" and c.direction == "flexion":
            out.append((("l3_l4",), c, "one model joint for T12-L5 (TS4, TS5 rigid)"))
    return out


def segment_comparison(model: str | Path = "bmh50m", environment: str | Path = "jari", *,
                       overrides: Mapping[str, Any] | None = None, factor: float = IN_VIVO_FACTOR) -> dict[str, Any]:
    """Model joint laws vs segment data: per comparison the RMS rotation difference, per
    cervical joint the stiffness vs its physiological bounds. See module docstring."""
    curves = load_segment_data()
    laws = joint_laws(model, environment, overrides=overrides)
    bounds = physiological_stiffness_bounds(curves, factor=factor)
    rows = []
    for joints, c, note in _comparisons(curves):
        th = model_rotation_deg([laws[j] for j in joints], c.moment_nm)
        err = th - c.rotation_deg
        rows.append({"joints": list(joints), "data": c.label, "source": c.source, "level": c.level,
                     "direction": c.direction, "note": note, "points": int(c.moment_nm.size),
                     "max_moment_nm": float(np.max(np.abs(c.moment_nm))),
                     "data_rotation_at_max_deg": float(c.rotation_deg[np.argmax(np.abs(c.moment_nm))]),
                     "model_rotation_at_max_deg": float(th[np.argmax(np.abs(c.moment_nm))]),
                     "rms_rotation_deg": float(np.sqrt(np.mean(err ** 2)))})
    stiff = []
    for joint, lvl in JOINT_LEVEL.items():
        b = bounds[lvl]
        k = laws[joint]["k"]
        stiff.append({"joint": joint, "level": lvl, "note": PROXY_JOINTS.get(joint, ""),
                      "stiffness_nm_per_rad": k, "stiffness_nm_per_deg": k * math.pi / 180.0,
                      "lower_nm_per_rad": b["lower_nm_per_rad"], "upper_nm_per_rad": b["upper_nm_per_rad"],
                      "ratio_to_upper": k / b["upper_nm_per_rad"],
                      "within": b["lower_nm_per_rad"] <= k <= b["upper_nm_per_rad"],
                      "end_stiffness_nm_per_rad": laws[joint]["kend"],
                      "end_stop_stiffer_than_joint": laws[joint]["kend"] >= k,
                      "tone_nm": laws[joint]["tone_nm"], "e0_deg": math.degrees(laws[joint]["e0_rad"])})
    return {"rows": rows, "stiffness": stiff, "bounds": bounds, "factor": factor, "laws": laws,
            "attribution": ATTRIBUTION, "model": str(model), "environment": str(environment)}


def write_segment_plot(result: Mapping[str, Any], path: str | Path) -> Path:
    """One panel per compared joint (group): data curves and the model's static curve."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    curves = {c.label: c for c in load_segment_data()}
    groups: dict[tuple[str, ...], list[dict]] = {}
    for r in result["rows"]:
        groups.setdefault(tuple(r["joints"]), []).append(r)
    n = len(groups)
    ncol = 4
    nrow = math.ceil(n / ncol)
    fig = Figure(figsize=(4.0 * ncol, 3.3 * nrow), dpi=100)
    FigureCanvasAgg(fig)
    laws = result["laws"]
    for i, (joints, rs) in enumerate(groups.items()):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        mmax = max(r["max_moment_nm"] for r in rs)
        rmax = max(abs(curves[r["data"]].rotation_deg).max() for r in rs)
        for r in rs:
            c = curves[r["data"]]
            order = np.argsort(c.moment_nm)
            ax.plot(c.rotation_deg[order], c.moment_nm[order], "o-", ms=2.5, lw=1.0,
                    label=f"{r['data']} (RMS {r['rms_rotation_deg']:.1f} deg)")
        mg = np.linspace(-1.1 * mmax, 1.1 * mmax, 401)
        ax.plot(model_rotation_deg([laws[j] for j in joints], mg), mg, "k-", lw=2.0,
                label="model " + "+".join(joints))
        ax.set_xlim(-1.2 * rmax, 1.2 * rmax)
        ax.set_ylim(-1.2 * mmax, 1.2 * mmax)
        ax.axhline(0, color="0.8", lw=0.5)
        ax.axvline(0, color="0.8", lw=0.5)
        ax.set_title(" + ".join(joints), fontsize=9)
        ax.set_xlabel("rotation [deg] (flexion +)", fontsize=8)
        ax.set_ylabel("moment [N m] (flexion +)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=5.5, loc="best")
    fig.suptitle(f"Joint laws of {result['model']} vs segment data. {ATTRIBUTION}", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


# ------------------------------------------------------------------ the suite
def component_suite(model: str | Path = "bmh50m", environment: str | Path = "jari", *,
                    overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Every component case of ``bmh validate --suite components``: the segment
    moment-angle comparison and (when the model has a head-neck variant) the Stemper 2004
    head-neck case."""
    seg = segment_comparison(model, environment, overrides=overrides)
    try:
        hn = head_neck_overrides(model, overrides=overrides)
    except KeyError as exc:  # a model without the BMH neck joints: no head-neck case
        return {"segments": seg, "stemper": None, "stemper_skipped": f"model has no neck joint {exc}"}
    return {"segments": seg, "stemper": stemper_case(overrides=hn)}


def _md_table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_component_suite(result: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """``components.md``, ``components.json``, ``segments.png`` (+ Stemper plots)."""
    import json

    from bmh.fsutil import json_safe

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seg = result["segments"]
    files = [write_segment_plot(seg, out / "segments.png")]
    st_rows = [[s["joint"], s["level"] + (" (proxy)" if s["note"] else ""), f"{s['stiffness_nm_per_rad']:.1f}",
                f"{s['stiffness_nm_per_deg']:.2f}", f"{s['lower_nm_per_rad']:.1f} - {s['upper_nm_per_rad']:.1f}",
                f"{s['ratio_to_upper']:.2f}", "yes" if s["within"] else "**NO**",
                f"{s['end_stiffness_nm_per_rad']:.0f}", "yes" if s["end_stop_stiffer_than_joint"] else "**NO**"]
               for s in seg["stiffness"]]
    cmp_rows = [["+".join(r["joints"]), r["data"], r["note"], f"{r['max_moment_nm']:.2f}",
                 f"{r['data_rotation_at_max_deg']:.2f}", f"{r['model_rotation_at_max_deg']:.2f}",
                 f"{r['rms_rotation_deg']:.2f}"] for r in seg["rows"]]
    text = [f"# Component validation: {seg['model']}\n",
            "## Segment moment-angle\n",
            ("Each joint law's static curve (tone and posture offset included, see "
             "`bmh.validation.components`) against in-vitro segment data. RMS = root mean square of the "
             "model's minus the data's rotation at the data's moments.\n"),
            _md_table(["model joint(s)", "data", "note", "max |M| [N m]", "data rotation [deg]",
                       "model rotation [deg]", "RMS [deg]"], cmp_rows),
            "\n![segments](segments.png)\n",
            f"\n### Cervical stiffness vs physiological bounds (in-vivo factor {seg['factor']:g})\n",
            _md_table(["joint", "level", "k [N m/rad]", "k [N m/deg]", "bounds [N m/rad]", "k / upper",
                       "within", "end stop [N m/rad]", "end stop >= k"], st_rows),
            f"\n{seg['attribution']}.\n"]
    st = result.get("stemper")
    if st is not None:
        files += write_stemper(st, out)
        text.append(stemper_md(st))
    md = out / "components.md"
    md.write_text("\n".join(text))
    js = out / "components.json"
    slim = {"segments": {k: v for k, v in seg.items() if k != "laws"},
            "stemper": None if st is None else {k: v for k, v in st.items() if k not in ("result", "corridors")}}
    js.write_text(json.dumps(json_safe(slim), indent=2) + "\n")
    return [md, js, *files]


# ------------------------------------------------------------------ Stemper 2004 head-neck
#: corridor quantity -> (model channel or joint, scale to the corridor unit)
def stemper_case(model: str | Path = "head_neck", environment: str | Path = "head_neck", *,
                 overrides: Mapping[str, Any] | None = None, pulse: Any = None) -> dict[str, Any]:
    """Run the head-neck case (fixed T1, the 2.6 m/s pulse) and rate it against the
    Stemper 2004 corridors (:func:`stemper_scores`)."""
    from bmh.run import simulate

    res = simulate(model, environment, overrides=overrides, pulse=pulse, criteria=False)
    cor = stemper_corridors()
    return {"model": str(model), "environment": str(environment), "scores": stemper_scores(res.responses, cor),
            "pulse": res.summary["pulse"], "attribution": STEMPER_ATTRIBUTION, "result": res, "corridors": cor}


def write_stemper(st: Mapping[str, Any], out: Path) -> list[Path]:
    """``stemper2004.png``: model vs corridor for every quantity."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ds = st["result"].responses
    cor = st["corridors"]
    qs = [q for q in STEMPER_QUANTITIES if q in cor]
    ncol = 4
    nrow = math.ceil(len(qs) / ncol)
    fig = Figure(figsize=(4.0 * ncol, 3.2 * nrow), dpi=100)
    FigureCanvasAgg(fig)
    t = ds["time_s"].values
    for i, q in enumerate(qs):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        c = cor[q]
        what, scale = STEMPER_QUANTITIES[q]
        ax.fill_between(c["time_s"] * 1e3, c["lower"], c["upper"], color="0.85", label="Stemper 2004 corridor")
        ax.plot(c["time_s"] * 1e3, c["mean"], "k--", lw=1.0, label="corridor mean")
        ax.plot(t * 1e3, _model_curve(ds, what, scale), "C3-", lw=1.8, label=f"{st['model']}")
        sc = st["scores"][q]
        unit = "mm" if "retraction" in q else "deg"
        ax.set_title(f"{q} [{unit}]: ISO 18571 {sc['iso18571']:.2f}, inside {100 * sc['inside_fraction']:.0f} %", fontsize=8)
        ax.set_xlabel("time [ms]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    fig.suptitle(f"Head-neck on a fixed T1, 2.6 m/s pulse (+ = extension; retraction < 0 = head rearward). "
                 f"{STEMPER_ATTRIBUTION}", fontsize=7)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    path = out / "stemper2004.png"
    fig.savefig(path)
    return [path]


def stemper_md(st: Mapping[str, Any]) -> str:
    rows = [[q, sc["model_channel"], f"{sc['iso18571']:.3f}", f"{sc['corridor']:.2f}", f"{sc['phase']:.2f}",
             f"{sc['magnitude']:.2f}", f"{sc['slope']:.2f}", f"{100 * sc['inside_fraction']:.0f} %",
             f"{sc['model_peak']:.1f}", f"{sc['corridor_mean_peak']:.1f}"] for q, sc in st["scores"].items()]
    return ("\n## Stemper 2004 head-neck (fixed T1, 2.6 m/s pulse)\n\n"
            f"Model `{st['model']}` in `{st['environment']}` (pulse dV {st['pulse']['delta_v_kmh'] / 3.6:.3f} m/s). "
            "ISO/TS 18571 against the corridor mean (mean of the lower and upper bounds) over the corridor's "
            "time span; inside = fraction of the corridor's 1 ms samples with the model between the bounds.\n\n"
            + _md_table(["quantity", "model channel", "ISO 18571", "corridor", "phase", "magnitude", "slope",
                         "inside", "model peak", "corridor-mean peak"], rows)
            + f"\n![stemper](stemper2004.png)\n\n{STEMPER_ATTRIBUTION}.\n")
