"""The rule editor in a real browser: Playwright drives Debian's Chromium against a live local server."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from livetools import CHROMIUM
from webtools import endless_world, session_for

from situated.cli import main
from situated.delivery.bundle import shipped_text
from situated.delivery.scenario import load_scenario
from situated.web import ControllerKind, Session
from situated.web import export as web_export

if not CHROMIUM.exists():
    pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install -y chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")

#: Longest wait for anything to show on the page, in milliseconds.
WAIT_MS = 30_000
#: The line of the shipped middle layer's first steer clause, as the editor numbers it.
STEER_LINE = 1 + shipped_text("middle").splitlines().index("steer(left, T) <- whisker_sensor(on, T).")
CM = "window.situatedRules.layers.middle.cm"


class Tab:
    """A browser tab on the viewer with its rule editor loaded, and the console's errors."""

    def __init__(self, browser: Any, url: str) -> None:
        self.page = browser.new_page(viewport={"width": 1300, "height": 1200}, accept_downloads=True)
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(url)
        self.wait(
            f"window.situatedRules && window.situatedRules.layers.middle && {CM}.getValue().length > 100"
        )

    def wait(self, condition: str) -> None:
        self.page.wait_for_function(f"() => {condition}", timeout=WAIT_MS)

    def js(self, expression: str) -> Any:
        return self.page.evaluate(f"() => {expression}")

    def edit(self, old: str, new: str) -> None:
        """Replace every ``old`` in the middle layer's editor by ``new``, as a search and replace would."""
        self.page.evaluate(
            "([old, nu]) => { const cm = " + CM + "; const text = cm.getValue();"
            " if (!text.includes(old)) throw new Error('not in the program: ' + old);"
            " cm.setValue(text.split(old).join(nu)); }",
            [old, new],
        )


def positions(session: Session) -> list[tuple[float, float]]:
    return [(p.x, p.y) for p in session.runner.boundaries[0].percepts.data]


def test_editing_the_straight_ahead_threshold_changes_the_path(browser, serve):
    """Widening the shipped middle threshold in the page and applying it while it runs changes the path.

    Until the new program took over, the run is the shipped program's, tick for tick; after, the path differs.
    """
    session = Session(load_scenario("default"), controller=ControllerKind.RULES, speed=60)
    tab = Tab(browser, serve(session))
    tab.page.click("#play")
    tab.wait("window.situated.state.frame.tick > 5")
    # Typing in the editor goes to the editor, not to the viewer's shortcuts (space plays and pauses).
    tab.page.click("[data-layer=middle] .CodeMirror")
    tab.js(f"{CM}.setCursor({CM}.lineCount(), 0)")
    tab.page.keyboard.type("% wider than the seed's 11 degrees\n")
    assert tab.js("window.situated.state.frame.status") == "playing"
    tab.edit("straight_within(W)", "W = 40")
    tab.page.click("[data-layer=middle] .apply")
    tab.wait("document.querySelector('[data-layer=middle] .rules-status').dataset.kind === 'ok'")
    (checked,) = tab.js("window.situatedRules.checked")
    assert checked["ok"], checked
    assert "W = 40" in session.rules.texts["middle"]  # type: ignore[union-attr]
    tab.wait("window.situated.state.frame.status === 'finished'")
    reference = Session(load_scenario("default"), controller=ControllerKind.RULES, speed=None)
    reference.advance(5000)
    took_over = checked["from_tick"]
    assert positions(session)[: took_over - 1] == positions(reference)[: took_over - 1]
    assert positions(session) != positions(reference)
    assert tab.errors == []
    assert all(u.startswith((tab.page.url, "data:", "blob:")) for u in tab.requests), tab.requests
    tab.page.close()


