"""Validation checks: the end-stop excursions of the high-severity run and the parameter
listing by source class (pure functions of a run or of the model files; no rendering).
Reasoning behind the margin: ``docs/validation.md``."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bmh.errors import SimulationError
from bmh.model.quantities import SOURCE_CLASSES

__all__ = ["DEFAULT_END_STOP_MARGIN_DEG", "SOURCE_CLASSES", "end_stop_excursions", "high_severity",
           "parameter_listing"]

DEFAULT_END_STOP_MARGIN_DEG = 5.0
"""Largest allowed rotation of a joint beyond its ROM limit in the high-severity run [deg].

Reasoning (``docs/validation.md``): an end stop that works lets the joint run a few degrees
past its limit while the torque rises steeply -- the neck stops are estimated to reach the
paper's 150 N m (SEED §3.3) within about 3 deg past the ROM limit -- so 5 deg leaves room for
the stop's own compliance. More than 5 deg past the limit is more than the whole equivalent ROM
of T3 or T5 (4.3 deg, 4 deg; SEED Table 3), 40 % of a neck joint's extension range
(12.5 deg) and a fifth of the widest torso range (T11-T12, 24 deg): the joint is no longer
held by its stop, it has bottomed out.
"""

"""Source classes of the model files (``docs/model.md``), in report order."""


def end_stop_excursions(ds: Any, margin_deg: float, joints: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Largest rotation of each joint beyond its ROM limits.

    Parameters
    ----------
    ds : xarray.Dataset
        Responses with ``joint_deflection_deg(time_s, joint)``, ``joint_rom_lower_deg(joint)``
        and ``joint_rom_upper_deg(joint)``.
    margin_deg : float
        Allowed excursion beyond the ROM limit [deg].
    joints : sequence of str, optional
        Joints that count for pass/fail (default: all); the others are reported with
        ``checked = False``.

    Returns
    -------
    list of dict
        Per joint: ``joint``, ``rom_lower_deg``, ``rom_upper_deg``, ``min_deflection_deg``,
        ``max_deflection_deg``, ``excursion_deg`` (largest of ``max - upper`` and
        ``lower - min``, 0 if the joint stayed inside its ROM), ``side`` (``"extension"``,
        ``"flexion"`` or ``"inside"``), ``t_excursion_s`` (time of that extreme), ``checked``
        and ``pass`` (``excursion_deg <= margin_deg``, True for unchecked joints).
    """
    names = [str(j) for j in ds["joint"].values]
    d = np.asarray(ds["joint_deflection_deg"].values, dtype=float)
    lo = np.asarray(ds["joint_rom_lower_deg"].values, dtype=float)
    hi = np.asarray(ds["joint_rom_upper_deg"].values, dtype=float)
    t = np.asarray(ds["time_s"].values, dtype=float)
    checked = set(names if joints is None else joints)
    out = []
    for k, name in enumerate(names):
        i_max, i_min = int(np.argmax(d[:, k])), int(np.argmin(d[:, k]))
        over_hi, over_lo = float(d[i_max, k] - hi[k]), float(lo[k] - d[i_min, k])
        if over_hi <= 0 and over_lo <= 0:
            exc, side, ti = 0.0, "inside", None
        elif over_hi >= over_lo:
            exc, side, ti = over_hi, "extension", float(t[i_max])
        else:
            exc, side, ti = over_lo, "flexion", float(t[i_min])
        is_checked = name in checked
        out.append({"joint": name, "rom_lower_deg": float(lo[k]), "rom_upper_deg": float(hi[k]),
                    "min_deflection_deg": float(d[i_min, k]), "max_deflection_deg": float(d[i_max, k]),
                    "excursion_deg": exc, "side": side, "t_excursion_s": ti, "checked": is_checked,
                    "pass": bool(exc <= margin_deg) if is_checked else True})
    return out


def high_severity(model: Any, environment: Any, overrides: Mapping[str, Any] | None, pulse_scale: float,
                   delta_v_kmh: float, margin_deg: float, joints: Sequence[str] | None) -> tuple[dict[str, Any], Any]:
    from bmh.run import simulate

    hs: dict[str, Any] = {"delta_v_kmh_requested": delta_v_kmh, "pulse_scale": pulse_scale,
                          "end_stop_margin_deg": margin_deg, "checked_joints": None if joints is None else list(joints)}
    try:
        res = simulate(model, environment, overrides=overrides, pulse_scale=pulse_scale, criteria=False)
    except SimulationError as exc:
        hs.update(numerical_failure=True, error=" ".join(str(exc).split()), delta_v_kmh=None, peak_accel_g=None,
                  joints=[], worst_joint=None, max_excursion_deg=None, **{"pass": False})
        return hs, None
    rows = end_stop_excursions(res.responses, margin_deg, joints)
    checked = [r for r in rows if r["checked"]]
    worst = max(checked, key=lambda r: r["excursion_deg"]) if checked else None
    hs.update(numerical_failure=False, error=None,
              delta_v_kmh=float(res.summary["pulse"]["delta_v_kmh"]),
              peak_accel_g=float(res.summary["pulse"]["peak_accel_g"]),
              joints=rows, worst_joint=None if worst is None else worst["joint"],
              max_excursion_deg=None if worst is None else worst["excursion_deg"],
              failed_joints=[r["joint"] for r in checked if not r["pass"]],
              **{"pass": all(r["pass"] for r in checked)})
    return hs, res.responses


def parameter_listing(model: Any, environment: Any, overrides: Mapping[str, Any] | None) -> tuple[list[dict[str, Any]], dict[str, int]]:
    from bmh.model import load_case

    mspec, espec = load_case(model, environment, overrides=overrides)
    listed = []
    counts: Counter[str] = Counter()
    for kind, params in (("model", mspec.parameters), ("environment", espec.parameters)):
        for p in params:
            counts[p.source_class] += 1
            if p.source_class == "calibrated" or p.bounds is not None:
                listed.append({"file": kind, "path": p.path, "value": p.value, "unit": p.unit,
                               "bounds": None if p.bounds is None else list(p.bounds),
                               "source_class": p.source_class, "source": p.source,
                               "bounds_source": p.bounds_source})
    ordered = {c: counts.get(c, 0) for c in SOURCE_CLASSES}
    ordered.update({c: n for c, n in sorted(counts.items()) if c not in ordered})
    return listed, ordered
