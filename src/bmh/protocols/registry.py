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
           "head rebound velocity: bmh definition (Euro NCAP's not retrieved)")))
register_protocol(Protocol(
    "iihs-iiwpg", "IIHS / IIWPG rear dynamic test (16 km/h)", ("iiwpg",), ("iiwpg-16",),
    False,
    "seat design parameters (T1 x-acceleration, head-restraint contact time) and neck "
    "forces; rating thresholds unverified: values only",
    measures=f"{_M}:iiwpg_measures", score_pulse=f"{_S}:score_iiwpg", report_pulse=f"{_R}:pulse_iiwpg",
    notes=("all IIWPG/IIHS thresholds are unverified recollections: values only, no verdict",)))
register_protocol(Protocol(
    "fmvss202a", "FMVSS 202a dynamic option (17.3 km/h)", ("dynamic",), ("fmvss202a",),
    False, "head-to-torso rotation (limit 12 deg) and HIC15 (limit 500)",
    measures=f"{_M}:fmvss202a_measures", score_pulse=f"{_S}:score_fmvss", report_pulse=f"{_R}:pulse_fmvss",
    notes=("limits 12 deg and HIC15 500 sourced (49 CFR 571.202a S4.3.1); the occupant is not the "
           "Hybrid III 50th the regulation prescribes",)))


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
