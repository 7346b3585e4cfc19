"""The schema of ``summary.json``: every numeric path a target file may name, with its unit.

A target's ``quantity`` is a dotted path into the summary of a run (``summary.json``,
:func:`bmh.responses.summarize` plus the ``criteria`` object of
:func:`bmh.criteria.criteria_summary`). This module lists those paths and the unit of the
number found there, so that a targets file is checked like a model file: an unknown path
(a typo) or a unit that is not the summary's unit is an error when the file is loaded,
never a silently missing value.

Paths with a placeholder in angle brackets stand for a family: ``<joint>`` is any joint
name of the model (known only with the model, so any identifier is accepted there).
``python -m bmh.summary_schema`` prints the schema as a Markdown table
(docs/summary_schema.md is that table; a test keeps the two in step).

A test runs the shipped case and checks that every number in its summary is described
here and every path here exists in it -- add the path here when the summary grows.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from functools import cache


@dataclass(frozen=True)
class SummaryPath:
    path: str
    unit: str
    description: str
    #: present only in some runs (e.g. ``pulse.record.*``: a pulse file longer than the run)
    optional: bool = False


JOINT = "<joint>"
MUSCLE = "<muscle_group>"
BELT = "<belt_segment>"
_IDENT = r"[A-Za-z0-9_]+"


@cache
def summary_paths() -> tuple[SummaryPath, ...]:
    """Every numeric path of the summary (placeholders for families)."""
    # imported here: bmh.responses pulls in the dynamics core, not needed to read the list
    from bmh.criteria import CRITERIA
    from bmh.responses import CHANNELS, EVENTS

    rows = [
        SummaryPath("model.total_mass_kg", "kg", "total mass of the occupant model"),
        SummaryPath("pulse.delta_v_kmh", "km/h", "sled delta-V, integral of the sled acceleration"),
        SummaryPath("pulse.peak_accel_g", "g", "peak sled acceleration"),
        SummaryPath("pulse.mean_accel_g", "g", "mean sled acceleration = delta-V / duration"),
        SummaryPath("pulse.duration_s", "s", "pulse duration (acceleration >= 0.1 % of its peak)"),
        SummaryPath("pulse.window_end_s", "s", "end of the simulated window the pulse metrics are taken over"),
    ]
    rows += [SummaryPath(f"pulse.record.{k}", unit, f"{what}, over the whole pulse record (only when the "
                                                    "record is longer than the run)", optional=True)
             for k, unit, what in (("delta_v_kmh", "km/h", "sled delta-V"), ("peak_accel_g", "g", "peak sled acceleration"),
                                   ("mean_accel_g", "g", "mean sled acceleration"), ("duration_s", "s", "pulse duration"),
                                   ("end_s", "s", "end of the pulse record"))]
    for ch, (unit, long) in CHANNELS.items():
        rows += [
            SummaryPath(f"peaks.{ch}.max", unit, f"largest value of {long}"),
            SummaryPath(f"peaks.{ch}.min", unit, f"smallest value of {long}"),
            SummaryPath(f"peaks.{ch}.t_max_s", "s", f"time of the largest value of {ch}"),
            SummaryPath(f"peaks.{ch}.t_min_s", "s", f"time of the smallest value of {ch}"),
        ]
    # the events as their registry declares them (bmh.responses.EVENTS)
    rows += [SummaryPath(f"events.{e.key}", "s", e.description) for e in EVENTS.values()]
    rows += [
        SummaryPath("head_retraction.time_s", "s", "time of maximum head retraction (= events.max_head_retraction_s)"),
        SummaryPath("head_retraction.value_m", "m", "oc_rel_t1_x_m at that time (- = OC rearward of T1)"),
        SummaryPath("head_retraction.window_end_s", "s",
                    "end of the S-shape window: first time the head is extended relative to T1 beyond the threshold"),
        SummaryPath("head_retraction.threshold_deg", "deg", "head-T1 extension that ends the S-shape window"),
        SummaryPath("head_retraction.min_rearward_m", "m",
                    "least rearward OC travel relative to T1 that counts as a retraction"),
        SummaryPath("head_retraction.upper_neck_rot_deg", "deg",
                    "sum of the OC-C1 and C1-C2 rotations at the retraction (+ extension, - flexion)"),
        SummaryPath("head_retraction.lower_neck_rot_deg", "deg",
                    "sum of the C2-C3 ... C7-T1 rotations at the retraction (+ extension, - flexion)"),
        SummaryPath("seat.backset_mm", "mm", "realised backset of the head restraint at t = 0 (null without one)"),
        SummaryPath("seat.height_mm", "mm", "head-restraint top above the top of the head (null without one)"),
        SummaryPath("seat.back_angle_deg", "deg", "seat-back face from vertical (+ reclined)"),
        SummaryPath("seat.cushion_angle_deg", "deg", "cushion (seat pan) from horizontal (+ front up)"),
        SummaryPath("seat.torso_angle_deg", "deg",
                    "torso line (H-point = hip joint centre to the C7-T1 joint centre) from vertical at t = 0 "
                    "(+ reclined)"),
        SummaryPath("seat.head_angle_deg", "deg",
                    "head rotation at t = 0 from its orientation in the model's reference posture (+ rearward)"),
        SummaryPath("seat.recline_deg", "deg",
                    "seating: turn of the torso line for the seat back's change from the [seating] back angle"),
        SummaryPath("seat.pelvis_turn_deg", "deg", "seating: part of that recline placed as a turn of the pelvis"),
        SummaryPath("seat.spine_recline_deg", "deg", "seating: bending of the spine joints (sum) for the rest"),
        SummaryPath("seat.thigh_turn_deg", "deg",
                    "seating: hip turn of the thighs for the cushion's change from the [seating] cushion angle"),
        SummaryPath("seat.residual_force_n", "N", "largest force residual of the initial balance (root x, z)"),
        SummaryPath("seat.residual_moment_nm", "N*m",
                    "largest moment residual of the initial balance (root rotation, joints, seat hinges)"),
        SummaryPath("seat.seatback_rot_max_deg", "deg", "largest seat-back rotation relative to the sled"),
        SummaryPath("seat.seatback_rot_final_deg", "deg", "seat-back rotation at the end of the run"),
        SummaryPath("seat.active_head_restraint.mode", "1",
                    "active head restraint ([head_restraint.active]; absent without one): reactive or pyrotechnic", optional=True),
        SummaryPath("seat.active_head_restraint.pivot_xz_mm", "mm",
                    "pivot of its linkage at t = 0 (found from the stated travel and forward tilt)", optional=True),
        SummaryPath("seat.active_head_restraint.radius_mm", "mm", "from that pivot to the top of the pad's front face", optional=True),
        SummaryPath("seat.active_head_restraint.travel_forward_mm", "mm", "stated forward travel of the pad top", optional=True),
        SummaryPath("seat.active_head_restraint.travel_up_mm", "mm", "stated upward travel of the pad top", optional=True),
        SummaryPath("seat.active_head_restraint.forward_tilt_deg", "deg", "stated forward tilt of the pad at full travel", optional=True),
        SummaryPath("seat.active_head_restraint.deployment_time_ms", "ms", "stated time from the trigger to full travel", optional=True),
        SummaryPath("seat.active_head_restraint.trigger_load_n", "N",
                    "reactive trigger: the occupant's normal force on the seat back (null: pyrotechnic)", optional=True),
        SummaryPath("seat.active_head_restraint.trigger_time_set_ms", "ms", "pyrotechnic trigger time (null: reactive)", optional=True),
        SummaryPath("seat.active_head_restraint.static_back_load_n", "N",
                    "the occupant's normal force on the seat back at rest (t = 0)", optional=True),
        SummaryPath("seat.active_head_restraint.triggered", "1", "whether the restraint fired during the run", optional=True),
        SummaryPath("seat.active_head_restraint.trigger_time_ms", "ms", "time it fired (null: never)", optional=True),
        SummaryPath("seat.active_head_restraint.full_travel_time_ms", "ms",
                    "first sample at which the pad top has 0.99 of the stated travel relative to the seat back", optional=True),
        SummaryPath("seat.active_head_restraint.deployment_duration_ms", "ms", "full_travel_time_ms - trigger_time_ms", optional=True),
        SummaryPath("seat.active_head_restraint.travel_forward_end_mm", "mm",
                    "forward travel of the pad top relative to the seat back at the end of the run", optional=True),
        SummaryPath("seat.active_head_restraint.travel_up_end_mm", "mm", "upward travel of the pad top at the end", optional=True),
        SummaryPath("seat.active_head_restraint.travel_max_mm", "mm", "largest travel of the pad top during the run", optional=True),
        SummaryPath("ramping.window_end_s", "s", "end of the ramping window (pelvis leaves the seat back)"),
        SummaryPath("ramping.t1_rise_m", "m", "largest upward displacement of T1sp in the ramping window"),
        SummaryPath("ramping.t1_rise_t_s", "s", "time of that T1 rise"),
        SummaryPath("ramping.ic_rise_m", "m", "largest upward displacement of IC in the ramping window"),
        SummaryPath("ramping.ic_rise_t_s", "s", "time of that IC rise"),
    ]
    rows += [SummaryPath(f"torso_max_rotation_deg.TS{i}", "deg",
                         f"largest (signed) rotation of torso segment TS{i} vs the sled (Table 4)")
             for i in range(1, 6)]
    rows += [
        SummaryPath("end_stops.max_excursion_deg", "deg", "largest rotation of any joint beyond its ROM limit"),
        SummaryPath(f"end_stops.excursion_deg.{JOINT}", "deg", "rotation of that joint beyond its ROM limit"),
        SummaryPath(f"end_stops.first_reached_s.{JOINT}", "s",
                    "first time that joint is beyond its ROM limit (null: never)"),
        SummaryPath("end_stops.n_engagements", "1",
                    "number of end-stop engagements (intervals of a joint beyond a ROM limit; end_stops.engagements)"),
        SummaryPath("end_stops.n_limb_engagements", "1", "of those, engagements of limb joints (arms, legs)"),
        SummaryPath(f"muscles.{MUSCLE}.onset_s", "s",
                    "first time the group's flexor or extensor activation exceeds 0.01 (null: never; only a model with [muscles])",
                    optional=True),
        SummaryPath(f"muscles.{MUSCLE}.flexor_activation_max", "1", "largest activation of the group's flexors", optional=True),
        SummaryPath(f"muscles.{MUSCLE}.extensor_activation_max", "1", "largest activation of the group's extensors", optional=True),
        SummaryPath(f"muscles.{MUSCLE}.moment_max_nm", "N*m", "largest net muscle moment (+ = extension)", optional=True),
        SummaryPath(f"muscles.{MUSCLE}.moment_max_t_s", "s", "its time", optional=True),
        SummaryPath(f"muscles.{MUSCLE}.moment_min_nm", "N*m", "smallest net muscle moment (most flexing)", optional=True),
        SummaryPath(f"muscles.{MUSCLE}.moment_min_t_s", "s", "its time", optional=True),
        SummaryPath(f"belt.{BELT}.first_loaded_s", "s",
                    "first time the belt segment's tension exceeds 10 N (null: never; only an environment with [belt])",
                    optional=True),
        SummaryPath(f"belt.{BELT}.tension_max_n", "N", "largest tension of the belt segment", optional=True),
        SummaryPath(f"belt.{BELT}.tension_max_t_s", "s", "its time", optional=True),
        SummaryPath("artefacts.n_criteria_near_limb_end_stop", "1",
                    "criteria whose peak lies within 5 ms of a limb end-stop engagement (possible model artefacts; "
                    "with the criteria only)", optional=True),
    ]
    rows += [SummaryPath("seat_contact.worst_loss_during_pulse_s", "s",
                         "longest loss of seat contact during the pulse of any contact group in contact at t = 0")]
    for g, what in (("seat_back", "the seat back"), ("pelvis_on_back", "the pelvis on the seat back"),
                    ("pelvis_on_pan", "the pelvis on the seat pan"),
                    ("thighs_on_pan", "the thighs on the seat pan"),
                    ("seat_pan", "the seat pan (every occupant body on it)")):
        rows += [
            SummaryPath(f"seat_contact.{g}.initial_force_n", "N", f"normal force of {what} at t = 0"),
            SummaryPath(f"seat_contact.{g}.longest_loss_during_pulse_s", "s",
                        f"longest loss of contact of {what} during the pulse"),
            SummaryPath(f"seat_contact.{g}.longest_loss_whole_run_s", "s",
                        f"longest loss of contact of {what} over the whole run"),
            SummaryPath(f"seat_contact.{g}.loss_start_s", "s", "start of that loss during the pulse (null: none)"),
            SummaryPath(f"seat_contact.{g}.loss_start_whole_run_s", "s", "start of that loss over the run (null: none)"),
        ]
    from bmh.head_neck import STEMPER_QUANTITIES, stemper_key

    for q in STEMPER_QUANTITIES:
        k, unit = stemper_key(q), ("mm" if q.endswith("retraction") else "deg")
        rows += [
            SummaryPath(f"stemper.{k}.iso18571", "1", f"ISO/TS 18571 rating of {q} vs the Stemper 2004 corridor mean "
                        "(head-neck component case only)", optional=True),
            SummaryPath(f"stemper.{k}.inside_fraction", "1", f"fraction of the {q} corridor samples with the model "
                        "inside (head-neck component case only)", optional=True),
            SummaryPath(f"stemper.{k}.model_peak", unit, f"model peak of {q} over the corridor span", optional=True),
            SummaryPath(f"stemper.{k}.corridor_mean_peak", unit, f"peak of the {q} corridor mean", optional=True),
        ]
    # the criteria as their registry declares them (bmh.criteria.CRITERIA)
    rows += [SummaryPath(f"criteria.{c.key}", c.unit or "", c.description)
             for c in CRITERIA.values() if c.in_schema]
    return tuple(rows)


@cache
def _patterns() -> tuple[tuple[re.Pattern[str], SummaryPath], ...]:
    return tuple((re.compile(re.escape(p.path).replace(re.escape(JOINT), _IDENT).replace(re.escape(MUSCLE), _IDENT)
                        .replace(re.escape(BELT), _IDENT) + r"\Z"), p)
                 for p in summary_paths())


def find(path: str) -> SummaryPath | None:
    """The schema entry of a concrete summary path (None if the summary has no such number)."""
    for pat, entry in _patterns():
        if pat.match(path):
            return entry
    return None


def nearest(path: str, n: int = 1) -> list[str]:
    """The schema paths closest to ``path`` (for a 'did you mean' in error messages)."""
    names = [p.path for p in summary_paths()]
    close = difflib.get_close_matches(path, names, n=n, cutoff=0.0)
    return close


def markdown() -> str:
    """The schema as a Markdown table (docs/summary_schema.md)."""
    lines = [
        "# summary.json: the numbers a target may name",
        "",
        "Generated by `python -m bmh.summary_schema` from `src/bmh/summary_schema.py`; a test keeps",
        "this file in step with the code. A target's `quantity` (targets files, docs/calibration.md)",
        "is one of these paths and its `unit` is the unit listed here. `<joint>` stands for any",
        "joint name of the model. Criteria entries are objects; the path names their `value`.",
        "",
        "| path | unit | meaning |",
        "|---|---|---|",
    ]
    lines += [f"| `{p.path}` | {p.unit} | {p.description} |" for p in summary_paths()]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover - documentation generator
    print(markdown(), end="")
