"""Seats side by side: one protocol (or one sled pulse) on each seat, one report.

:func:`compare` runs every seat with :func:`bmh.protocols.runner.run_protocol` (or, for a
single pulse, :func:`bmh.run.run_case` and the Euro NCAP criteria of
:mod:`bmh.protocols.measures`) and writes, completely or not at all (the rule of
:func:`bmh.fsutil.output_directory`, the folder lock included)::

    DIR/compare.json              every number of the report, per seat, machine-readable
    DIR/report.html               one self-contained page: scores, every criterion side by
                                  side against the limits, overlaid key curves, and the
                                  seats' outline animations side by side (one time control)
    DIR/seats/<label>/            each seat's results as `bmh protocol` writes them
                                  (score.json, one run directory per pulse with viewer.html)
                                  or, for a single pulse, as `bmh run` writes them

Seats are named as everywhere in bmh: a built-in environment name (``bmh run --help``) or a
TOML file; the label of a seat is its built-in name or its file's stem, unless ``labels``
names them. ``bmh compare SEAT_A SEAT_B [...] --out DIR`` is the command (docs/seats.md).
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bmh.errors import InputError
from bmh.fsutil import json_safe, output_directory

__all__ = ["CompareResult", "SeatResult", "compare"]

_LABEL_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2")
#: the Euro NCAP pulse key of a built-in pulse, for scoring a single-pulse comparison
_EURONCAP_KEY = {"euroncap-mid": "mid", "euroncap-high": "high"}


@dataclass
class SeatResult:
    """One seat of a comparison: its label, what it was given as, and its results.

    ``pulses`` maps the pulse key to that pulse's entry (the protocol's score.json entry,
    plus ``seatback_rotation_max_deg``); ``score`` is the seat's whole score.json (protocol
    mode) or None; ``responses`` the responses dataset per pulse key."""

    label: str
    environment: str
    description: str
    recliner: dict[str, Any]
    pulses: dict[str, dict[str, Any]]
    score: dict[str, Any] | None = None
    responses: dict[str, Any] = field(default_factory=dict, repr=False)


@dataclass
class CompareResult:
    """What :func:`compare` wrote: ``doc`` (= compare.json), the seats by label, timings."""

    out_dir: Path
    doc: dict[str, Any]
    seats: dict[str, SeatResult]
    timings_s: dict[str, float] = field(default_factory=dict)
    output_notes: list[str] = field(default_factory=list)

    def __getitem__(self, label: str) -> SeatResult:
        return self.seats[label]


# ---------------------------------------------------------------------------------- input
def _labels(seats: Sequence[str | Path], labels: Sequence[str] | None) -> list[str]:
    if labels is None:
        from bmh.model.load import BUILTIN_ENVIRONMENTS

        labels = [str(s) if str(s) in BUILTIN_ENVIRONMENTS else Path(s).stem for s in seats]
    elif len(labels) != len(seats):
        raise InputError(f"compare: {len(labels)} labels for {len(seats)} seats; expected one label per seat")
    out = [str(x) for x in labels]
    for lab in out:
        if not _LABEL_RE.match(lab):
            raise InputError(f"compare: seat label {lab!r} is not usable as a folder name; expected "
                             "letters, digits, '_', '-' or '.' (at most 64, not starting with '.')")
    seen: dict[str, int] = {}
    for i, lab in enumerate(out):
        if lab in seen:
            raise InputError(f"compare: seats {seen[lab] + 1} and {i + 1} are both labelled {lab!r} "
                             f"({seats[seen[lab]]!s}, {seats[i]!s}); expected each seat once, or "
                             "distinct labels (labels=... / --label)")
        seen[lab] = i
    return out


def _seat_info(env: str | Path) -> tuple[str, dict[str, Any]]:
    """The seat's description and its recliner parameters (SI), loading it now so that a bad
    seat file is refused before any run."""
    from bmh.model.load import load_environment
    from bmh.units import SI_UNIT, UNITS, dimensions_of

    spec = load_environment(env)
    rec: dict[str, Any] = {}
    for p in spec.parameters:
        m = re.match(r"^seat\.bodies\.[^.]+\.(stiffness|yield_moment|post_yield_stiffness|damping)$", p.path)
        if m and isinstance(p.value, (int, float)):
            dims = dimensions_of(str(p.unit))
            si = float(p.value) * UNITS[dims[0]][str(p.unit)] if dims else float(p.value)
            rec[m.group(1)] = {"value": p.value, "unit": p.unit, "value_si": si,
                               "unit_si": SI_UNIT[dims[0]] if dims else p.unit,
                               "source_class": p.source_class}
    desc = ""
    from bmh.model.load import BUILTIN_ENVIRONMENTS, _read_toml, _resolve

    path, builtin = _resolve(env, BUILTIN_ENVIRONMENTS)
    raw, _ = _read_toml(path, builtin)
    meta = raw.get("meta")
    if isinstance(meta, Mapping):
        desc = str(meta.get("description", ""))
    return desc, rec


def _pulse_file(pulse: str | Path) -> tuple[str, Path, str | None]:
    """(name, CSV file, Euro NCAP key or None) of ``pulse``: a built-in name or a CSV file."""
    from bmh.protocols.pulses import BUILTIN_PULSES, load_pulse

    s = str(pulse)
    if s in BUILTIN_PULSES:
        return s, load_pulse(s).csv_path, _EURONCAP_KEY.get(s)
    p = Path(s)
    if not p.is_file():
        raise InputError(f"pulse {s!r}: neither a built-in pulse ({', '.join(sorted(BUILTIN_PULSES))}) "
                         "nor a CSV file")
    return p.stem, p, None


# ----------------------------------------------------------------------------- the runs
def _seatback(summary: Mapping[str, Any]) -> float | None:
    v = (summary.get("seat") or {}).get("seatback_rot_max_deg")
    return None if v is None else float(v)


def _run_protocol_seat(proto: str, env: str | Path, label: str, root: Path, *, model: str | Path,
                       overrides: Mapping[str, Any] | None, viewer_frames: int) -> tuple[dict[str, Any], dict[str, Any]]:
    from bmh.protocols.runner import run_protocol
    from bmh.viz.viewer import write_viewer

    res = run_protocol(proto, environment=env, model=model, overrides=overrides,
                       out_dir=root / label, report=False)
    for key, ds in res.responses.items():  # the seat's own viewer, next to its run
        write_viewer(ds, root / label / key / "viewer.html", max_frames=viewer_frames)
    return res.score, res.responses


def _run_pulse_seat(pulse_csv: Path, ncap_key: str | None, env: str | Path, label: str, root: Path, *,
                    model: str | Path, overrides: Mapping[str, Any] | None, duration_s: float | None,
                    viewer_frames: int) -> tuple[dict[str, Any], Any]:
    from bmh.protocols import measures as M
    from bmh.protocols import scoring
    from bmh.run import run_case
    from bmh.viz.viewer import write_viewer

    kw: dict[str, Any] = {} if duration_s is None else {"duration_s": duration_s}
    res = run_case(root / label, model, env, overrides=overrides, pulse=str(pulse_csv),
                   plots=False, animation=False, viewer=False, **kw)
    ds, summ = res.responses, res.summary
    write_viewer(ds, root / label / "viewer.html", max_frames=viewer_frames)
    ms, win = M.euroncap_measures(ds, summ)
    if ncap_key is not None:
        entry = scoring.score_euroncap(ncap_key, ms, win, float(ds["time_s"].values[-1]))
    else:
        entry = {"criteria": scoring._values_only(ms), "points": None,
                 "no_head_restraint_contact": win["start_s"] is None}
    entry["head_restraint_contact"] = {
        "start_s": win["start_s"], "end_s": win["end_s"], "source": win["source"],
        "message": ("no head-restraint contact" if win["start_s"] is None else
                    f"head-restraint contact {win['start_s'] * 1e3:.1f}-{win['end_s'] * 1e3:.1f} ms")}
    entry["end_stops_reached"] = sorted(
        ({"joint": j, "t_s": v} for j, v in summ["end_stops"]["first_reached_s"].items() if v is not None),
        key=lambda e: (e["t_s"], e["joint"]))
    from bmh.responses import criteria_near_limb_end_stops

    # criteria peaking within a few ms of a limb reaching its end stop (as run_protocol flags them)
    entry["end_stop_artefacts"] = criteria_near_limb_end_stops(
        {k: m.t_s for k, m in ms.items() if m.value is not None and m.unit != "s"},
        summ["end_stops"]["engagements"])
    entry["pulse"] = {"sled": summ["pulse"], "file": str(pulse_csv)}
    entry["seatback_rotation_max_deg"] = _seatback(summ)
    return json_safe(entry), ds


def compare(
    seats: Sequence[str | Path],
    *,
    out: str | Path,
    protocol: str | None = "euroncap-whiplash",
    pulse: str | Path | None = None,
    model: str | Path = "bmh50m",
    overrides: Mapping[str, Any] | None = None,
    labels: Sequence[str] | None = None,
    duration_s: float | None = None,
    report: bool = True,
    overwrite: bool = False,
    viewer_frames: int = 151,
    test: str | Path | None = None,
    test_pulse: str | None = None,
) -> CompareResult:
    """Run ``protocol`` (or the single ``pulse``) on every seat and write one report.

    Parameters
    ----------
    seats : sequence of str or path
        Two or more seats: built-in environment names or TOML files.
    out : path
        Output folder (written completely or not at all; see :func:`bmh.fsutil.output_directory`).
    protocol : str or None
        A protocol of :func:`bmh.protocols.list_protocols` (default Euro NCAP whiplash).
        Ignored when ``pulse`` is given.
    pulse : str or path, optional
        One sled pulse instead of a protocol: a built-in pulse name (``bmh pulse list``) or
        a CSV file. ``euroncap-mid`` / ``euroncap-high`` are scored as that Euro NCAP pulse;
        any other pulse gives the criterion values without limits.
    model : str or path
        The occupant (built-in name or TOML), the same in every seat.
    overrides : mapping, optional
        Parameter overrides (``--set``) applied to every seat.
    labels : sequence of str, optional
        The seats' labels (folder names, column heads); default the built-in name or the
        file's stem.
    duration_s : float, optional
        Simulated time of a single-pulse comparison [s] (default: the seat file's).
    report : bool
        Write ``report.html`` (default True); ``compare.json`` is always written.
    overwrite : bool
        Write into a folder holding files bmh did not write (they are kept).
    viewer_frames : int
        Instants of each seat's animation.
    test : path, optional
        An ISO-MME test folder (a seat lab's sled test): its channels are overlaid on the
        curves of ``test_pulse`` and each seat is rated against it with ISO/TS 18571
        (:mod:`bmh.compare.test_data`).
    test_pulse : str, optional
        The pulse key the test belongs to (``mid`` / ``high`` of the Euro NCAP protocol);
        not needed for a single pulse or a one-pulse protocol.

    Returns
    -------
    CompareResult
        ``.doc`` is compare.json; ``result["label"]`` one seat's :class:`SeatResult`.
    """
    t_start = time.perf_counter()
    seats = list(seats)
    if len(seats) < 2:
        raise InputError(f"compare: {len(seats)} seat given; expected at least two seats to compare")
    labs = _labels(seats, labels)
    info = {lab: _seat_info(s) for lab, s in zip(labs, seats, strict=True)}  # bad seat files: now
    if pulse is not None:
        pulse_name, pulse_csv, ncap_key = _pulse_file(pulse)
        proto_obj = None
        mode = f"pulse {pulse_name}"
    else:
        from bmh.protocols.registry import get_protocol

        if protocol is None:
            raise InputError("compare: expected a protocol or a pulse, got neither")
        if duration_s is not None:
            raise InputError("compare: duration_s is for a single-pulse comparison; a protocol runs "
                             "its own durations")
        proto_obj = get_protocol(protocol)
        mode = proto_obj.title
    test_data = None
    if test is not None:
        from bmh.compare.test_data import load_test

        keys = ["pulse"] if pulse is not None else list(proto_obj.pulses) if proto_obj else []
        if test_pulse is None and len(keys) == 1:
            test_pulse = keys[0]
        if test_pulse not in keys:
            raise InputError(f"compare: test pulse {test_pulse!r}; expected the pulse the test belongs to, one "
                             f"of {', '.join(keys)}")
        test_data = load_test(test)  # a bad test folder: now, before the runs
    elif test_pulse is not None:
        raise InputError("compare: test_pulse without a test folder; expected test=FOLDER too")
    if not (isinstance(viewer_frames, int) and viewer_frames >= 2):
        raise InputError(f"compare: viewer_frames must be an integer >= 2, got {viewer_frames!r}")
    timings: dict[str, float] = {}
    od = output_directory(Path(out), overwrite=overwrite, kind="compare")  # checked before the runs
    results: dict[str, SeatResult] = {}
    with od as tmp:
        root = tmp / "seats"
        root.mkdir()
        for lab, env in zip(labs, seats, strict=True):
            t0 = time.perf_counter()
            desc, rec = info[lab]
            if proto_obj is not None:
                score, resp = _run_protocol_seat(proto_obj.name, env, lab, root, model=model,
                                                 overrides=overrides, viewer_frames=viewer_frames)
                pulses = {k: dict(p) for k, p in score["pulses"].items()}
                results[lab] = SeatResult(lab, str(env), desc, rec, pulses, score, dict(resp))
            else:
                entry, ds = _run_pulse_seat(pulse_csv, ncap_key, env, lab, root, model=model,
                                            overrides=overrides, duration_s=duration_s,
                                            viewer_frames=viewer_frames)
                results[lab] = SeatResult(lab, str(env), desc, rec, {"pulse": entry}, None, {"pulse": ds})
            timings[f"seat_{lab}"] = time.perf_counter() - t0
        doc = _document(results, proto_obj.name if proto_obj else None,
                        None if pulse is None else {"name": pulse_name, "file": str(pulse_csv),
                                                    "euroncap_pulse": ncap_key},
                        mode, str(model), overrides)
        if test_data is not None and test_pulse is not None:
            from bmh.compare.curves import CURVES
            from bmh.compare.test_data import TEST_CHANNELS, rate_against_test

            # the curves' channels with the curves' CFC, and the head x-acceleration (NIC's input, CFC 60)
            cfcs = {ch: cfc for _, _, ch, cfc, _ in CURVES if ch in TEST_CHANNELS} | {"head_accel_x_m_s2": 60}
            doc["test"] = {**test_data.describe(), "pulse": test_pulse,
                           "ratings": {lab: rate_against_test(test_data, r.responses[test_pulse], cfcs)
                                       for lab, r in results.items()}}
            doc = json_safe(doc)
        (tmp / "compare.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        if report:
            t0 = time.perf_counter()
            from bmh.compare.report import write_compare_report

            write_compare_report(tmp / "report.html", doc, results, root, test_data)
            timings["report"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    return CompareResult(Path(out), doc, results, timings, od.notes())


# ----------------------------------------------------------------------- compare.json
def _limits_of(c: Mapping[str, Any]) -> dict[str, Any]:
    """The limits a criterion entry carries (Euro NCAP bands, a regulation limit or
    unverified thresholds), without the seat's value."""
    keys = ("hpl", "lpl", "capping_limit", "thresholds", "limit", "limit_source", "threshold_unit",
            "threshold_status", "source")
    return {k: c[k] for k in keys if k in c and c[k] is not None}


def _document(results: Mapping[str, SeatResult], protocol: str | None, pulse: Mapping[str, Any] | None,
              mode: str, model: str, overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    from bmh.protocols.runner import OCCUPANT_NOTE

    first = next(iter(results.values()))
    pulse_keys = list(first.pulses)
    criteria: dict[str, Any] = {}
    for key in pulse_keys:
        rows: dict[str, Any] = {}
        for name, c in first.pulses[key]["criteria"].items():
            rows[name] = {"unit": c.get("unit"), **_limits_of(c),
                          "values": {lab: r.pulses[key]["criteria"][name].get("value") for lab, r in results.items()},
                          "colours": {lab: r.pulses[key]["criteria"][name].get("colour") for lab, r in results.items()}}
        rows["seatback_rotation_max"] = {
            "unit": "deg", "definition": "largest seat-back rotation relative to the sled (summary "
                                         "seat.seatback_rot_max_deg; 0 for a rigid seat back)",
            "values": {lab: r.pulses[key].get("seatback_rotation_max_deg") for lab, r in results.items()}}
        criteria[key] = rows
    seats = []
    for lab, r in results.items():
        entry: dict[str, Any] = {"label": lab, "environment": r.environment, "description": r.description,
                                 "recliner": r.recliner, "folder": f"seats/{lab}", "pulses": {}}
        for key, p in r.pulses.items():
            hrc = p.get("head_restraint_contact") or {}
            entry["pulses"][key] = {
                "points": p.get("points"), "max_points": p.get("max_points"), "capped": p.get("capped"),
                "capped_by": p.get("capped_by"), "neck_score_pct": p.get("neck_score_pct"),
                "head_restraint_contact_start_s": hrc.get("start_s"),
                "head_restraint_contact_end_s": hrc.get("end_s"),
                "seatback_rotation_max_deg": p.get("seatback_rotation_max_deg"),
                "end_stops_reached": p.get("end_stops_reached", []),
                "end_stop_artefacts": p.get("end_stop_artefacts", [])}
        if r.score is not None and "total" in r.score:
            geo = r.score["geometry"]
            entry["geometry"] = {"assessed": geo["assessed"], "points": geo.get("points"),
                                 "max_points": geo.get("max_points"), "backset_mm": geo.get("backset_mm"),
                                 "effective_height_mm": geo.get("effective_height_mm")}
            entry["total"] = r.score["total"]
        seats.append(entry)
    estimates: list[str] = []
    for r in results.values():
        for e in (r.score or {}).get("estimates", []):
            if e not in estimates:
                estimates.append(e)
    return json_safe({
        "kind": "bmh compare", "what": mode, "protocol": protocol, "pulse": pulse,
        "occupant": {"model": model, "note": OCCUPANT_NOTE}, "overrides": dict(overrides or {}),
        "labels": list(results), "pulse_keys": pulse_keys, "seats": seats, "criteria": criteria,
        "estimates": estimates,
    })
