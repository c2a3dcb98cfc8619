"""The page in a real browser: Playwright drives Debian's Chromium against a live server on 127.0.0.1."""

from __future__ import annotations

import math
from typing import Any

import pytest
from livetools import CHROMIUM
from webtools import endless_world, open_world, session_for

from situated.delivery.scenario import load_scenario
from situated.web import ControllerKind, Session
from situated.web.limits import Limits

if not CHROMIUM.exists():
    pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install -y chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")

#: Longest wait for anything to show on the page, in milliseconds.
WAIT_MS = 15_000


class Page:
    """A browser tab on the viewer, with the console's errors and every URL it asked for."""

    def __init__(self, browser: Any, url: str) -> None:
        self.page = browser.new_page(viewport={"width": 1300, "height": 800})
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(url)
        self.wait("window.situated && window.situated.state.frame && window.situated.state.world")
        # The same camera for every test, so that every point the tests click is on the canvas.
        self.js("window.situated.view.fit([-40, -40, 110, 60])")

    def wait(self, condition: str) -> None:
        self.page.wait_for_function(f"() => {condition}", timeout=WAIT_MS)

    def js(self, expression: str) -> Any:
        return self.page.evaluate(f"() => {expression}")

    def screen(self, x: float, y: float) -> tuple[float, float]:
        """Page pixels of world point (x, y)."""
        sx, sy, left, top = self.js(
            f"[...window.situated.view.toScreen({x}, {y}),"
            " document.querySelector('#world').getBoundingClientRect().left,"
            " document.querySelector('#world').getBoundingClientRect().top]"
        )
        return sx + left, sy + top

    def drag(self, start: tuple[float, float], end: tuple[float, float]) -> None:
        mouse = self.page.mouse
        mouse.move(*self.screen(*start))
        mouse.down()
        mouse.move(*self.screen(*end), steps=10)
        mouse.up()

    def click_world(self, x: float, y: float) -> None:
        self.page.mouse.click(*self.screen(x, y))


def test_page_loads_offline_without_console_errors(browser, serve):
    """The page loads with no console errors, asks only its own server, and shows a panel per level."""
    url = serve(session_for())
    tab = Page(browser, url)
    tab.wait("document.querySelectorAll('.level').length === 3")
    tab.wait("document.querySelectorAll('#plan li').length === 4")
    assert tab.js("window.situated.state.world.locations.length") == 4
    assert tab.errors == []
    assert all(u.startswith((url, "data:")) for u in tab.requests), tab.requests
    tab.page.close()


def test_play_moves_the_robot(browser, serve):
    """Pressing play makes the robot drive: the tick advances and the robot leaves the start."""
    tab = Page(browser, serve(session_for(speed=60)))
    start = tab.js("[window.situated.state.frame.robot.x, window.situated.state.frame.robot.y]")
    tab.page.click("#play")
    tab.wait("window.situated.state.frame.tick > 10")
    robot = tab.js("window.situated.state.frame.robot")
    assert math.hypot(robot["x"] - start[0], robot["y"] - start[1]) > 5
    assert tab.js("window.situated.state.path.n") > 10
    assert tab.errors == []
    tab.page.close()


def test_play_moves_the_rule_robot(browser, serve):
    """With the rules controller the page loads without errors, shows fluents, and play moves the robot."""
    session = Session(load_scenario("default"), controller=ControllerKind.RULES, speed=60)
    tab = Page(browser, serve(session))
    tab.wait("document.querySelectorAll('.level').length === 3")
    start = tab.js("[window.situated.state.frame.robot.x, window.situated.state.frame.robot.y]")
    tab.page.click("#play")
    tab.wait("window.situated.state.frame.tick > 10")
    robot = tab.js("window.situated.state.frame.robot")
    assert math.hypot(robot["x"] - start[0], robot["y"] - start[1]) > 5
    tab.wait("document.querySelector('[data-level=top] .state [data-field=goal_pos]') !== null")
    assert tab.page.locator("#plan button.add").is_disabled()
    assert tab.errors == []
    tab.page.close()


