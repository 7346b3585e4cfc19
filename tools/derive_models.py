"""Derive the component and physiological model files from the shipped ones.

- ``head_neck.toml`` (Stemper 2004 head-neck case) from ``bmh50m.toml``: the bodies TS1,
  C7..C1, head and the neck joints with their values and sources copied line by line; the
  neck damping held at its passive pre-activation level ``damping_a`` (a PMHS neck has no
  muscle response); no calibration bounds; landmarks t1sp, oc, head_cg, head_top and an
  ``ic`` on TS1 (required by the responses).
- ``bmh50m_physio_first_estimate.toml`` from ``bmh50m_first_estimate.toml``: the neck
  stiffness inside the per-level in-vivo bounds of ``bmh.validation.components`` (values
  and bounds written here, with their reasons), end stops stiffer than the joints, muscle
  damping onsets bounded by the EMG onsets and the active plateau never below the passive
  level.

- ``bmh50m_active.toml`` from ``bmh50m.toml``: the same occupant with the reflex neck and
  lumbar muscle groups of :data:`MUSCLES` (bmh.laws "active muscles"), not recalibrated.
- ``bmh50m_soft_limbs.toml`` from ``bmh50m.toml``: the same occupant with shoulder, elbow, hip
  and knee on the progressive limb law (``progressive_limit``, issue 20 item 2; hip and knee
  with the Anderson & Pandy 1999 coefficients, shoulder and elbow with stated stand-ins), every
  other line unchanged. Not the default occupant: with it two of the calibration targets of
  bmh50m miss at 35 km/h (docs/model.md, "Limb laws").

``python tools/derive_models.py`` prints what would change; ``--write`` writes the files.
Rerun after a change of bmh50m.toml / bmh50m_first_estimate.toml (tests/test_components.py
checks that head_neck.toml carries bmh50m's values).
"""

from __future__ import annotations

import argparse
import re
import tomllib
from pathlib import Path

MODELS = Path(__file__).resolve().parent.parent / "src" / "bmh" / "data" / "models"

NECK_BODIES = ("ts1", "c7", "c6", "c5", "c4", "c3", "c2", "c1", "head")
NECK_JOINTS = ("c7_t1", "c6_c7", "c5_c6", "c4_c5", "c3_c4", "c2_c3", "c1_c2", "oc_c1")


def _block(lines: list[str], header: str) -> list[str]:
    i = lines.index(header)
    out = [lines[i]]
    for ln in lines[i + 1:]:
        if not ln.strip() or ln.startswith(("[", "#")):
            break
        out.append(ln)
    return out


def _strip_bounds(ln: str) -> str:
    return re.sub(r', bounds = \[[^\]]*\], bounds_source = "[^"]*"', "", ln)


