"""What a run's figures and viewer draw beside the model's curves: reference values and limits.

A JARI run (an environment whose name starts with ``jari_rigid_seat``: the rigid-seat sled
test of the seed paper) is compared with

* the seed paper's BMH model (Himmetoglu et al. 2009, Table 4 BMH column, the section 4
  events at 89 ms and 175 ms, the section 2.2 pulse) and the representative volunteer of
  Table 4 (Ono et al. 1999 via the paper): the ``value`` targets of
  ``data/targets/himmetoglu2009_bmh.toml`` and ``data/targets/representative_volunteer.toml``;
* the plausibility ranges of the same targets file (``kind = "range"``, the case itself, not
  a scenario): peak head extension relative to T1, peak T1 rearward displacement, T1 rise.

Any run at the volunteer severity (delta-V <= 10 km/h) also gets the neck-moment limits of
``bmh validate``'s severity sweep: |upper- and lower-neck My| below the Nkm intercepts
(:data:`bmh.criteria.NKM_INTERCEPTS`, 88.1 N m flexion, 47.5 N m extension).

The numbers are read from those data files (their sources are written there), so the
figures and the calibration use the same values. Every reference carries the model's
value from the run's summary beside it; a range the model leaves is marked as crossed.
Other environments at higher severity have none (an empty list).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from typing import Any

from bmh.summary_paths import lookup

__all__ = ["Reference", "applies_to", "run_references"]

#: the target files drawn for a JARI run, with the label of each one's values
_FILES = (
    ("himmetoglu2009_bmh.toml", "paper (BMH model)"),
    ("representative_volunteer.toml", "volunteer (Table 4)"),
)
_JARI_PREFIX = "jari_rigid_seat"


@dataclass(frozen=True)
class Reference:
    """One reference value or plausibility range, and the model's value of the same quantity.

    ``quantity`` is a summary path (``torso_max_rotation_deg.TS1``, ``events.*``, ...);
    ``value`` (kind "value") or ``lower``/``upper`` (kind "range") are in ``unit``, as is
    ``model`` (None when the run's summary lacks it, e.g. an event that did not occur).
    ``model_time_s`` is the time of a peak's model value, when the summary has it.
    """

    name: str
    quantity: str
    kind: str
    value: float | None
    lower: float | None
    upper: float | None
    unit: str
    source: str
    label: str
    model: float | None
    model_time_s: float | None = None

    @property
    def crossed(self) -> bool:
        """A range whose bounds the model's value leaves (a value target is never "crossed")."""
        if self.kind != "range" or self.model is None:
            return False
        lo = -math.inf if self.lower is None else self.lower
        hi = math.inf if self.upper is None else self.upper
        return not lo <= self.model <= hi


def applies_to(environment_name: str) -> bool:
    """True for the JARI rigid-seat environments (the seed paper's test)."""
    return str(environment_name).startswith(_JARI_PREFIX)


def _read(filename: str) -> list[Mapping[str, Any]]:
    text = resources.files("bmh").joinpath("data", "targets", filename).read_text(encoding="utf-8")
    return list(tomllib.loads(text).get("targets", []))


def _number(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def _model_value(summary: Mapping[str, Any], path: str) -> tuple[float | None, float | None]:
    """The summary's number at ``path`` and, for a peak (``peaks.<ch>.max``/``.min``), its time."""
    v = lookup(summary, path)
    head, _, last = path.rpartition(".")
    t = lookup(summary, f"{head}.t_{last}_s") if head.startswith("peaks.") and last in ("max", "min") else None
    return v, t


#: the volunteer severity [km/h]: at most this delta-V the neck-moment limits apply (the
#: JARI tests were non-injurious volunteer tests; bmh.validation.severity.VOLUNTEER_MAX_KMH)
VOLUNTEER_MAX_KMH = 10.0
_NKM_SOURCE = ("Nkm intercepts (Schmitt, Muser, Walz, Niederer 2002, Traffic Inj. Prev. 3:117, as quoted by "
               "Schmitt et al., Trauma Biomechanics, 4.4.3): a plausibility limit of a non-injurious run at "
               "<= 10 km/h, as in bmh validate's severity sweep")


def _neck_moment_limits(summary: Mapping[str, Any]) -> list[Reference]:
    """|upper- and lower-neck My| below the Nkm intercepts (flexion: + My; extension: - My),
    for a run at the volunteer severity (delta-V <= :data:`VOLUNTEER_MAX_KMH`)."""
    from bmh.criteria import NKM_INTERCEPTS

    dv = lookup(summary, "pulse.delta_v_kmh")
    if dv is None or dv > VOLUNTEER_MAX_KMH + 1e-9:
        return []
    out = []
    for where in ("upper", "lower"):
        for side, path, lo, hi in (("flexion", "max", None, NKM_INTERCEPTS.moment_flexion_nm),
                                   ("extension", "min", -NKM_INTERCEPTS.moment_extension_nm, None)):
            q = f"peaks.{where}_neck_my_nm.{path}"
            model, t = _model_value(summary, q)
            if model is None:
                continue
            out.append(Reference(name=f"{where}-neck {side} moment", quantity=q, kind="range", value=None,
                                 lower=lo, upper=hi, unit="N*m", source=_NKM_SOURCE, label="plausibility range",
                                 model=model, model_time_s=t))
    return out


def run_references(environment_name: str, summary: Mapping[str, Any] | None) -> list[Reference]:
    """The references of a run in ``environment_name`` with the model's values of ``summary``
    (empty for an environment without references, or without a summary): the paper's and the
    volunteer's values and ranges of a JARI run, and for any run at the volunteer severity the
    neck-moment limits."""
    if summary is None:
        return []
    out: list[Reference] = []
    if applies_to(environment_name):
        out += _paper_references(summary)
    return out + _neck_moment_limits(summary)


def _paper_references(summary: Mapping[str, Any]) -> list[Reference]:
    out: list[Reference] = []
    for filename, label in _FILES:
        for t in _read(filename):
            if t.get("scenario"):
                continue  # another case (e.g. the 35 km/h run), not this one
            kind = str(t.get("kind", "value"))
            quantity = str(t["quantity"])
            model, t_model = _model_value(summary, quantity)
            out.append(Reference(
                name=str(t["name"]), quantity=quantity, kind=kind, value=_number(t.get("value")),
                lower=_number(t.get("lower")), upper=_number(t.get("upper")), unit=str(t["unit"]),
                source=str(t.get("source", "")), label="plausibility range" if kind == "range" else label,
                model=model, model_time_s=t_model))
    return out
