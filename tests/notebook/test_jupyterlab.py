"""The widget in real front ends: JupyterLab 4 and Notebook 7 in Debian's Chromium, driven by Playwright."""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip(
    "anywidget", reason="the notebook extra is not installed: pip install 'situated[notebook]'"
)
pytest.importorskip("jupyterlab", reason="jupyterlab is not installed: pip install 'situated[test]'")
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")

# Chromium is launched as the viewer's browser tests launch it.
sys.path.append(str(Path(__file__).parents[1] / "web"))
from jupytertools import Server, jupyter_server, write_notebook  # noqa: E402
from livetools import CHROMIUM, CHROMIUM_ARGS  # noqa: E402

if not CHROMIUM.exists():
    pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install -y chromium)", allow_module_level=True)

#: Longest wait for anything in the front end, in milliseconds (a kernel's first start is the slowest).
WAIT_MS = 120_000
#: The widget's cell and a later cell that moves the robot's first goal.
SHOW = "from situated.notebook import show\nwidget = show('default', speed=60)\nwidget"
MOVE = "widget.world.set_location('o109', (70.0, 40.0))"
#: The widget's viewer, as the widget's code leaves it on its root element.
VIEWER = "document.querySelector('.situated.widget').situated"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A Jupyter server on 127.0.0.1 with a token, in a folder holding the notebooks to open."""
    root = tmp_path_factory.mktemp("notebooks")
    write_notebook(root / "lab.ipynb", SHOW, MOVE)
    write_notebook(root / "classic.ipynb", SHOW, MOVE)
    with jupyter_server(root) as s:
        yield s


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """One Chromium for the module; never downloaded, always the system's."""
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


