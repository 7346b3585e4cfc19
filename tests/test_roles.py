"""The responses find the occupant's parts by role, not by the shipped names: a model whose
torso bodies carry other names and declare their roles gives the same channels."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from bmh.errors import ModelDefinitionError
from bmh.model import load_model
from bmh.run import simulate

RENAMED = {"ts1": "upper_thorax", "ts3": "mid_back", "ts5": "pelvis_segment"}


def _shipped_text() -> str:
    return resources.files("bmh.data").joinpath("models/bmh50m.toml").read_text(encoding="utf-8")


def _renamed(text: str, names: dict[str, str], *, roles: bool = True) -> str:
    for old, new in names.items():
        assert f"[bodies.{old}]" in text and f'"{old}"' in text
        header = f"[bodies.{new}]" + (f'\nrole = "{old}"' if roles else "")
        text = text.replace(f'"{old}"', f'"{new}"').replace(f"[bodies.{old}]", header)
    return text


def test_renamed_torso_bodies_with_roles_give_the_same_responses(tmp_path):
    path = tmp_path / "renamed.toml"
    path.write_text(_renamed(_shipped_text(), RENAMED), encoding="utf-8")
    m = load_model(path)
    assert [m.body_with_role(r) for r in ("ts1", "ts3", "ts5")] == list(RENAMED.values())
    a = simulate("bmh50m", "jari")
    b = simulate(path, "jari")
    for ch in ("ts1_rot_deg", "ts3_rot_deg", "ts5_rot_deg", "t1_rot_deg", "head_cg_rel_t1_x_m",
               "head_rel_t1_rot_deg", "lower_neck_my_nm"):
        np.testing.assert_array_equal(a.responses[ch].values, b.responses[ch].values, err_msg=ch)
    assert a.summary["torso_max_rotation_deg"] == b.summary["torso_max_rotation_deg"]


def test_renamed_torso_bodies_without_roles_are_refused_by_name(tmp_path):
    path = tmp_path / "no_roles.toml"
    path.write_text(_renamed(_shipped_text(), {"ts3": "mid_back"}, roles=False), encoding="utf-8")
    with pytest.raises(Exception, match=r"no body with the role 'ts3'.*role = "):
        simulate(path, "jari")


@pytest.mark.parametrize(("role", "match"), [("ts9", r"bodies\.ts2\.role: 'ts9', expected one of"),
                                             ("ts1", r"bodies\.ts1\.role: 'ts1', already the role of body 'ts2'")])
def test_bad_body_role_is_refused(tmp_path, role, match):
    text = _shipped_text().replace("[bodies.ts2]", f'[bodies.ts2]\nrole = "{role}"')
    path = tmp_path / "bad_role.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ModelDefinitionError, match=match):
        load_model(path)
