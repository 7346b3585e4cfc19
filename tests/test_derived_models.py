"""The derived model files are in step with the files they are derived from."""

from __future__ import annotations

import importlib.util
from pathlib import Path

TOOL = Path(__file__).resolve().parent.parent / "tools" / "derive_models.py"
ENV_TOOL = Path(__file__).resolve().parent.parent / "tools" / "derive_environments.py"


def test_derived_models_are_up_to_date():
    spec = importlib.util.spec_from_file_location("derive_models", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name, text in mod.derived():
        assert (mod.MODELS / name).read_text() == text, (
            f"{name} is not what tools/derive_models.py derives from the current model files: "
            "run `python tools/derive_models.py --write`")


def test_derived_environments_are_up_to_date():
    spec = importlib.util.spec_from_file_location("derive_environments", ENV_TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name, text in mod.derived():
        assert (mod.ENVIRONMENTS / name).read_text() == text, (
            f"{name} is not what tools/derive_environments.py derives from the current files: "
            "run `python tools/derive_environments.py --write`")
