"""The examples in the README and the docs run as written."""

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


WEB_DOCS = Path(__file__).resolve().parent.parent / "docs" / "web.md"


def test_web_docs_top_layer_of_ones_own_runs(capsys: pytest.CaptureFixture[str]):
    """The patrolling top layer in docs/web.md passes check_plan_layer and runs in a session, going round."""
    blocks = [
        b for b in re.findall(r"```python\n(.*?)```", WEB_DOCS.read_text(), re.DOTALL) if "class Patrol" in b
    ]
    assert len(blocks) == 1, "docs/web.md has the Patrol example"
    scope: dict[str, object] = {}
    exec(compile(blocks[0], str(WEB_DOCS), "exec"), scope)  # noqa: S102 - running our own documentation
    assert capsys.readouterr().out.strip() == "['o109', 'storage']"
    session = scope["session"]
    reports = session.runner.boundaries[-1].percepts.data  # type: ignore[attr-defined]
    arrived = [r.arrived for r in reports if r.arrived]
    assert arrived[:4] == ["o109", "storage", "o109", "storage"]
