"""`bmh50m_paper`, the paper's model by name (issue 20 item 6): `bmh run jari --model
bmh50m_paper` reproduces the seven numbers of the seed paper -- Table 4's BMH column (TS1-TS5
largest rotations, +-2.5 deg, the tolerance of the paper targets), the maximum head retraction
at 89 ms and the pelvis leaving the seat back at ~175 ms (Himmetoglu et al. 2009, Table 4 and
section 4; the tolerances 8 ms and 25 ms of src/bmh/data/targets/himmetoglu2009_bmh.toml)."""

from __future__ import annotations

import pytest

from bmh.run import simulate

PAPER_TABLE4_DEG = {"TS1": 22.3, "TS2": 19.4, "TS3": 13.0, "TS4": -7.3, "TS5": -9.7}


@pytest.fixture(scope="module")
def paper_run():
    return simulate("bmh50m_paper", "jari")


@pytest.mark.parametrize("seg", sorted(PAPER_TABLE4_DEG))
def test_table4(paper_run, seg):
    assert paper_run.summary["torso_max_rotation_deg"][seg] == pytest.approx(PAPER_TABLE4_DEG[seg], abs=2.5)


def test_events(paper_run):
    ev = paper_run.summary["events"]
    assert ev["max_head_retraction_s"] == pytest.approx(0.089, abs=0.008)
    assert ev["pelvis_seatback_separation_s"] == pytest.approx(0.175, abs=0.025)


def test_it_is_the_paper_model_and_says_so():
    import tomllib
    from importlib import resources

    from bmh.model import load_case

    meta = tomllib.loads(resources.files("bmh.data").joinpath("models/bmh50m_paper.toml").read_text())["meta"]
    assert meta["name"] == "bmh50m_paper" and "reproducing the paper, not for seats" in meta["description"]
    # an occupant, not a case: it runs in the shipped JARI seat like every other model
    m, env = load_case("bmh50m_paper", "jari")
    assert m.name == "bmh50m_paper" and env.name == "jari_rigid_seat"
