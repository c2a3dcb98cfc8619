"""Refuse to test stale compiled modules.

``pip install -e .`` compiles the hot path with mypyc into extension modules
next to their sources, and Python imports an extension module before the
source beside it. A source edited after the build would then go untested.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from compiled import COMPILED_MODULES


def pytest_sessionstart(session: pytest.Session) -> None:
    """Stop at once if a compiled module is older than its source."""
    del session
    for name in COMPILED_MODULES:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None or spec.origin.endswith(".py"):
            continue
        built = Path(spec.origin)
        source = built.parent / (name.rsplit(".", 1)[-1] + ".py")
        if source.exists() and source.stat().st_mtime > built.stat().st_mtime:
            pytest.exit(f"{source} changed after it was compiled; run `pip install -e .` again", returncode=2)
