"""Derive the built-in environment files that are another built-in file plus one part.

- ``generic_seat_belted.toml`` from ``generic_seat.toml``: the generic seat with the 3-point belt
  of :data:`BELT` (bmh.laws "seat belt", docs/model.md "Seat belt"); everything else is the
  generic seat's, so a comparison of the two isolates the belt.
- ``frontiers2021_hr10.toml``, ``frontiers2021_hr15.toml`` from ``generic_seat_belted.toml``: the
  belted female volunteer sled tests of Frontiers 2021 (docs/validation.md "Female volunteers"):
  their pulse (6.8 km/h, 2.1 g mean) and head restraint (~10 / ~15 cm from the head); the
  laboratory seat itself is not described in what could be read, so the belted generic seat
  stands in for it (an estimate).

``python tools/derive_environments.py`` prints what would change; ``--write`` writes the files.
Rerun after a change of generic_seat.toml (tests/test_derived_models.py checks the files are in
step).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ENVIRONMENTS = Path(__file__).resolve().parent.parent / "src" / "bmh" / "data" / "environments"

#: the [belt] tables of generic_seat_belted (values, units and sources)
BELT = """# ---------------------------------------------------------------- seat belt
# A 3-point belt (issue 20; bmh.laws "seat belt", docs/model.md
# "Seat belt"): in the sagittal plane a lap segment (both strands of the lap belt, from the
# anchors beside the hip to the front of the pelvis) and a diagonal segment (from the upper
# anchorage -- the D-ring on the B-pillar -- over the clavicle and the lower chest down to the
# buckle, the webbing sliding freely over both), tension-only springs along their straight parts. The
# diagonal's retractor takes up webbing as the segment shortens and is locked for the whole event
# (it pays out only the spool's give, its slack); the lap belt is snug with a little slack. Not
# modelled: friction of the webbing over the torso and through the latch plate, the webbing's
# pressure across the chest and pelvis. The anchor positions are estimates of a typical
# front-seat belt geometry (the protocols' belt installation text was not read).
[belt]
webbing_ea = { value = 140.0, unit = "kN", source = "estimate: force per unit strain of polyester seat-belt webbing, ~7 % elongation at 10 kN (a recalled figure for modern webbing; FMVSS 209 S4.2(c) elongation limits not read)" }
damping = { value = 500.0, unit = "N*s/m", source = "estimate: ~10 % of the critical damping of the lap segment with the pelvis and thighs (2 x 0.1 x sqrt(700 kN/m x 30 kg) = 920 N s/m), rounded down: webbing is nearly elastic" }
[belt.segments.lap]
landmark = "belt_lap"
anchor = { value = [-110.0, 150.0], unit = "mm", source = "estimate: lap-belt anchorages ~110 mm behind and ~150 mm below the H-point, so the lap belt runs ~50 deg below the horizontal from the pelvis (typical side-view lap-belt angles 45-70 deg, recalled)" }
anchor_body = "sled"
strands = 2
webbing_length = { value = 400.0, unit = "mm", source = "estimate: each lap strand, from its anchorage (or the buckle) around the hip to the front of the pelvis" }
slack = { value = 10.0, unit = "mm", source = "estimate: a lap belt fastened snug by hand (no pretension)" }
retractor = false
[belt.segments.shoulder]
landmark = "belt_shoulder"
anchor = { value = [-260.0, -640.0], unit = "mm", source = "estimate: D-ring ~260 mm behind and ~640 mm above the H-point, above and behind the shoulder (a typical B-pillar upper anchorage)" }
anchor_body = "sled"
over = "belt_chest"
buckle = { value = [-60.0, 120.0], unit = "mm", source = "estimate: buckle beside the inboard hip, ~60 mm behind and ~120 mm below the H-point (on the seat frame, which is fixed to the sled)" }
strands = 1
webbing_length = { value = 1200.0, unit = "mm", source = "estimate: webbing that stretches when the retractor locks: D-ring to the buckle across the chest (~0.9 m) plus the run to the locked spool (~0.3 m)" }
slack = { value = 25.0, unit = "mm", source = "estimate: with a retractor, the webbing pay-out before the locked retractor holds (film-spool effect, recalled as 20-40 mm) and the give of the shoulder and chest under the webbing; the retractor keeps the diagonal snug otherwise" }
retractor = true
"""


def belted_text() -> str:
    """generic_seat_belted.toml: generic_seat.toml with its name and description changed and
    :data:`BELT` before its [contacts]."""
    text = (ENVIRONMENTS / "generic_seat.toml").read_text()
    head = ("# The generic seat with a 3-point belt, derived from generic_seat.toml by\n"
            "# tools/derive_environments.py (do not edit by hand: rerun it after a change of generic_seat.toml).\n"
            "# Everything but [meta] and [belt] is the generic seat's.\n\n")
    name_line = 'name = "generic_seat"\n'
    assert text.count(name_line) == 1, "generic_seat.toml: expected one [meta] name line"
    text = text.replace(name_line, 'name = "generic_seat_belted"\n', 1)
    desc = re.search(r'^description = "(.*)"$', text, flags=re.M)
    assert desc is not None, "generic_seat.toml: expected a [meta] description line"
    text = text.replace(desc.group(0), 'description = "' + desc.group(1) + ', with a 3-point belt"', 1)
    marker = "\n# Which occupant surface meets which face"
    assert text.count(marker) == 1, "generic_seat.toml: expected the comment before [contacts]"
    return head + text.replace(marker, "\n" + BELT + marker, 1)


#: the female volunteer tests: (file stem, head-restraint distance [mm], the test's label)
FRONTIERS2021 = (("frontiers2021_hr10", 100.0, "HR ~10 cm"), ("frontiers2021_hr15", 150.0, "HR ~15 cm"))
_F21 = "Front. Bioeng. Biotechnol. 2021, doi 10.3389/fbioe.2021.684003 (abstract)"


def _replace_line(text: str, key: str, new: str) -> str:
    """The one line ``key = { ... }`` of ``text`` replaced by ``new``."""
    lines = [ln for ln in text.splitlines() if ln.startswith(f"{key} = ")]
    assert len(lines) == 1, f"expected one {key} line"
    return text.replace(lines[0], new, 1)


def frontiers_text(stem: str, hr_mm: float, label: str) -> str:
    """A female volunteer test (:data:`FRONTIERS2021`): generic_seat_belted with the test's pulse
    and head-restraint distance."""
    text = belted_text()
    head = (f"# The belted female volunteer sled test of Frontiers 2021, {label} ({_F21}), derived from\n"
            "# generic_seat_belted by tools/derive_environments.py (do not edit by hand). The pulse and the\n"
            "# head-restraint distance are the test's; the simplified laboratory seat is not described in\n"
            "# what could be read, so the belted generic seat stands in for it (an estimate).\n\n")
    text = text.replace('name = "generic_seat_belted"\n', f'name = "{stem}"\n', 1)
    desc = re.search(r'^description = "(.*)"$', text, flags=re.M)
    assert desc is not None
    text = text.replace(desc.group(0), f'description = "female volunteer sled test (Frontiers 2021, {label}): 6.8 km/h, '
                                       '2.1 g mean; the belted generic seat standing in for the laboratory seat"', 1)
    text = _replace_line(text, "backset", f'backset = {{ value = {hr_mm}, unit = "mm", source = "SRC: head restraint at '
                         f'{label} ({_F21}); taken as the backset (estimate: the abstract does not say how the distance '
                         'was measured)" }')
    text = _replace_line(text, "delta_v", f'delta_v = {{ value = 6.8, unit = "km/h", source = "SRC: dV 6.8 km/h ({_F21})" }}')
    text = _replace_line(text, "mean", f'mean = {{ value = 2.1, unit = "g", source = "SRC: mean sled acceleration 2.1 g ({_F21})" }}')
    text = _replace_line(text, "peak", 'peak = { value = 4.2, unit = "g", source = "estimate: a triangle of the '
                         'published mean (peak = 2 x mean; the pulse shape is not in the abstract)" }')
    return head + text


def derived() -> tuple[tuple[str, str], ...]:
    """(file name, text) of every derived environment file."""
    return (("generic_seat_belted.toml", belted_text()),
            *((f"{stem}.toml", frontiers_text(stem, hr, label)) for stem, hr, label in FRONTIERS2021))


def main() -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from derive_models import write_or_report  # the same command line as the model derivations

    write_or_report(derived(), ENVIRONMENTS, __doc__.splitlines()[0])


if __name__ == "__main__":
    main()
