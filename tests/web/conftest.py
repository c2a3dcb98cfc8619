"""Fixtures for the web viewer's tests; they are skipped when the web extra is missing."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

pytest.importorskip("starlette", reason="the web extra is not installed: pip install 'situated[web]'")

from starlette.testclient import TestClient
from webtools import local_client, session_for

from situated.web import Session, create_app


@pytest.fixture
def session() -> Session:
    """The default world, paused."""
    return session_for()


@pytest.fixture
def client(session: Session) -> Iterator[TestClient]:
    """A test client whose lifespan runs the session's loop, asking for 127.0.0.1 as a browser would."""
    with local_client(create_app(session)) as c:
        yield c
