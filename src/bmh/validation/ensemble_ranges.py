"""JARI criteria as ranges over the shipped calibration's ensemble (issue 10, scope 5).

The shipped ``bmh50m`` / ``jari`` files are one parameter set: the best point of several
seeded calibrations (`bmh calibrate himmetoglu2009_physio --seed ...`). Other points of those
calibrations meet the same targets with different parameters; ``bmh ensemble`` selects them
(:mod:`bmh.calibration.ensemble`) and ``src/bmh/data/models/bmh50m_ensemble.json`` stores them
(their overrides of the calibration's starting files, seeds, objectives). This module runs
them again -- at the JARI severity and at 16 km/h (the JARI pulse scaled) -- and reports
the range of each criterion next to the shipped model's value: how far a JARI NIC, Nkm or
neck load is pinned by the targets, not only the single shipped number.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

#: the members file of the shipped calibration (package data)
MEMBERS_RESOURCE = "models/bmh50m_ensemble.json"
#: delta-V of the JARI pulse [km/h] and of the second propagated run (the pulse scaled)
JARI_DELTA_V_KMH = 9.3
HIGHER_DELTA_V_KMH = 16.0


def shipped_members() -> dict[str, Any]:
    """The members file of the shipped calibration (checked by
    :func:`bmh.calibration.ensemble.load_members`)."""
    from bmh.calibration.ensemble import load_members

    text = resources.files("bmh.data").joinpath(MEMBERS_RESOURCE).read_text(encoding="utf-8")
    return load_members(json.loads(text))


def shipped_ensemble_ranges(model: str | Path = "bmh50m", environment: str | Path = "jari", *,
                            overrides: Mapping[str, Any] | None = None,
                            delta_v_kmh: float = HIGHER_DELTA_V_KMH, executor: Any = None) -> dict[str, Any]:
    """Criteria ranges over the ensemble at the JARI severity and at ``delta_v_kmh`` (the
    JARI pulse scaled), with the shipped model's value.

    The ensemble belongs to the shipped ``bmh50m`` in ``jari``: for another model, another
    environment or overrides the result is ``{"skipped": reason}``."""
    from bmh.calibration.ensemble import CRITERIA, propagate
    from bmh.run import simulate
    from bmh.summary_paths import lookup

    if (str(model), str(environment)) != ("bmh50m", "jari") or overrides:
        return {"skipped": "the ensemble belongs to the shipped bmh50m in jari without overrides"}
    doc = shipped_members()
    members = [m["overrides"] for m in doc["members"]]
    prop = propagate(members, doc["model"], doc["environment"], executor=executor,
                     pulse_scale=float(delta_v_kmh) / JARI_DELTA_V_KMH)
    for case in prop["cases"]:
        shipped = simulate("bmh50m", "jari", pulse_scale=case["pulse_scale"]).summary
        case["delta_v_kmh"] = JARI_DELTA_V_KMH * case["pulse_scale"]
        case["shipped"] = {k: lookup(shipped, p) for k, p in CRITERIA}
    return {"n_members": len(members), "model": doc["model"], "environment": doc["environment"],
            "targets": doc.get("targets"), "seeds": sorted({m.get("seed") for m in doc["members"]}),
            "criteria": prop["criteria"], "cases": prop["cases"]}


def _fmt(v: Any) -> str:
    if v is None:
        return "n/a"
    return f"{v:.4g}"


def ranges_md(res: Mapping[str, Any]) -> str:
    """The ranges as Markdown (one table per delta-V)."""
    if res.get("skipped"):
        return f"Not run: {res['skipped']}.\n"
    lines = [f"{res['n_members']} parameter sets that meet the targets of `{res['targets']}` "
             f"(seeds {', '.join(str(s) for s in res['seeds'])}; `bmh ensemble`, docs/calibration.md), "
             "each run again; the shipped model is the best of them.", ""]
    for case in res["cases"]:
        lines += [f"**{case['delta_v_kmh']:.1f} km/h** (JARI pulse x {case['pulse_scale']:.3f})"
                  + (f"; {len(case['errors'])} runs failed" if case["errors"] else ""), "",
                  "| criterion | unit | shipped | min | median | max |", "|---|---|---|---|---|---|"]
        for k, r in case["ranges"].items():
            lines.append(f"| {k} | {res['criteria'][k]['unit']} | {_fmt(case['shipped'].get(k))} | {_fmt(r['min'])} | "
                         f"{_fmt(r['median'])} | {_fmt(r['max'])} |")
        lines.append("")
    return "\n".join(lines)


def write_ranges(res: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """``ensemble_ranges.md`` and ``ensemble_ranges.json`` in ``out_dir`` (inside the
    output folder being written)."""
    from bmh.fsutil import json_safe

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = out / "ensemble_ranges.md"
    md.write_text("# JARI criteria over the calibration ensemble\n\n" + ranges_md(res))
    js = out / "ensemble_ranges.json"
    js.write_text(json.dumps(json_safe(dict(res)), indent=2) + "\n")
    return [md, js]