def test_dragging_the_goal_turns_the_robot(browser, serve):
    """Dragging the location the robot heads for, while it runs, makes it turn and drive to the new place.

    The robot circles its goal forever (the endless world), so the drag finds it running however long
    the browser takes to make it.
    """
    session = session_for(endless_world(), speed=60)
    tab = Page(browser, serve(session))
    tab.page.click("#play")
    tab.wait("window.situated.state.frame.tick >= 3")
    assert tab.js("window.situated.state.frame.goal.name") == "a"
    tab.drag((60, 0), (5, 45))  # from due east of the start to north of it
    tab.wait("window.situated.state.frame.goal.at[1] > 40")
    tab.wait(
        "(() => { const f = window.situated.state.frame, [x, y] = f.goal.at;"
        " return y > 40 && Math.hypot(f.robot.x - x, f.robot.y - y) < 8; })()"
    )
    assert session.world.location("a").y > 40
    assert tab.errors == []
    tab.page.close()


def test_a_wall_drawn_across_the_path_makes_the_whisker_fire(browser, serve):
    """Drawing a wall across the robot's path while it runs is felt by its whisker.

    The wall goes through the goal the robot drives to and then circles forever, so it is in the
    robot's way whenever the drawing is done.
    """
    session = session_for(endless_world(), speed=30)
    tab = Page(browser, serve(session))
    tab.page.click("#play")
    tab.wait("window.situated.state.frame.tick >= 2")
    tab.page.check("input[name=tool][value=wall]")
    tab.drag((60, -20), (60, 20))
    tab.wait("window.situated.state.world.walls.length === 1")
    tab.wait(
        "(() => { const p = window.situated.state.path;"
        " for (let i = 0; i < p.n; i++) if (p.flags[i] & 1) return true; return false; })()"
    )
    whiskers = [p.whisker for p in session.runner.boundaries[0].percepts.data]
    assert any(whiskers)
    (wall,) = session.world.walls.values()
    assert abs(wall.start.x - 60) < 1
    assert abs(wall.end.x - 60) < 1
    assert tab.errors == []
    tab.page.close()


def test_a_new_location_put_in_the_plan_is_visited(browser, serve):
    """A location added by clicking, then added to the plan, is where the robot goes next."""
    session = session_for(open_world(locations={"a": [30, 0]}), speed=60)
    tab = Page(browser, serve(session))
    tab.page.check("input[name=tool][value=location]")
    tab.page.fill("#new-name", "b")
    tab.click_world(0, 30)
    tab.wait("window.situated.state.world.locations.some((l) => l.name === 'b')")
    tab.page.select_option("#plan select", "b")
    tab.page.click("#plan button.add")
    tab.wait('JSON.stringify(window.situated.state.frame.plan) === \'["a","b"]\'')
    tab.page.click("#play")
    tab.wait("window.situated.state.frame.status === 'finished'")
    arrived = [r.arrived for r in session.runner.boundaries[-1].percepts.data if r.arrived]
    assert arrived == ["a", "b"]
    b = session.world.location("b")
    body = session.runner.body
    assert math.hypot(body.x - b.x, body.y - b.y) < 3  # type: ignore[attr-defined]
    assert tab.errors == []
    tab.page.close()


def test_two_tabs_see_the_same_edit(browser, serve):
    """A location added and one dragged in one tab show in another tab watching the same simulation."""
    url = serve(session_for())
    one, two = Page(browser, url), Page(browser, url)
    one.page.check("input[name=tool][value=location]")
    one.page.fill("#new-name", "dock")
    one.click_world(40, 40)
    two.wait("window.situated.state.world.locations.some((l) => l.name === 'dock')")
    one.page.check("input[name=tool][value=move]")
    one.drag((50, 10), (50, 30))
    two.wait("window.situated.state.world.locations.find((l) => l.name === 'o103').at[1] > 25")
    assert two.page.locator("#plan select option[value=dock]").count() == 1
    assert one.errors == two.errors == []
    one.page.close()
    two.page.close()


def test_an_idle_page_draws_nothing_and_a_frame_is_drawn(browser, serve):
    """A paused page with nothing new asks for no drawing; a step that moves the robot is drawn."""
    tab = Page(browser, serve(session_for()))
    # Settled: nothing has asked for drawing over ten animation frames in a row, however long the
    # first frames took to draw.
    tab.wait(
        "(() => { const s = window.situated; if (!s.idle()) { s.quiet = 0; return false; }"
        " s.quiet = (s.quiet || 0) + 1; return s.quiet >= 10; })()"
    )
    before = tab.js("window.situated.stats.frames")
    tab.page.wait_for_timeout(500)  # a page that drew while idle would draw some 30 times in this
    assert tab.js("window.situated.stats.frames") == before
    tab.js("window.situated.send({type: 'step', ticks: 5})")
    tab.wait(f"window.situated.stats.frames > {before}")
    assert tab.errors == []
    tab.page.close()


