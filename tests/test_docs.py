"""The examples in the README run as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_layer_example_runs(capsys: pytest.CaptureFixture[str]):
    """The 15-line layer in the README runs and prints its nested repr."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.DOTALL)
    assert blocks, "the README has a Python example"
    exec(compile(blocks[0], str(README), "exec"), {})  # noqa: S102 - running our own documentation
    assert capsys.readouterr().out.startswith("<Shuttle<middle<body>>>")
