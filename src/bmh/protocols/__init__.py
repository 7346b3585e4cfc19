"""Consumer-test and regulatory protocols: Euro NCAP whiplash 2026, IIHS/IIWPG, FMVSS 202a.

``list_protocols()`` names what is available; ``run_protocol(name, ...)`` runs a protocol's
pulses on a seat and writes the score and the report (docs/protocols.md); ``assess_run(responses,
summary, pulse)`` assesses one run by the protocol of its pulse (the workbench's table).
"""

from __future__ import annotations

from typing import Any

from bmh.protocols.registry import PROTOCOLS, assess_run, get_protocol, list_protocols, protocol_of_pulse

__all__ = ["PROTOCOLS", "assess_run", "get_protocol", "list_protocols", "protocol_of_pulse", "run_protocol"]


def run_protocol(name: str, **kwargs: Any) -> Any:
    """Run protocol ``name``; see :func:`bmh.protocols.runner.run_protocol`."""
    from bmh.protocols.runner import run_protocol as _run

    return _run(name, **kwargs)
