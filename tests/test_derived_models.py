"""The derived model files are in step with the files they are derived from."""

from __future__ import annotations

import importlib.util
from pathlib import Path

TOOL = Path(__file__).resolve().parent.parent / "tools" / "derive_models.py"


def test_derived_models_are_up_to_date():
    spec = importlib.util.spec_from_file_location("derive_models", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name, text in (("head_neck.toml", mod.head_neck_text()),
                       ("bmh50m_physio_first_estimate.toml", mod.physio_text()),
                       ("bmh50m_soft_limbs.toml", mod.soft_limbs_text())):
        assert (mod.MODELS / name).read_text() == text, (
            f"{name} is not what tools/derive_models.py derives from the current model files: "
            "run `python tools/derive_models.py --write`")