def head_neck_text() -> str:
    text = (MODELS / "bmh50m.toml").read_text()
    lines, data = text.splitlines(), tomllib.loads(text)
    out = [
        "# Isolated head-neck on a fixed T1 (Stemper et al. 2004 PMHS set-up), derived from bmh50m",
        "# by tools/derive_models.py (do not edit by hand: rerun it after a change of bmh50m.toml).",
        "# Bodies TS1 (T1..T3, the root, welded to the mini-sled by the environment: [meta] root_fixed)",
        "# and C7..C1 and the head, with their joints, exactly as in bmh50m.toml (values and sources",
        "# copied; the calibrated neck of bmh50m is what this case validates). Differences:",
        "#  - passive neck: the damping schedule of the neck joints is replaced by its passive",
        "#    pre-activation level damping_a, held constant (PMHS: no muscle response);",
        "#  - no calibration bounds (the case is not calibrated by itself; other models' necks are",
        "#    given to it as overrides: bmh.validation.components.head_neck_overrides);",
        "#  - no torso, pelvis, limbs, seat contact surfaces; the landmark `ic` (required by the",
        "#    responses) is put on TS1, so the pelvis channels read the (zero) motion of the fixed T1.",
        "", "[meta]", 'name = "head_neck"',
        'description = "BMH head and neck on a fixed T1 (derived from bmh50m; passive neck) -- Stemper 2004 component case"',
        'root = "ts1"', ""]
    for b in NECK_BODIES:
        out += [_strip_bounds(ln) for ln in _block(lines, f"[bodies.{b}]")] + [""]

    def passive(blk: list[str], where: str, ca: float) -> list[str]:
        res = []
        for ln in blk:
            key = ln.split("=")[0].strip()
            if key in ("damping_b", "damping_c"):
                res.append(f'{key} = {{ value = {ca}, unit = "N*m*s/rad", source = "DERIVED: bmh50m {where}.damping_a '
                           '(passive level before the muscle onset), held constant: a PMHS neck has no muscle response" }')
            else:
                res.append(_strip_bounds(ln))
        return res

    out += passive(_block(lines, "[neck_defaults]"), "neck_defaults", data["neck_defaults"]["damping_a"]["value"]) + [""]
    for j in NECK_JOINTS:
        jd = data["joints"][j]
        ca = jd["damping_a"]["value"] if "damping_a" in jd else data["neck_defaults"]["damping_a"]["value"]
        out += passive(_block(lines, f"[joints.{j}]"), f"joints.{j}", ca) + [""]
    out += ["# ---------------------------------------------------------------- landmarks"]
    for p in ("t1sp", "oc", "head_cg", "head_top"):
        out += _block(lines, f"[points.{p}]")
    c = data["joints"]["c7_t1"]["centre"]["value"]
    out += ["[points.ic]", 'body = "ts1"',
            (f'at = {{ value = [{c[0]}, {c[1]}], unit = "mm", source = "estimate: no pelvis in the head-neck model; '
             'at the C7-T1 centre on the fixed T1 so the IC channels read zero" }'), "",
            "# no contact surfaces: the head-neck touches nothing", "[contact_surfaces]", "", "[contact_laws]", ""]
    return "\n".join(out)


BSTIFF = ("DERIVED: per-level in-vivo bounds from in-vitro segment data (bmh.validation.components."
          "physiological_stiffness_bounds: lower = smallest secant, upper = 2 x largest end tangent of Panjabi 2001 / "
          "Nightingale 2007; factor 2 reasoned in that module)")
EMG_NECK = ("SRC: neck EMG onsets 59 ms (SCM, O'Driscoll et al. 2019, Chin J Traumatol) and 65.6 ms (Magnusson et al. "
            "1999, Eur Spine J 8:118) after the impact: the muscle damping starts no earlier; t1 bounds below t2 bounds "
            "so every sample is ordered")
EMG_TRUNK = ("SRC: trunk EMG onsets: erector spinae 84 ms (O'Driscoll et al. 2019), initial muscle activity 90-120 ms "
             "(Szabo & Welcher 1996, SAE 962432): the trunk muscle damping starts no earlier than 84 ms; t1 bounds below "
             "t2 bounds so every sample is ordered")
PASSIVE = ("estimate: passive level before the muscles switch on: up to 5 N m s/rad; the active plateau (damping_b) "
           "starts at 5, so the damping cannot switch 'off' while the muscles are active (no b < a)")
ACTIVE = ("estimate: active plateau after the EMG onset, at least the largest passive level (5 N m s/rad) so the "
          "muscles never make the joint less damped than at rest; up to ~3x the critical damping of the body above the joint")
NPASSIVE = ("estimate: passive intervertebral damping before the neck muscles switch on: up to 3 N m s/rad; the active "
            "plateau (damping_b) starts at 3, so the damping cannot switch 'off' while the muscles are active")
NACTIVE = ("estimate: active neck plateau after the EMG onset, at least the largest passive level (3 N m s/rad), up to "
           "braced neck muscles")


def _setq(line: str, key: str, value=None, source=None, bounds=None, bsrc=None) -> str:
    m = re.match(rf'^{key} = \{{ value = ([^,]+), unit = "([^"]+)", source = "(.*?)"'
                 r'(, bounds = \[([^\]]+)\], bounds_source = "(.*)")? \}$', line)
    if not m:
        raise SystemExit(f"cannot parse: {line}")
    v, unit, s0, _, b0, bs0 = m.groups()
    txt = f'{key} = {{ value = {value if value is not None else v}, unit = "{unit}", source = "{source or s0}"'
    b, bs = bounds or b0, bsrc or bs0
    if b is not None:
        txt += f', bounds = [{b}], bounds_source = "{bs}"'
    return txt + " }"


