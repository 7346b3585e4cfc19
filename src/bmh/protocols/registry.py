"""The protocols bmh knows, by name."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

from bmh.errors import InputError

#: a hook: a callable, or "module:function" imported on first use (keeps `bmh protocol
#: list` from importing the scoring and plotting code)
Hook = Callable[..., Any] | str


def resolve(hook: Hook) -> Callable[..., Any]:
    """The callable of a hook (imports ``module:function`` strings)."""
    if callable(hook):
        return hook
    module, _, fn = hook.partition(":")
    return cast(Callable[..., Any], getattr(importlib.import_module(module), fn))


@dataclass(frozen=True)
class Protocol:
    """A protocol, declared once: its pulses and what it does with each run.

    Hooks (:data:`Hook`): ``measures(ds, summary) -> (measures, window)`` -- the
    protocol's criteria measured on one pulse's run; ``score_pulse(key, measures, window,
    duration_s) -> dict`` -- that pulse's entry of score.json; ``finish(score, first_summary)``
    -- adds what is scored over all pulses (e.g. the geometry and the total), or None;
    ``report_head(score) -> [html]`` and ``report_pulse(key, pulse_entry, ds, window) ->
    [html]`` -- its parts of report.html. ``notes``: what in its assessment is an estimate,
    listed in score.json and the report.
    """

    name: str
    title: str
    pulses: tuple[str, ...]  # pulse keys -> built-in pulse names in bmh/data/pulses
    pulse_files: tuple[str, ...]
    scored: bool  # True: points; False: values against (partly unverified) limits
    description: str
    measures: Hook = ""
    score_pulse: Hook = ""
    report_pulse: Hook = ""
    finish: Hook | None = None
    report_head: Hook | None = None
    notes: tuple[str, ...] = ()
    #: a short name of each pulse, as the protocol calls it (e.g. "Rear-Mid"), in pulse order
    pulse_titles: tuple[str, ...] = ()
    #: ``geometry(summary) -> dict``: the protocol's static geometry score of a run's seat
    #: (:func:`assess_run` gives it beside the pulse's score), or None
    geometry: Hook | None = None


PROTOCOLS: dict[str, Protocol] = {}


def register_protocol(proto: Protocol) -> Protocol:
    """Add ``proto`` to :data:`PROTOCOLS` (a name registered twice is refused)."""
    if proto.name in PROTOCOLS:
        raise ValueError(f"protocol {proto.name!r} is registered already")
    for hook in ("measures", "score_pulse", "report_pulse"):
        if not getattr(proto, hook):
            raise ValueError(f"protocol {proto.name!r}: the {hook} hook is missing")
    PROTOCOLS[proto.name] = proto
    return proto


_S = "bmh.protocols.scoring"
_R = "bmh.protocols.report"
_M = "bmh.protocols.measures"

register_protocol(Protocol(
    "euroncap-whiplash", "Euro NCAP rear impact (whiplash) 2026", ("mid", "high"),
    ("euroncap-mid", "euroncap-high"), True,
    "Rear-Mid 16 km/h and Rear-High 24 km/h sled pulses, scored as the official Euro NCAP "
    "2026 calculator scores them, plus the static front-seat geometry",
    measures=f"{_M}:euroncap_measures", score_pulse=f"{_S}:score_euroncap", finish=f"{_S}:finish_euroncap",
    report_head=f"{_R}:head_euroncap", report_pulse=f"{_R}:pulse_euroncap",
    notes=("limits: from the official Euro NCAP 2026 calculator template (sourced); the Rear-Mid Nkm "
           "capping 0.69 is the one value another implementation disputes",
           "head rebound velocity: bmh definition (Euro NCAP's not retrieved)"),
    pulse_titles=("Rear-Mid", "Rear-High"), geometry=f"{_S}:geometry_of_run"))
register_protocol(Protocol(
    "iihs-iiwpg", "IIHS / IIWPG rear dynamic test (16 km/h)", ("iiwpg",), ("iiwpg-16",),
    False,
    "seat design parameters (T1 x-acceleration, head-restraint contact time) and neck "
    "forces; rating thresholds unverified: values only",
    measures=f"{_M}:iiwpg_measures", score_pulse=f"{_S}:score_iiwpg", report_pulse=f"{_R}:pulse_iiwpg",
    notes=("all IIWPG/IIHS thresholds are unverified recollections: values only, no verdict",),
    pulse_titles=("16 km/h",)))
register_protocol(Protocol(
    "fmvss202a", "FMVSS 202a dynamic option (17.3 km/h)", ("dynamic",), ("fmvss202a",),
    False, "head-to-torso rotation (limit 12 deg) and HIC15 (limit 500)",
    measures=f"{_M}:fmvss202a_measures", score_pulse=f"{_S}:score_fmvss", report_pulse=f"{_R}:pulse_fmvss",
    notes=("limits 12 deg and HIC15 500 sourced (49 CFR 571.202a S4.3.1); the occupant is not the "
           "Hybrid III 50th the regulation prescribes",),
    pulse_titles=("dynamic option",)))


#: the protocol and pulse whose limits stand in for a pulse no protocol owns (the environment's
#: own pulse, a user's CSV): Euro NCAP Rear-Mid, the 16 km/h pulse most seats are rated with
GUIDE_PULSE = ("euroncap-whiplash", "mid")


def protocol_of_pulse(pulse_file: str | None) -> tuple[Protocol, str] | None:
    """The protocol and its pulse key whose built-in pulse is ``pulse_file`` (a name
    ``bmh pulse`` lists, e.g. ``"iiwpg-16"``), or None for any other pulse."""
    for proto in PROTOCOLS.values():
        for key, name in zip(proto.pulses, proto.pulse_files, strict=True):
            if name == pulse_file:
                return proto, key
    return None


def assess_run(responses: Any, summary: dict[str, Any], pulse_file: str | None = None) -> dict[str, Any]:
    """One run's criteria assessed as a protocol assesses that pulse: by the protocol whose
    built-in pulse is ``pulse_file``; any other pulse (None: the environment's own, a user's
    CSV) by the limits of :data:`GUIDE_PULSE`, as a guide (``own_pulse`` False).

    Returns ``protocol``, ``title``, ``pulse_key``, ``pulse_title``, ``own_pulse``,
    ``scored`` (points, or values against limits), ``notes`` (the protocol's estimates) and
    ``score``: the pulse's entry of score.json (the ``score_pulse`` hook's answer: criteria
    with their colours or limits, points), ``geometry``: the protocol's static geometry score
    of the run's seat (None for a protocol without one). The same measures and scoring hooks
    :func:`bmh.protocols.run_protocol` calls for each pulse."""
    found = protocol_of_pulse(pulse_file)
    own = found is not None
    proto, key = found if found is not None else (PROTOCOLS[GUIDE_PULSE[0]], GUIDE_PULSE[1])
    ms, win = resolve(proto.measures)(responses, summary)
    score = resolve(proto.score_pulse)(key, ms, win, float(responses["time_s"].values[-1]))
    i = proto.pulses.index(key)
    return {"protocol": proto.name, "title": proto.title, "pulse_key": key,
            "pulse_title": proto.pulse_titles[i] if i < len(proto.pulse_titles) else key,
            "own_pulse": own, "scored": proto.scored, "notes": list(proto.notes), "score": score,
            "geometry": None if proto.geometry is None else resolve(proto.geometry)(summary)}


def list_protocols() -> list[Protocol]:
    """All protocols, by name."""
    return [PROTOCOLS[k] for k in sorted(PROTOCOLS)]


def get_protocol(name: str) -> Protocol:
    """The protocol ``name``; :class:`InputError` naming the known ones otherwise."""
    try:
        return PROTOCOLS[name]
    except KeyError:
        raise InputError(f"protocol {name!r}: unknown, expected one of "
                         f"{', '.join(sorted(PROTOCOLS))}") from None
