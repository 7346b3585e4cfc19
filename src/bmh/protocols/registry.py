"""The protocols bmh knows, by name."""

from __future__ import annotations

from dataclasses import dataclass

from bmh.errors import InputError


@dataclass(frozen=True)
class Protocol:
    name: str
    title: str
    pulses: tuple[str, ...]  # pulse keys -> built-in pulse names in bmh/data/pulses
    pulse_files: tuple[str, ...]
    scored: bool  # True: points; False: values against (partly unverified) limits
    description: str


PROTOCOLS: dict[str, Protocol] = {
    "euroncap-whiplash": Protocol(
        "euroncap-whiplash", "Euro NCAP rear impact (whiplash) 2026", ("mid", "high"),
        ("euroncap-mid", "euroncap-high"), True,
        "Rear-Mid 16 km/h and Rear-High 24 km/h sled pulses, scored as the official Euro NCAP "
        "2026 calculator scores them, plus the static front-seat geometry"),
    "iihs-iiwpg": Protocol(
        "iihs-iiwpg", "IIHS / IIWPG rear dynamic test (16 km/h)", ("iiwpg",), ("iiwpg-16",),
        False,
        "seat design parameters (T1 x-acceleration, head-restraint contact time) and neck "
        "forces; rating thresholds unverified: values only"),
    "fmvss202a": Protocol(
        "fmvss202a", "FMVSS 202a dynamic option (17.3 km/h)", ("dynamic",), ("fmvss202a",),
        False, "head-to-torso rotation (limit 12 deg) and HIC15 (limit 500)"),
}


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