def physio_text() -> str:
    lines = (MODELS / "bmh50m_first_estimate.toml").read_text().splitlines()
    out, table = [], None
    for ln in lines:
        if ln.startswith("["):
            table = ln.strip("[]")
        key = ln.split("=")[0].strip() if "=" in ln else ""
        if table == "meta" and key == "name":
            ln = 'name = "bmh50m_physio_first_estimate"'
        elif table == "meta" and key == "description":
            ln = ('description = "BMH model, 50th-percentile male: first estimates with a physiological neck (per-level '
                  'stiffness inside in-vivo bounds from segment data) and muscle damping constrained by the EMG onsets -- '
                  'the starting point of a recalibration (issue 10); NOT calibrated"')
        elif table in ("joints.l3_l4", "joints.t11_t12", "joints.t5", "joints.t3"):
            if key == "damping_a":
                ln = _setq(ln, key, bounds="0.5, 5.0", bsrc=PASSIVE)
            elif key == "damping_b":
                ln = _setq(ln, key, bounds="5.0, 60.0", bsrc=ACTIVE)
            elif key == "damping_t1":
                ln = _setq(ln, key, bounds="84.0, 110.0", bsrc=EMG_TRUNK)
        elif table == "neck_defaults":
            if key == "stiffness":
                ln = _setq(ln, key, value="43.0",
                           source="estimate: geometric mean of its bounds (0.75 N m/deg per level); C2-C3 ... C7-T1 share it",
                           bounds="18.7, 100.7", bsrc=BSTIFF + "; the intersection of the C2-C3 ... C7-T1 bounds (C7-T1 = "
                           "C6-C7: no data), so the shared value lies inside every level's bounds")
            elif key == "end_stiffness":
                ln = _setq(ln, key, source="estimate: with the in-ROM torque (9.4 N m at 12.5 deg) and the hardening "
                           "reaches 150 N m ~2.7 deg past the ROM limit (SEED §3.3 mentions 150 N m)",
                           bsrc="estimate: 0.2x to 5x the first estimate; the lower bound (300) is 3x the largest in-range "
                           "stiffness bound (100.7 N m/rad), so the end stop is always stiffer than the joint inside its range")
            elif key == "damping_a":
                ln = _setq(ln, key, bounds="0.1, 3.0", bsrc=NPASSIVE)
            elif key == "damping_b":
                ln = _setq(ln, key, bounds="3.0, 30.0", bsrc=NACTIVE)
            elif key == "damping_t1":
                ln = _setq(ln, key, bounds="59.0, 90.0", bsrc=EMG_NECK)
        elif table in ("joints.c1_c2", "joints.oc_c1"):
            if key == "stiffness":
                ln = _setq(ln, key, value="20.0",
                           source="estimate: geometric mean of its bounds (0.35 N m/deg); OC-C1 and C1-C2 share it",
                           bounds="4.6, 84.8", bsrc=BSTIFF + "; the intersection of the C0-C1 and C1-C2 bounds, so the "
                           "shared value lies inside both")
            elif key == "damping_a":
                ln = _setq(ln, key, bounds="0.1, 3.0", bsrc=NPASSIVE)
            elif key == "damping_b":
                ln = _setq(ln, key, bounds="3.0, 30.0", bsrc=NACTIVE)
        out.append(ln)
    hdr = ["# Physiological first estimate (issue 10), derived from bmh50m_first_estimate by",
           "# tools/derive_models.py (do not edit by hand: rerun it):",
           "#  - neck stiffness inside per-level in-vivo bounds derived from Panjabi 2001 / Nightingale 2007",
           "#    segment data (docs/validation.md, bmh.validation.components), end stops stiffer than the joints;",
           "#  - muscle damping onsets no earlier than the EMG onsets, active plateau never below the passive level.",
           "# Not calibrated: the start of the recalibration under these constraints. bmh50m_first_estimate",
           "# (the start of the shipped calibration) is kept unchanged so that the shipped model stays reproducible.",
           ""]
    return "\n".join(hdr + out) + "\n"


