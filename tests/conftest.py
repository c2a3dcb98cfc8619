"""Refuse to test stale compiled modules, and keep hypothesis from timing examples.

``pip install -e .`` compiles the hot path with mypyc into extension modules
next to their sources, and Python imports an extension module before the
source beside it. A source edited after the build would then go untested.
With ``SITUATED_PURE=1`` the package imports its sources instead (``situated._pure``),
so there is nothing stale to refuse.

Hypothesis by default fails an example that takes over 200 ms, and a test whose
examples are slow to draw: both depend on the machine's speed (and its load), so
the profile every test runs under turns them off.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from compiled import COMPILED_MODULES
from situated._pure import is_pure

settings.register_profile("situated", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("situated")


def pytest_sessionstart(session: pytest.Session) -> None:
    """Stop at once if a compiled module is older than its source."""
    del session
    if is_pure():
        return
    for name in COMPILED_MODULES:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None or spec.origin.endswith(".py"):
            continue
        built = Path(spec.origin)
        source = built.parent / (name.rsplit(".", 1)[-1] + ".py")
        if source.exists() and source.stat().st_mtime > built.stat().st_mtime:
            pytest.exit(f"{source} changed after it was compiled; run `pip install -e .` again", returncode=2)
