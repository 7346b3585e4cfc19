"""The README's Python example runs as written (parsed out of README.md, not copied)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.M | re.S)


def test_readme_python_example_runs():
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert blocks, "README.md has no ```python example"
    namespace: dict = {"__name__": "readme_example"}  # shared: later blocks may build on earlier ones
    for code in blocks:
        exec(compile(code, "README.md", "exec"), namespace)
    # the example simulates: what it made is a run with responses and a summary
    results = [v for v in namespace.values() if hasattr(v, "responses") and hasattr(v, "summary")]
    assert results, "the README example made no simulation result"
    assert "torso_max_rotation_deg" in results[0].summary


def test_python_blocks_parser():
    text = "a\n```python\nx = 1\n```\n```bash\nls\n```\n```python\ny = 2\n```\n"
    assert python_blocks(text) == ["x = 1\n", "y = 2\n"]