#: the [muscles] tables of bmh50m_active (values, units and sources; docs/model.md "Active muscles")
MUSCLES = """# ---------------------------------------------------------------- active muscles
# Reflex neck and lumbar muscle groups (bmh.laws "active muscles", docs/model.md): each group's
# moment acts between its upper and lower body, so every joint between them carries it; the
# flexors' excitation grows with the extension of the upper body from its angle at t = 0 (the
# extensors' with the flexion) once the onset time (pulse onset + onset_delay) has passed.
# Not recalibrated: the passive laws and the damping schedule are bmh50m's.
[muscles.neck]
upper = "head"
lower = "ts1"
sense = "relative"
law = "reflex_feedback"
onset_delay = { value = 70.0, unit = "ms", source = "estimate: mid-range of the neck EMG onsets after the sled stimulus (SCM 59 ms, trapezius 73 ms: O'Driscoll et al. 2019; 65.6 ms: Magnusson et al. 1999)", bounds = [59.0, 84.0], bounds_source = "SRC: the EMG onsets after the stimulus of the neck and upper-back muscles, 59 ms (SCM) to 84 ms (erector spinae) (O'Driscoll et al. 2019; Magnusson et al. 1999: 65.6 ms)" }
max_flexion_moment = { value = 30.0, unit = "N*m", source = "SRC: male neck maximal voluntary flexion moment 30 +- 6 N m (Fice et al. 2014, Ann Biomed Eng)", bounds = [24.0, 36.0], bounds_source = "SRC: mean +- 1 SD of Fice et al. 2014" }
max_extension_moment = { value = 51.0, unit = "N*m", source = "SRC: male neck maximal voluntary extension moment 51 +- 11 N m (Fice et al. 2014, Ann Biomed Eng)", bounds = [40.0, 62.0], bounds_source = "SRC: mean +- 1 SD of Fice et al. 2014" }
full_activation_angle = { value = 30.0, unit = "deg", source = "estimate: full (maximal voluntary) activation at 30 deg of head-T1 rotation from the initial posture, under half the ~70-80 deg physiological head-neck extension range; no controller gain of a published active HBM could be read", bounds = [10.0, 60.0], bounds_source = "estimate: from a stiff (braced) to a lax reflex" }
activation_time = { value = 10.0, unit = "ms", source = "estimate: the generic Hill-muscle activation time constant of Thelen 2003 (OpenSim Thelen2003Muscle default; not neck-specific)", bounds = [5.0, 30.0], bounds_source = "estimate: 0.5x to 3x the generic value" }
deactivation_time = { value = 40.0, unit = "ms", source = "estimate: the generic Hill-muscle deactivation time constant of Thelen 2003 (OpenSim Thelen2003Muscle default; not neck-specific)", bounds = [20.0, 120.0], bounds_source = "estimate: 0.5x to 3x the generic value" }
max_angular_velocity = { value = 33.0, unit = "rad/s", source = "estimate: maximal shortening velocity 10 optimal fibre lengths/s (Thelen 2003) x ~0.1 m neck-muscle fibre length / ~0.03 m moment arm about the neck joints" }
eccentric_factor = { value = 1.4, unit = "1", source = "estimate: the maximal eccentric force multiplier of the Millard et al. 2013 muscle curves, as used in the Mortensen et al. 2018 OpenSim head-neck model (docs/references.md)" }
force_velocity_curvature = { value = 0.25, unit = "1", source = "estimate: the classical Hill (1938) force-velocity curvature a/F0 = 0.25" }

[muscles.lumbar]
upper = "ts3"
lower = "ts5"
sense = "relative"
law = "reflex_feedback"
onset_delay = { value = 90.0, unit = "ms", source = "estimate: between the erector spinae EMG onset 84 ms after the stimulus (O'Driscoll et al. 2019) and the initial trunk muscle activity 90-120 ms after the lumbar acceleration onset (Szabo & Welcher 1996)", bounds = [84.0, 120.0], bounds_source = "SRC: erector spinae onset 84 ms (O'Driscoll et al. 2019) to 120 ms (Szabo & Welcher 1996)" }
max_flexion_moment = { value = 0.0, unit = "N*m", source = "estimate: the trunk flexors (abdominals) are not active in this model: in a rear impact the trunk extends against the seat back, which carries it; only the lumbar extensors (erector spinae, multifidus) hold the trunk in the rebound" }
max_extension_moment = { value = 250.0, unit = "N*m", source = "estimate: seated trunk extension force 910 +- 272 N (Kocjan & Sarabon 2014) x an assumed ~0.28 m lever of the rig's pad about L5/S1" }
full_activation_angle = { value = 30.0, unit = "deg", source = "estimate: as the neck group (no trunk controller gain of a published active HBM could be read)" }
activation_time = { value = 10.0, unit = "ms", source = "estimate: as the neck group (Thelen 2003 generic)" }
deactivation_time = { value = 40.0, unit = "ms", source = "estimate: as the neck group (Thelen 2003 generic)" }
max_angular_velocity = { value = 20.0, unit = "rad/s", source = "estimate: 10 fibre lengths/s x ~0.1 m erector-spinae fascicle / ~0.05 m moment arm" }
eccentric_factor = { value = 1.4, unit = "1", source = "estimate: as the neck group (Millard et al. 2013)" }
force_velocity_curvature = { value = 0.25, unit = "1", source = "estimate: as the neck group (Hill 1938)" }
"""


