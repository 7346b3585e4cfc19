"""Robustness of the summary events to small parameter changes.

An event that is the argmin of a nearly flat curve jumps by tens of ms when a parameter
moves by a few per cent (the old maximum head retraction did: -7.91 mm at 89 ms vs
-7.89 mm at 216 ms). A well-posed target must not: :func:`event_robustness` perturbs each
calibrated parameter by +-``rel`` (clamped to its bounds) and reports how far every event
moves.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bmh.errors import BmhError, InputError
from bmh.units import UNITS

#: the events of ``summary.json`` whose times are targets
EVENTS = ("max_head_retraction_s", "pelvis_seatback_separation_s")
#: largest allowed move of an event under a +-2 % parameter change [s] (issue 10, scope 1)
MAX_EVENT_SHIFT_S = 0.010


def perturbed_value(paths: Sequence[str], value: float, rel: float, unit: str = "deg") -> float:
    """``value`` (in ``unit``, its file's unit) changed by the fraction ``rel`` of itself --
    except a plane's ``normal_angle``, changed by ``rel`` of its tilt from the nearest
    axis-aligned orientation (a multiple of a quarter turn: vertical seat back, horizontal
    pan). The angle is measured from the sled's +x axis, so "2 % of 101.5 deg" would tilt an
    11.5-deg pan by 2 deg (18 % of its tilt) while the seat back at 20 deg moves 0.4 deg: the
    angle's zero is a convention, the tilt is the physical quantity."""
    if all(p.endswith(".normal_angle") for p in paths):
        if unit not in UNITS["angle"]:
            raise InputError(f"{paths[0]}: unit {unit!r}, expected an angle unit {sorted(UNITS['angle'])}")
        quarter = (math.pi / 2) / UNITS["angle"][unit]
        ref = quarter * round(value / quarter)
        return ref + (value - ref) * (1.0 + rel)
    return value * (1.0 + rel)


def event_robustness(
    model: str | Path = "bmh50m",
    environment: str | Path = "jari",
    targets: str | Path = "himmetoglu2009_bmh",
    *,
    rel: float = 0.02,
    events: Sequence[str] = EVENTS,
    max_shift_s: float = MAX_EVENT_SHIFT_S,
    overrides: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """Perturb every ``[calibration]`` parameter of ``targets`` by ``-rel`` and ``+rel``
    (relative to its value in the model / environment files -- a plane angle relative to
    its tilt, :func:`perturbed_value` --, clamped to its bounds; a group of paths moves
    together) and rerun the case.

    Returns ``{"base": {event: t}, "rows": [...], "max_shift_s": {event: s},
    "failing": [...], "rel": rel}``; each row: ``parameter`` (label), ``sign``, ``value``,
    ``clamped`` (the bound cut the step), and per event the time and the shift (s; None
    if the event does not occur; a disappearing event counts as an infinite shift), or
    ``error`` if the run failed. ``failing`` lists (parameter, sign, event, shift) beyond
    ``max_shift_s``.
    """
    from bmh.calibration.calibrate import parameter_defs
    from bmh.calibration.targets import load_targets
    from bmh.run import simulate
    from bmh.study.sensitivity import param_label

    tset = load_targets(targets)
    defs = parameter_defs(tset, model, environment)
    base_ov = dict(overrides or {})
    base = simulate(model, environment, overrides=base_ov or None, criteria=False).summary["events"]
    rows: list[dict[str, Any]] = []
    worst = {e: 0.0 for e in events}
    failing = []
    for d in defs:
        label = param_label(d.paths)
        for sign in (-1, 1):
            target = perturbed_value(d.paths, d.initial, sign * rel, d.unit)
            value = min(max(target, d.lower), d.upper)
            ov = dict(base_ov)
            ov.update({p: value for p in d.paths})
            row: dict[str, Any] = {"parameter": label, "sign": sign, "value": value,
                                   "clamped": value != target}
            try:
                ev = simulate(model, environment, overrides=ov, criteria=False).summary["events"]
            except BmhError as exc:
                row["error"] = " ".join(str(exc).split())
                rows.append(row)
                failing.append((label, sign, "run", float("inf")))
                continue
            for e in events:
                t0, t1 = base.get(e), ev.get(e)
                if t0 is None and t1 is None:
                    shift = 0.0
                elif t0 is None or t1 is None:
                    shift = float("inf")
                else:
                    shift = abs(t1 - t0)
                row[e] = t1
                row[f"{e}_shift"] = shift
                worst[e] = max(worst[e], shift)
                if shift > max_shift_s:
                    failing.append((label, sign, e, shift))
            rows.append(row)
    return {"base": {e: base.get(e) for e in events}, "rows": rows, "max_shift_s": worst,
            "failing": failing, "rel": rel, "limit_s": max_shift_s}
