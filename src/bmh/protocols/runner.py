"""Run a protocol on a seat: each pulse through :func:`bmh.run.run_case`, the criteria as
the protocol defines them, the score, and ``score.json`` + ``report.html``.

Output folder (written completely or not at all, by the rule of
:func:`bmh.fsutil.output_directory`)::

    DIR/score.json     everything in the report, machine-readable
    DIR/report.html    self-contained report (inline images)
    DIR/<pulse>/       one run directory per pulse, as `bmh run` writes it
                       (plots/ and animation.gif only with plots=True / animation=True)
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bmh.errors import InputError
from bmh.fsutil import json_safe, output_directory
from bmh.protocols.pulses import check_pulse, check_pulse_file, load_pulse
from bmh.protocols.registry import Protocol, get_protocol, resolve

OCCUPANT_NOTE = ("The occupant is the BMH human multibody model (bmh), not a BioRID II "
                 "(or Hybrid III) dummy: the criteria are evaluated on a human model with "
                 "the dummy's definitions, so the score is an estimate of what the seat "
                 "would get, not a test result.")


@dataclass
class ProtocolResult:
    """What :func:`run_protocol` wrote: the ``score`` object (= score.json), paths and timings."""

    protocol: str
    out_dir: Path
    score: dict[str, Any]
    timings_s: dict[str, float] = field(default_factory=dict)
    responses: dict[str, Any] = field(default_factory=dict, repr=False)
    output_notes: list[str] = field(default_factory=list)


def _resolve_pulses(proto: Protocol, pulses: Mapping[str, Any] | None) -> dict[str, dict[str, Any]]:
    """Pulse per key: the built-in, or a user file checked against the built-in corridor."""
    pulses = dict(pulses or {})
    for k in pulses:
        if k not in proto.pulses:
            raise InputError(f"pulse {k!r}: the {proto.name} protocol has pulses "
                             f"{', '.join(proto.pulses)}")
    out = {}
    for key, name in zip(proto.pulses, proto.pulse_files, strict=True):
        b = load_pulse(name)
        if key in pulses:
            path = Path(pulses[key])
            chk = check_pulse_file(path, name)
            if not chk.ok:
                raise InputError(f"pulse {key}={str(path)!r} fails the {name} check: "
                                 + "; ".join(chk.failures))
            out[key] = {"name": name, "file": str(path), "builtin": False, "check": chk.to_dict()}
        else:
            chk = check_pulse(b.time_s, b.accel_m_s2, name)
            out[key] = {"name": name, "file": str(b.csv_path), "builtin": True,
                        "check": chk.to_dict()}
    return out


def _estimates(proto: Protocol, pulses: Mapping[str, Mapping[str, Any]]) -> list[str]:
    out = []
    for key, p in pulses.items():
        if p["builtin"]:
            meta = load_pulse(p["name"]).meta
            out.append(f"pulse {key} ({p['name']}): dV sourced ({meta['shape']['delta_v']['value']:g} "
                       f"{meta['shape']['delta_v']['unit']})" if meta["shape"]["delta_v"]["source"].startswith("SRC")
                       else f"pulse {key} ({p['name']}): dV is a recollection [UNVERIFIED]")
            out.append(f"pulse {key} ({p['name']}): shape and corridor are estimates "
                       "(the protocol's corridor points were not found)")
        else:
            out.append(f"pulse {key}: the user's pulse {p['file']} (checked against the "
                       f"estimated {p['name']} corridor)")
    return out + list(proto.notes)


def run_protocol(
    name: str,
    *,
    environment: str | Path = "jari",
    model: str | Path = "bmh50m",
    overrides: Mapping[str, Any] | None = None,
    out_dir: str | Path,
    pulses: Mapping[str, str | Path] | None = None,
    plots: bool = False,
    animation: bool = False,
    report: bool = True,
    overwrite: bool = False,
) -> ProtocolResult:
    """Run protocol ``name`` (see :func:`bmh.protocols.list_protocols`) on ``environment``.

    Parameters
    ----------
    name : str
        ``"euroncap-whiplash"``, ``"iihs-iiwpg"`` or ``"fmvss202a"``.
    environment, model : str or path
        Built-in names or TOML files, as for :func:`bmh.run.run_case`.
    overrides : mapping, optional
        Parameter overrides (``--set``), applied to every pulse.
    out_dir : path
        Output folder (replaced as a whole; nothing is written if anything fails).
    pulses : mapping, optional
        ``{pulse key: CSV file}``: a measured sled pulse instead of the built-in one; it
        must pass :func:`bmh.protocols.pulses.check_pulse` against the built-in.
    plots, animation : bool
        Also write each run's ``plots/`` and ``animation.gif`` (slower).
    report : bool
        Write ``report.html`` (default True).
    overwrite : bool
        Write into a folder holding files bmh did not write (they are kept); see
        :func:`bmh.fsutil.output_directory`.

    Returns
    -------
    ProtocolResult
        ``.score`` is the content of ``score.json``.
    """
    from bmh.run import run_case

    t_start = time.perf_counter()
    proto = get_protocol(name)
    pulse_info = _resolve_pulses(proto, pulses)
    timings: dict[str, float] = {}
    responses: dict[str, Any] = {}
    out = Path(out_dir)
    od = output_directory(out, overwrite=overwrite, kind="protocol")  # checked before the runs
    with od as tmp:
        per_pulse: dict[str, Any] = {}
        summaries: dict[str, Any] = {}
        windows: dict[str, Any] = {}
        for key, p in pulse_info.items():
            t0 = time.perf_counter()
            res = run_case(tmp / key, model, environment, overrides=overrides, pulse=p["file"],
                           plots=plots, animation=animation)
            timings[f"run_{key}"] = time.perf_counter() - t0
            ds, summ = res.responses, res.summary
            responses[key] = ds
            summaries[key] = summ
            ms, win = resolve(proto.measures)(ds, summ)
            sc = resolve(proto.score_pulse)(key, ms, win, float(ds["time_s"].values[-1]))
            windows[key] = win
            sc["pulse"] = {**p, "run_dir": key, "sled": summ["pulse"]}
            sc["head_restraint_contact"] = {
                "start_s": win["start_s"], "end_s": win["end_s"], "source": win["source"],
                "has_head_restraint": win["has_restraint"],
                "message": ("no head-restraint contact" if win["start_s"] is None else
                            f"head-restraint contact {win['start_s'] * 1e3:.1f}-"
                            f"{win['end_s'] * 1e3:.1f} ms")}
            # the seat back's largest rotation from its initial angle (every pulse; the Euro
            # NCAP limit applies at Rear-High only): 0 for a rigid back
            sb = (summ.get("seat") or {}).get("seatback_rot_max_deg")
            sc["seatback_rotation_max_deg"] = None if sb is None else float(sb)
            # an end-stop impact (e.g. the arm reaching the shoulder's end stop) drives sharp
            # peaks of T1 acceleration, NIC and neck shear: the report names them
            sc["end_stops_reached"] = sorted(
                ({"joint": j, "t_s": v} for j, v in summ["end_stops"]["first_reached_s"].items() if v is not None),
                key=lambda e: (e["t_s"], e["joint"]))
            # a criterion peak that comes with a limb's stop impact is a possible model artefact
            # (bmh.responses.criteria_near_limb_end_stops): named beside the score
            from bmh.responses import criteria_near_limb_end_stops

            sc["end_stop_artefacts"] = criteria_near_limb_end_stops(
                {k: m.t_s for k, m in ms.items() if m.value is not None and m.unit != "s"},
                summ["end_stops"]["engagements"])
            per_pulse[key] = sc
        first = summaries[proto.pulses[0]]
        score: dict[str, Any] = {
            "protocol": proto.name, "title": proto.title,
            "occupant": {"model": first["model"]["name"], "note": OCCUPANT_NOTE},
            "environment": first["environment"]["name"],
            "overrides": dict(overrides or {}),
            "estimates": _estimates(proto, pulse_info),
            "pulses": per_pulse,
        }
        if proto.finish is not None:
            resolve(proto.finish)(score, first)
        score = json_safe(score)
        (tmp / "score.json").write_text(json.dumps(score, indent=2) + "\n")
        if report:
            t0 = time.perf_counter()
            from bmh.protocols.report import write_report

            write_report(tmp / "report.html", score, responses, windows, tmp)
            timings["report"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    return ProtocolResult(proto.name, out, score, timings, responses, od.notes())