class Front:
    """A tab on a notebook in a Jupyter front end, with the console's errors."""

    def __init__(self, browser: Any, url: str) -> None:
        self.page = browser.new_page(viewport={"width": 1400, "height": 1000})
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.ignored: tuple[str, ...] = ()
        self.page.on("console", lambda m: self.error(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.error(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(url)
        self.page.wait_for_selector(".jp-Notebook .jp-Cell .jp-InputArea-editor", timeout=WAIT_MS)
        # The notebook's panel is connected to its kernel, which is idle: a cell run before would be lost.
        self.wait(
            "[...document.querySelectorAll('.jp-NotebookPanel-toolbar')].some((t) =>"
            " t.innerText.includes('Python 3') && !t.innerText.includes('No Kernel'))"
            " && document.querySelector('.jp-Notebook-ExecutionIndicator[data-status=idle]') !== null"
        )
        # What the front end logged as it loaded, before any widget, is its own (Notebook 7.7 logs a
        # TypeError from its shortcut settings and fails to restore a file browser it does not have).
        self.errors.clear()

    def error(self, text: str) -> None:
        self.errors.append(text)

    def ignore(self, known: tuple[str, ...]) -> None:
        """Leave out errors the front end itself logs, whatever the notebook holds."""
        self.ignored = known

    def own_errors(self) -> list[str]:
        return [e for e in self.errors if e not in self.ignored]

    def wait(self, condition: str) -> Any:
        try:
            return self.page.wait_for_function(f"() => {condition}", timeout=WAIT_MS).json_value()
        except sync_api.TimeoutError:
            shot = Path(tempfile.gettempdir()) / "situated-notebook-test.png"
            self.page.screenshot(path=str(shot))
            raise AssertionError(
                f"never held: {condition} (errors: {self.errors}; screenshot: {shot})"
            ) from None

    def js(self, expression: str) -> Any:
        return self.page.evaluate(f"() => {expression}")

    def run_cell(self, index: int) -> None:
        """Click into cell ``index``'s editor, run it with Shift+Enter, and wait until it has run."""
        editor = self.page.locator(".jp-Notebook .jp-Cell .jp-InputArea-editor").nth(index)
        editor.click()
        self.page.keyboard.press("Shift+Enter")
        prompt = f"document.querySelectorAll('.jp-Notebook .jp-Cell .jp-InputPrompt')[{index}].innerText"
        self.wait(f"/\\[\\d+\\]/.test({prompt})")

    def canvas(self) -> str:
        """The widget's canvas as a data URL."""
        return str(self.js("document.querySelector('.situated.widget canvas').toDataURL()"))

    def colours(self) -> int:
        """How many distinct colours the widget's canvas shows (a blank canvas has one)."""
        return int(
            self.js(
                "(() => { const c = document.querySelector('.situated.widget canvas');"
                " const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;"
                " const seen = new Set();"
                " for (let i = 0; i < d.length; i += 16) seen.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);"
                " return seen.size; })()"
            )
        )


#: What JupyterLab 4.7 itself may log as a notebook connects to its kernel (its debugger sidebar asks
#: the kernel for its state and gives up), with or without the widget.
_DEBUGGER = "Could not restore the debugger state: Canceled future for debug_request message"
JUPYTERLAB_OWN_ERRORS = (f"{_DEBUGGER} before replies were done",)


def drive(tab: Front, server: Server) -> None:
    """The widget's cell shows it, play moves the robot, and a later cell's edit reaches the canvas."""
    tab.run_cell(0)
    tab.wait(f"document.querySelector('.situated.widget') && {VIEWER}.state.frame && {VIEWER}.state.world")
    tab.wait("document.querySelectorAll('.situated.widget .level').length === 3")
    tab.wait(f"{VIEWER}.stats.frames > 0 && {VIEWER}.idle()")
    assert tab.colours() > 3  # walls, locations, the robot and the grid drawn on the white
    assert tab.js(f"{VIEWER}.state.frame.tick") == 0
    still = tab.canvas()
    tab.page.locator(".situated.widget #play").click()
    tab.wait(f"{VIEWER}.state.frame.tick > 10")
    tab.wait(f"{VIEWER}.state.path.n > 10")
    assert tab.canvas() != still  # the robot moved and drew its path
    tab.page.locator(".situated.widget #pause").click()
    tab.wait(f"{VIEWER}.state.frame.status === 'paused'")
    tab.wait(f"{VIEWER}.idle()")
    paused = tab.canvas()
    tab.run_cell(1)
    tab.wait(
        f"{VIEWER}.state.world.locations.some((l) => l.name === 'o109' && l.at[0] === 70 && l.at[1] === 40)"
    )
    tab.wait(f"{VIEWER}.idle()")
    assert tab.canvas() != paused  # the location moved on the canvas, the robot standing still
    # The export link asks the kernel for the run as a GIF, and the viewer saves the bytes it sends back.
    with tab.page.expect_download(timeout=WAIT_MS) as download:
        tab.page.locator(".situated.widget #export-gif").click()
    assert download.value.suggested_filename == "run.gif"
    assert Path(download.value.path()).read_bytes().startswith(b"GIF89a")
    assert tab.own_errors() == []
    assert all(u.startswith((server.url, "data:", "blob:")) for u in tab.requests), [
        u for u in tab.requests if not u.startswith((server.url, "data:", "blob:"))
    ]


def test_the_widget_plays_and_follows_a_cell_in_jupyterlab(server, browser):
    """In JupyterLab 4 the widget draws, play advances the tick, and a later cell's move shows on it."""
    server.start_kernel("lab.ipynb")
    tab = Front(browser, server.lab("lab.ipynb"))
    tab.ignore(JUPYTERLAB_OWN_ERRORS)
    drive(tab, server)
    tab.page.close()


def test_the_widget_plays_and_follows_a_cell_in_notebook_7(server, browser):
    """In Notebook 7 the same: the widget draws, plays, and shows a later cell's edit."""
    server.start_kernel("classic.ipynb")
    tab = Front(browser, server.classic("classic.ipynb"))
    tab.ignore(JUPYTERLAB_OWN_ERRORS)
    drive(tab, server)
    tab.page.close()
