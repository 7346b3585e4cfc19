"""Seats side by side (``bmh compare``): one protocol or one pulse on each seat, one report.

``compare(["seat_yielding_1970s", "my_seat.toml"], out="cmp")`` runs the Euro NCAP whiplash
protocol on both and writes ``cmp/report.html`` and ``cmp/compare.json``
(:mod:`bmh.compare.runner`; the page: :mod:`bmh.compare.report`; docs/seats.md).
"""

from __future__ import annotations

from bmh.compare.runner import CompareResult, SeatResult, compare

__all__ = ["CompareResult", "SeatResult", "compare"]