def test_a_syntax_error_shows_at_its_line_and_the_robot_keeps_moving(browser, serve):
    """A full stop taken out is an error marked at its line; nothing changes, and the robot drives on."""
    session = session_for(endless_world(), controller=ControllerKind.RULES, speed=30)
    tab = Tab(browser, serve(session))
    tab.page.click("#play")
    tab.wait("window.situated.state.frame.tick > 3")
    tab.edit("steer(left, T) <- whisker_sensor(on, T).", "steer(left, T) <- whisker_sensor(on, T)")
    tab.page.click("[data-layer=middle] .apply")
    tab.wait("document.querySelectorAll('[data-layer=middle] .diagnostics li').length > 0")
    item = tab.page.locator("[data-layer=middle] .diagnostics li").first
    line = STEER_LINE + 1  # the clause runs on into the next one, where the parser finds what is wrong
    assert item.get_attribute("data-severity") == "error"
    assert item.get_attribute("data-line") == str(line)
    assert item.inner_text().startswith(f"{line}:")
    markers = tab.js(f"Object.keys({CM}.lineInfo({line - 1}).gutterMarkers || {{}})")
    assert markers == ["CodeMirror-lint-markers"]
    assert tab.page.locator(".CodeMirror-lint-mark-error").count() >= 1
    assert "not applied" in tab.page.inner_text("[data-layer=middle] .rules-status")
    tick = tab.js("window.situated.state.frame.tick")
    robot = tab.js("[window.situated.state.frame.robot.x, window.situated.state.frame.robot.y]")
    tab.wait(f"window.situated.state.frame.tick > {tick + 10}")
    moved = tab.js("[window.situated.state.frame.robot.x, window.situated.state.frame.robot.y]")
    assert moved != robot
    assert tab.js("window.situated.state.frame.status") == "playing"
    assert session.rules is not None
    assert session.rules.texts["middle"] == shipped_text("middle")
    assert tab.errors == []
    tab.page.close()


def test_load_download_and_export_scenario(browser, serve, tmp_path, capsys):
    """A program loaded from a file is applied; Download saves its text; the exported scenario runs again."""
    session = Session(load_scenario("closing_wall"), controller=ControllerKind.RULES, speed=60)
    tab = Tab(browser, serve(session))
    wide = tmp_path / "wide.pl"
    wide.write_text(shipped_text("middle").replace("straight_within(W)", "W = 40"))
    tab.page.click("#play")
    tab.wait("window.situated.state.frame.tick > 5")
    tab.page.set_input_files("[data-layer=middle] input[type=file]", str(wide))
    tab.wait(f"{CM}.getValue().includes('W = 40')")
    tab.page.click("[data-layer=middle] .apply")
    tab.wait("document.querySelector('[data-layer=middle] .rules-status').dataset.kind === 'ok'")
    with tab.page.expect_download() as saving:
        tab.page.click("[data-layer=middle] .download")
    saved = Path(saving.value.path())
    assert saving.value.suggested_filename == "middle.pl"
    assert saved.read_text() == wide.read_text()
    tab.wait("window.situated.state.frame.status === 'finished'")
    with tab.page.expect_download() as exporting:
        tab.page.click("#export-scenario")
    bundle = tmp_path / "scenario.zip"
    bundle.write_bytes(Path(exporting.value.path()).read_bytes())
    trace = tmp_path / "run.csv"
    code = main(["run", str(bundle), "--no-plot", "--trace", str(trace), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert json.loads(out)["ticks"] == session.runner.tick
    assert trace.read_bytes() == web_export.trace_job(session)()
    assert tab.errors == []
    tab.page.close()


def test_the_python_controller_shows_no_rule_editor(browser, serve):
    """Without rule layers the page has no editor, but it can still export its scenario."""
    tab_page = browser.new_page()
    tab_page.goto(serve(session_for()))
    tab_page.wait_for_function("() => window.situated && window.situated.state.hello", timeout=WAIT_MS)
    tab_page.wait_for_selector("#export-scenario", timeout=WAIT_MS)
    assert tab_page.locator("#rules").count() == 0
    tab_page.close()