def active_physio_text() -> str:
    """bmh50m_active_physio_first_estimate.toml: the start of the shipped calibration
    (bmh50m_physio_first_estimate.toml) with :data:`MUSCLES` appended -- the start of a calibration
    with the muscles on (docs/model.md "Active muscles")."""
    text = physio_text()
    name_line = 'name = "bmh50m_physio_first_estimate"\n'
    assert text.count(name_line) == 1, "bmh50m_physio_first_estimate: expected one [meta] name line"
    text = text.replace(name_line, 'name = "bmh50m_active_physio_first_estimate"\n', 1)
    head = ("# bmh50m_physio_first_estimate with the reflex muscles of bmh50m_active, derived by\n"
            "# tools/derive_models.py (do not edit by hand): the start of a calibration with the muscles on.\n\n")
    return head + text.rstrip("\n") + "\n\n" + MUSCLES


def active_text() -> str:
    """bmh50m_active.toml: bmh50m.toml with its name and description changed and :data:`MUSCLES` appended."""
    text = (MODELS / "bmh50m.toml").read_text()
    head = ("# bmh50m with active (reflex) neck and lumbar muscles, derived from bmh50m.toml by\n"
            "# tools/derive_models.py (do not edit by hand: rerun it after a change of bmh50m.toml).\n"
            "# Everything but [meta] and the [muscles] tables at the end is bmh50m's, calibrated without\n"
            "# muscles: this model is NOT recalibrated with them (docs/model.md \"Active muscles\").\n\n")
    name_line = 'name = "bmh50m"\n'
    assert text.count(name_line) == 1, "bmh50m.toml: expected one [meta] name line"
    text = text.replace(name_line, 'name = "bmh50m_active"\n', 1)
    desc = re.search(r'^description = "(.*)"$', text, flags=re.M)
    assert desc is not None, "bmh50m.toml: expected a [meta] description line"
    text = text.replace(desc.group(0), 'description = "bmh50m with reflex neck and lumbar muscles '
                        '([muscles]; not recalibrated with them) -- ' + desc.group(1).replace("\\", "\\\\") + '"', 1)
    return head + text.rstrip("\n") + "\n\n" + MUSCLES


