"""The widget in real front ends: JupyterLab 4 and Notebook 7 in Debian's Chromium, driven by Playwright."""

from __future__ import annotations

import sys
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
from jupytertools import WAIT_MS, Front, Server, jupyter_server, write_notebook  # noqa: E402
from livetools import CHROMIUM, chromium  # noqa: E402

if not CHROMIUM.exists():
    pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install -y chromium)", allow_module_level=True)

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
    with chromium() as b:
        yield b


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
