"""The replay and the timeline in a real browser: `situated serve --replay` driven through Chromium."""

from __future__ import annotations

import json
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from livetools import CHROMIUM, live_server, serve_process
from webtools import session_for

from situated.cli import main

if not CHROMIUM.exists():
    pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install -y chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")

#: Longest wait for anything to show on the page, in milliseconds.
WAIT_MS = 15_000
#: Longest wait for the server to start or stop, in seconds.
LIMIT = 60.0
TOP_PERCEPT = "document.querySelector('[data-level=top] dd[data-field=percept_up]').textContent"


def _serve_replay(trace: Path) -> Iterator[str]:
    with serve_process("--replay", str(trace)) as (proc, url):
        yield url
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=LIMIT)


def _open(browser: Any, url: str) -> tuple[Any, list[str]]:
    page = browser.new_page(viewport={"width": 1300, "height": 800})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_function("() => window.situated?.state.frame?.rewind", timeout=WAIT_MS)
    return page, errors


def _scrub_to(page: Any, tick: int) -> None:
    """Move the timeline's scrub to ``tick`` as a user's drag ends there.

    The scrub reaches ``tick`` once the timeline has read the run's length (a range input clamps
    a value past its max), so the drag waits for that, as a user sees the scrub before dragging it.
    """
    page.wait_for_function(f"() => Number(document.querySelector('#scrub').max) >= {tick}", timeout=WAIT_MS)
    page.evaluate(
        "(t) => { const s = document.querySelector('#scrub'); s.value = String(t);"
        " s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change')); }",
        tick,
    )
    page.wait_for_function(f"() => window.situated.state.frame.tick === {tick}", timeout=WAIT_MS)
    page.wait_for_function(f"() => document.querySelector('#tick').textContent === '{tick}'", timeout=WAIT_MS)


def test_scrubbing_a_replay_to_the_first_arrival_shows_it_in_the_top_panel(browser, tmp_path, capsys):
    """``serve --replay`` opens a trace; scrubbed to the first arrival, the top panel shows it at its tick."""
    trace = tmp_path / "run.parquet"
    assert main(["run", "default", "--no-plot", "--json", "--trace", str(trace)]) == 0
    outcome = json.loads(capsys.readouterr().out)
    first = outcome["arrived"][0]
    for url in _serve_replay(trace):
        page, errors = _open(browser, url)
        assert page.evaluate("window.situated.state.frame.rewind") == {
            "first": 0,
            "last": outcome["ticks"],
            "replay": True,
        }
        _scrub_to(page, first["tick"])
        page.wait_for_function(
            f"() => {TOP_PERCEPT}.includes('arrived={first['location']}')", timeout=WAIT_MS
        )
        # One tick earlier the robot has not arrived yet; the back button goes there.
        page.click("#back")
        page.wait_for_function(
            f"() => window.situated.state.frame.tick === {first['tick'] - 1}", timeout=WAIT_MS
        )
        page.wait_for_function(f"() => {TOP_PERCEPT}.includes('arrived=—')", timeout=WAIT_MS)
        page.click("#forward")
        page.wait_for_function(
            f"() => {TOP_PERCEPT}.includes('arrived={first['location']}')", timeout=WAIT_MS
        )
        assert page.evaluate("document.querySelector('fieldset.tools').disabled")
        assert errors == []
        page.close()


def test_the_live_viewer_steps_back(browser):
    """In a live run, the back button shows the tick before, with the robot where it was then."""
    session = session_for(speed=60)
    with live_server(session) as url:
        page, errors = _open(browser, url)
        page.click("#step")
        page.click("#step")
        page.click("#step")
        page.wait_for_function("() => window.situated.state.frame.tick === 3", timeout=WAIT_MS)
        at_three = page.evaluate("window.situated.state.frame.robot")
        page.click("#forward")
        page.wait_for_function("() => window.situated.state.frame.tick === 4", timeout=WAIT_MS)
        page.click("#back")
        page.wait_for_function("() => window.situated.state.frame.tick === 3", timeout=WAIT_MS)
        assert page.evaluate("window.situated.state.frame.robot") == at_three
        assert errors == []
        page.close()