# the limb joints' law lines of bmh50m_soft_limbs (replacing law, rom, end_stiffness and
# end_hardening of the BMH law; stiffness and damping stay bmh50m's)
_AP = "Anderson & Pandy 1999 (docs/references.md)"
SOFT_LIMB_LAWS: dict[str, list[str]] = {
 "shoulder": [
  'law = "progressive_limit"',
  'rom = { value = [-80.0, 110.0], unit = "deg", source = "estimate: anatomical shoulder range (~60 deg extension, ~160 deg flexion from neutral) measured from the ~20 deg flexed driving posture of the arm: 60 + 20 = 80 deg of extension from the posture; the flexion side kept at the earlier 110 deg; here the deflections where the limit terms reach their reference moments" }',
  f'limit_moment_lower = {{ value = 1.51, unit = "N*m", source = "estimate: stand-in, the hip-extension limit term of {_AP}, k3 = 1.51 N m (the capsule of the other ball-and-socket joint; no sourced shoulder coefficients were found: Engin 1984 / Robbins 1983 values missing)" }}',
  f'limit_rate_lower = {{ value = 21.88, unit = "1/rad", source = "estimate: stand-in, the hip-extension rate of {_AP}, k4 = -21.88 /rad (see limit_moment_lower): x 10 per 6 deg beyond the range" }}',
  'limit_moment_upper = { value = 1.51, unit = "N*m", source = "estimate: as limit_moment_lower (same capsule stand-in on the flexion side; the arm does not reach it in a rear impact)" }',
  'limit_rate_upper = { value = 21.88, unit = "1/rad", source = "estimate: as limit_rate_lower" }',
 ],
 "elbow": [
  'law = "progressive_limit"',
  f'rom = {{ value = [-72.4, 80.0], unit = "deg", source = "estimate: from the ~65 deg flexed posture: full extension plus 7.4 deg (the 0.13 rad beyond straight at which {_AP} put the knee-extension limit term, taken for the elbow) / 145 deg flexion; deflections where the limit terms reach their reference moments" }}',
  f'limit_moment_lower = {{ value = 6.09, unit = "N*m", source = "estimate: stand-in, the knee-extension limit term of {_AP}, k1 = 6.09 N m (the ligament/bony lock of the other hinge at full extension; Hayes & Hatze 1977 elbow values missing)" }}',
  f'limit_rate_lower = {{ value = 33.94, unit = "1/rad", source = "estimate: stand-in, the knee-extension rate of {_AP}, k2 = 33.94 /rad (see limit_moment_lower)" }}',
  f'limit_moment_upper = {{ value = 11.03, unit = "N*m", source = "estimate: stand-in, the knee-flexion limit term of {_AP}, k3 = 11.03 N m (soft-tissue apposition at deep flexion, forearm on upper arm as calf on thigh)" }}',
  f'limit_rate_upper = {{ value = 11.33, unit = "1/rad", source = "estimate: stand-in, the knee-flexion rate of {_AP}, k4 = -11.33 /rad" }}',
 ],
 "hip": [
  'law = "progressive_limit"',
  f'rom = {{ value = [-105.0, 38.7], unit = "deg", source = "DERIVED: the hip limit angles of {_AP} (extension theta1 = -0.6981 rad = -40 deg, flexion theta2 = 1.81 rad = 103.7 deg; + = flexion, as this joint) less the posture\'s hip flexion, estimate: 65 deg (the posture\'s 77 deg between thigh and torso line -- thigh 12 deg above horizontal, torso line 25 deg behind vertical -- less ~12 deg of lumbar flexion / rearward pelvic tilt in a car seat)" }}',
  f'limit_moment_lower = {{ value = 1.51, unit = "N*m", source = "SRC: hip-extension limit term of {_AP}, k3 = 1.51 N m" }}',
  f'limit_rate_lower = {{ value = 21.88, unit = "1/rad", source = "SRC: {_AP}, k4 = -21.88 /rad (the sign is the side)" }}',
  f'limit_moment_upper = {{ value = 2.44, unit = "N*m", source = "SRC: hip-flexion limit term of {_AP}, k1 = -2.44 N m (the sign is the side)" }}',
  f'limit_rate_upper = {{ value = 5.05, unit = "1/rad", source = "SRC: {_AP}, k2 = 5.05 /rad" }}',
 ],
 "knee": [
  'law = "progressive_limit"',
  f'rom = {{ value = [-75.5, 69.5], unit = "deg", source = "DERIVED: the knee limit angles of {_AP} (flexion theta1 = -2.4 rad = -137.5 deg, extension theta2 = 0.13 rad = 7.4 deg; + = extension, as this joint) less the posture\'s knee angle, -62 deg (DERIVED: thigh 12 deg above horizontal, shank 40 deg from vertical)" }}',
  f'limit_moment_lower = {{ value = 11.03, unit = "N*m", source = "SRC: knee-flexion limit term of {_AP}, k3 = 11.03 N m" }}',
  f'limit_rate_lower = {{ value = 11.33, unit = "1/rad", source = "SRC: {_AP}, k4 = -11.33 /rad (the sign is the side)" }}',
  f'limit_moment_upper = {{ value = 6.09, unit = "N*m", source = "SRC: knee-extension limit term of {_AP}, k1 = -6.09 N m (the sign is the side)" }}',
  f'limit_rate_upper = {{ value = 33.94, unit = "1/rad", source = "SRC: {_AP}, k2 = 33.94 /rad" }}',
 ],
}


