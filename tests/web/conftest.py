"""Fixtures for the web viewer's tests; they are skipped when the web extra is missing."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

pytest.importorskip("starlette", reason="the web extra is not installed: pip install 'situated[web]'")

from livetools import chromium, live_server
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


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """One Chromium for a browser test module; never downloaded, always the system's."""
    with chromium() as b:
        yield b


@pytest.fixture
def serve() -> Iterator[Any]:
    """Start a live server for a session; every server started is stopped after the test."""
    started: list[Any] = []

    def start(session: Session) -> str:
        cm = live_server(session)
        started.append(cm)
        url: str = cm.__enter__()
        return url

    yield start
    for cm in reversed(started):
        cm.__exit__(None, None, None)
