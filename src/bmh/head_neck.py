"""The head-neck component case's shared pieces: the Stemper et al. (2004) corridors, the
``stemper`` block of a run summary rated against them, and the overrides that give the
``head_neck`` model the neck of an occupant model.

They live below :mod:`bmh.validation` because the summary schema (:mod:`bmh.summary_schema`),
the calibration (:mod:`bmh.calibration`) and the case pipeline (:mod:`bmh.case`)
use them too; :mod:`bmh.validation.components` re-exports every name (its component suite
runs the case and writes the plots).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

#: package folder of the digitised experiments (README there: provenance and licence)
EXPERIMENTS = "data/experiments"


def experiment_rows(name: str) -> list[dict[str, str]]:
    """The rows of the experiments CSV ``name`` (``src/bmh/data/experiments/``)."""
    path = resources.files("bmh") / EXPERIMENTS / name
    # the csv module wants the text untranslated (newline=""), which Traversable.open does not take
    return list(csv.DictReader(io.StringIO(path.read_bytes().decode("utf-8"), newline="")))


def head_neck_overrides(model: str | Path = "bmh50m", *, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Overrides that give the ``head_neck`` model the neck of ``model``: stiffness, ROM and
    end stop of C2-C3 (for all lower levels, ``neck_defaults``) and of OC-C1 and C1-C2, and
    the passive damping level ``damping_a`` held constant (a PMHS neck has no muscle
    response). File units (N m/rad, deg, N m s/rad)."""
    from bmh.model import load_model

    m = load_model(model, overrides={k: v for k, v in (overrides or {}).items()
                                     if not k.startswith(("seat.", "pulse.", "contacts.", "posture.", "frames.", "simulation."))}
                   or None)
    out: dict[str, Any] = {}
    for prefix, jname in (("neck_defaults", "c2_c3"), ("joints.c1_c2", "c1_c2"), ("joints.oc_c1", "oc_c1")):
        j = m.joint(jname)
        out[f"{prefix}.stiffness"] = j.stiffness
        if prefix == "neck_defaults":
            out[f"{prefix}.rom"] = [math.degrees(j.rom[0]), math.degrees(j.rom[1])]
            out[f"{prefix}.end_stiffness"] = j.end_stiffness
            out[f"{prefix}.end_hardening"] = j.end_hardening
        for k in ("damping_a", "damping_b", "damping_c"):
            out[f"{prefix}.{k}"] = j.damping[0]
    return out


STEMPER_QUANTITIES = {
    "head-T1_angle": ("head_rel_t1_rot_deg", 1.0),
    "head-T1_retraction": ("head_cg_rel_t1_x_m", 1e3),
    "C2-C3_angle": ("joint:c2_c3", 1.0), "C3-C4_angle": ("joint:c3_c4", 1.0),
    "C4-C5_angle": ("joint:c4_c5", 1.0), "C5-C6_angle": ("joint:c5_c6", 1.0),
    "C6-C7_angle": ("joint:c6_c7", 1.0),
}
STEMPER_ATTRIBUTION = ("Corridors and T1 pulse: Stemper, Yoganandan, Pintar, AAAM 48 (2004) 149, digitised by the "
                       "SAFER HBM validation catalogue (github.com/saferhbm/validation, Apache-2.0)")


def stemper_corridors(source: str = "Stemper2004") -> dict[str, dict[str, np.ndarray]]:
    """``{quantity: {"time_s", "lower", "upper", "mean" (= (lower + upper) / 2)}}`` of the
    2.6 m/s corridors (corridor unit: deg, mm)."""
    groups: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for r in experiment_rows("stemper2004_2p6_corridors.csv"):
        if r["source"] == source:
            groups.setdefault((r["quantity"], r["bound"]), []).append((float(r["time_s"]), float(r["value"])))
    out = {}
    for q in sorted({q for q, _ in groups}):
        lo = np.array(sorted(groups[(q, "lower")]))
        hi = np.array(sorted(groups[(q, "upper")]))
        t = lo[:, 0]
        up = np.interp(t, hi[:, 0], hi[:, 1])
        out[q] = {"time_s": t, "lower": lo[:, 1], "upper": up, "mean": 0.5 * (lo[:, 1] + up)}
    return out


def stemper_model_curve(ds: Any, what: str, scale: float) -> np.ndarray:
    """The model channel of a corridor quantity (``STEMPER_QUANTITIES``: name, scale to the corridor unit)."""
    if what.startswith("joint:"):
        return ds["joint_deflection_deg"].sel(joint=what[6:]).values * scale
    return ds[what].values * scale


def stemper_scores(ds: Any, corridors: Mapping[str, Mapping[str, np.ndarray]] | None = None) -> dict[str, dict[str, Any]]:
    """Per corridor quantity: ISO/TS 18571 rating of the model against the corridor mean
    (over the corridor's time span) and the fraction of corridor samples with the model
    inside [lower, upper]."""
    from bmh.rating import iso18571

    corridors = stemper_corridors() if corridors is None else corridors
    t_model = ds["time_s"].values
    out = {}
    for q, (what, scale) in STEMPER_QUANTITIES.items():
        if q not in corridors:
            continue
        c = corridors[q]
        y = np.interp(c["time_s"], t_model, stemper_model_curve(ds, what, scale))
        inside = (y >= c["lower"]) & (y <= c["upper"])
        r = iso18571(c["time_s"], c["mean"], y)
        out[q] = {"iso18571": float(r.overall), "corridor": float(r.corridor), "phase": float(r.phase),
                  "magnitude": float(r.magnitude), "slope": float(r.slope),
                  "inside_fraction": float(inside.mean()), "model_channel": what,
                  "t_end_s": float(c["time_s"][-1]),
                  "model_peak": float(y[np.argmax(np.abs(y))]), "corridor_mean_peak": float(c["mean"][np.argmax(np.abs(c["mean"]))])}
    return out


def stemper_key(quantity: str) -> str:
    """The summary key of a Stemper corridor quantity: ``"head-T1_angle"`` -> ``"head_t1_angle"``."""
    return quantity.lower().replace("-", "_")


def stemper_summary(ds: Any) -> dict[str, dict[str, float]]:
    """summary ``stemper``: per corridor quantity (:func:`stemper_key`) the ISO/TS 18571
    rating against the corridor mean, the fraction inside the corridor and the peaks (what
    a targets file may name: ``stemper.head_t1_angle.iso18571``, ...)."""
    keep = ("iso18571", "inside_fraction", "model_peak", "corridor_mean_peak")
    return {stemper_key(q): {k: v[k] for k in keep} for q, v in stemper_scores(ds).items()}