def soft_limbs_text() -> str:
    lines = (MODELS / "bmh50m.toml").read_text().split("\n")
    out = ["# bmh50m_soft_limbs: bmh50m with the progressive limb laws (issue 20 item 2), derived by",
           "# tools/derive_models.py (do not edit by hand: rerun it after a change of bmh50m.toml).",
           "# Shoulder, elbow, hip and knee on the progressive_limit law (docs/model.md, 'Limb laws');",
           "# every other line is bmh50m's. Not the default occupant: at 35 km/h (the calibration",
           "# targets' high-severity run) its soft limits let the knee, shoulder and elbow pass 26, 11.5",
           "# and 8.9 deg beyond the angles where their limit moments reach 10 N m, and T1 reaches",
           "# 464 m/s^2 (limit 421 + 20): two targets bmh50m is calibrated to would miss.", ""]
    cur = None
    for ln in lines:
        m = re.match(r"^\[joints\.(\w+)\]", ln)
        if m:
            cur = m.group(1) if m.group(1) in SOFT_LIMB_LAWS else None
            out.append(ln)
            continue
        if ln.startswith("["):
            cur = None
        if ln.startswith('name = "bmh50m"'):
            out.append('name = "bmh50m_soft_limbs"')
            continue
        if ln.startswith("description = ") and out and out[-1].startswith("name = "):
            out.append('description = "bmh50m with the progressive limb laws of issue 20 (progressive_limit on '
                       'shoulder, elbow, hip, knee)"')
            continue
        if cur is not None:
            key = ln.split("=")[0].strip()
            if key == "centre":
                out.append(ln)
                out.append(SOFT_LIMB_LAWS[cur][0])
                continue
            if key == "stiffness":
                out.append(ln)
                out.extend(SOFT_LIMB_LAWS[cur][1:])
                continue
            if key in ("rom", "end_stiffness", "end_hardening", "law"):
                continue
        out.append(ln)
    return "\n".join(out)


def derived() -> tuple[tuple[str, str], ...]:
    """(file name, text) of every derived model file."""
    return (("head_neck.toml", head_neck_text()), ("bmh50m_physio_first_estimate.toml", physio_text()),
            ("bmh50m_active.toml", active_text()), ("bmh50m_soft_limbs.toml", soft_limbs_text()),
            ("bmh50m_active_physio_first_estimate.toml", active_physio_text()))


def write_or_report(files: tuple[tuple[str, str], ...], folder: Path, description: str) -> None:
    """The command line of a derivation tool: print which of ``files`` (name, text) differ from
    those in ``folder``; ``--write`` writes those."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--write", action="store_true", help="write the files")
    args = ap.parse_args()
    for name, text in files:
        path = folder / name
        old = path.read_text() if path.exists() else ""
        print(f"{name}: {'unchanged' if old == text else 'changes'}")
        if args.write and old != text:
            path.write_text(text)


def main() -> None:
    write_or_report(derived(), MODELS, __doc__.splitlines()[0])


if __name__ == "__main__":
    main()