def test_at_full_speed_the_panels_end_on_the_last_frame(browser, serve):
    """Panels shown less often at full speed still show the frame the run stopped at."""
    session = session_for(endless_world(), speed=None)
    tab = Page(browser, serve(session))
    tab.page.click("#play")
    tab.wait("window.situated.state.frame.tick > 5000")
    tab.page.click("#pause")
    tab.wait("window.situated.state.frame.status === 'paused'")
    tab.wait("document.querySelector('#tick').textContent === String(window.situated.state.frame.tick)")
    x = tab.js("document.querySelector('[data-level=body] .state [data-field=x]').textContent")
    assert float(x) == pytest.approx(session.runner.body.x, abs=0.01)  # type: ignore[attr-defined]
    assert tab.errors == []
    tab.page.close()


def test_the_path_layer_keeps_what_it_drew_when_thinned_and_clears_on_reset(browser, serve):
    """Thinning keeps the drawn part of the path drawn; a reset clears the path from the layer."""
    tab = Page(browser, serve(session_for()))
    kept = tab.js(
        "(() => { const p = new window.situated.state.path.constructor(8);"
        " p.append([100, 0, 0, 200, 0, 0, 300, 0, 0, 400, 0, 0, 500, 0, 0, 600, 0, 0]); p.layered = 6;"
        " p.append([700, 0, 0, 800, 0, 0, 900, 0, 1, 1000, 0, 0]);"
        " return [p.n, p.layered, Array.from(p.xs.subarray(0, p.n)),"
        " Array.from(p.flags.subarray(0, p.n))]; })()"
    )
    assert kept == [5, 3, [2, 4, 6, 8, 10], [0, 0, 0, 0, 1]]  # kept point j was point 2j + 1
    tab.js("window.situated.send({type: 'step', ticks: 60})")
    tab.wait("window.situated.state.path.n >= 60")
    probe = (
        "(() => { const s = window.situated, v = s.view, p = s.state.path;"
        " const [x, y] = v.toScreen(X, Y); const d = v.layerCtx.getImageData("
        "Math.round(x * v.dpr) - 1, Math.round(y * v.dpr) - 1, 3, 3).data;"
        " let r = 255; for (let i = 0; i < d.length; i += 4) r = Math.min(r, d[i]); return r; })()"
    )
    x, y = tab.js("[window.situated.state.path.xs[30], window.situated.state.path.ys[30]]")
    point = probe.replace("X", str(x)).replace("Y", str(y))
    tab.wait(f"{point} < 200")  # blue, once drawn
    drawn = tab.js("window.situated.stats.frames")
    tab.js("window.situated.send({type: 'reset'})")
    tab.wait(f"window.situated.state.path.n === 0 && window.situated.stats.frames > {drawn}")
    assert tab.js(point) > 200  # white or grid again
    assert tab.errors == []
    tab.page.close()


def test_a_page_turned_away_says_why(browser, serve):
    """A page beyond the most that may watch shows the server's reason instead of a bare disconnection."""
    url = serve(session_for(limits=Limits(pages=1)))
    one = Page(browser, url)
    two = browser.new_page()
    two.goto(url)
    two.wait_for_function(
        "() => document.querySelector('#connection').textContent.includes('too many pages are watching')",
        timeout=WAIT_MS,
    )
    assert "at most 1" in two.evaluate("() => window.situated.state.closeReason")
    assert one.js("window.situated.state.connected") is True
    two.close()
    one.page.close()


def test_following_timelines_keep_within_the_pages_allowance(browser, serve):
    """Open timelines following a run at full speed ask at most once a frame each, and are never refused."""
    tab = Page(browser, serve(session_for(endless_world(), speed=None)))
    tab.wait("document.querySelectorAll('.timeline-box').length === 3")
    for summary in tab.page.locator(".timeline-box summary").all():
        summary.click()
    tab.page.click("#play")
    tab.wait("document.querySelectorAll('.timeline .row').length >= 30")  # every panel has rows
    sent, frames = tab.js("[window.situated.stats.sent, window.situated.stats.framesReceived]")
    tab.wait(f"window.situated.stats.framesReceived >= {frames + 30}")
    sent_after, frames_after = tab.js("[window.situated.stats.sent, window.situated.stats.framesReceived]")
    assert sent_after - sent <= 3 * (frames_after - frames) + 3  # a reply never sets off another request
    assert not [e for e in tab.js("window.situated.state.errors") if "too many" in e]
    assert tab.errors == []
    tab.page.close()
