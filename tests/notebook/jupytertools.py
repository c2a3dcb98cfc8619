"""A real Jupyter server (JupyterLab 4 and Notebook 7) on 127.0.0.1 with a token, for the browser tests."""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import nbformat

#: Longest a server may take to start, in seconds (a cold start on a loaded machine takes 10-20).
START_LIMIT = 120.0
#: Longest wait for anything in the front end, in milliseconds (a kernel's first start is the slowest).
WAIT_MS = 120_000


@dataclass(frozen=True)
class Server:
    """A running Jupyter server: where it is, and the token that opens it."""

    url: str
    token: str
    root: Path

    def lab(self, name: str) -> str:
        """JupyterLab's URL of the notebook ``name``."""
        return f"{self.url}lab/tree/{name}?token={self.token}"

    def classic(self, name: str) -> str:
        """Notebook 7's URL of the notebook ``name``."""
        return f"{self.url}notebooks/{name}?token={self.token}"

    def start_kernel(self, name: str) -> None:
        """Start the notebook ``name``'s kernel as a server session, which the front end attaches to.

        Notebook 7 here starts none by itself ("No Kernel"), and a cell run in JupyterLab before the
        kernel it starts is connected is lost.
        """
        body = json.dumps({"path": name, "type": "notebook", "name": name, "kernel": {"name": "python3"}})
        request = urllib.request.Request(  # noqa: S310 - our own server on 127.0.0.1
            f"{self.url}api/sessions",
            data=body.encode(),
            headers={"Authorization": f"token {self.token}", "Content-Type": "application/json"},
            method="POST",
        )
        with urllib.request.urlopen(request, timeout=60):  # noqa: S310
            pass


def write_notebook(path: Path, *cells: str) -> None:
    """A notebook of code cells, without outputs, for the python3 kernel."""
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(source) for source in cells]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)


def _settings(folder: Path) -> None:
    """Front-end settings for a test: start a notebook's kernel without asking, ask nothing about news."""
    for plugin, values in (
        ("@jupyterlab/notebook-extension/tracker", {"autoStartDefaultKernel": True}),
        ("@jupyterlab/apputils-extension/notification", {"fetchNews": "false"}),
    ):
        path = folder / f"{plugin}.jupyterlab-settings"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(values), encoding="utf-8")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _answers(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=5) as reply:  # noqa: S310 - our own server on 127.0.0.1
            return bool(reply.status == 200)
    except (urllib.error.URLError, OSError):
        return False


@contextmanager
def jupyter_server(root: Path) -> Iterator[Server]:
    """Run ``jupyter lab`` on a free loopback port serving ``root``; stop it (and its kernels) afterwards.

    Its configuration, data and runtime files are kept in ``root``'s sibling folders, so the user's
    own settings play no part; the widget's front-end code comes with the Python packages.
    """
    token = secrets.token_hex(16)
    port = _free_port()
    home = root.parent / "jupyter-home"
    home.mkdir(exist_ok=True)
    env = {
        **os.environ,
        "JUPYTER_CONFIG_DIR": str(home / "config"),
        "JUPYTER_RUNTIME_DIR": str(home / "runtime"),
        "JUPYTERLAB_SETTINGS_DIR": str(home / "lab-settings"),
        "JUPYTERLAB_WORKSPACES_DIR": str(home / "lab-workspaces"),
        "IPYTHONDIR": str(home / "ipython"),
        # In a virtual environment made with --system-site-packages, the front-end extensions of the
        # packages it shares (ipywidgets', anywidget's) are under the base prefix, not its own.
        "JUPYTER_PATH": os.pathsep.join(
            p
            for p in (os.environ.get("JUPYTER_PATH", ""), str(Path(sys.base_prefix) / "share" / "jupyter"))
            if p
        ),
    }
    command = [
        sys.executable,
        "-m",
        "jupyterlab",
        "--no-browser",
        "--ip=127.0.0.1",
        f"--port={port}",
        "--ServerApp.port_retries=0",
        f"--IdentityProvider.token={token}",
        f"--ServerApp.root_dir={root}",
        "--LabApp.news_url=",  # no news fetched from the internet
        "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
        "--LabApp.extension_manager=readonly",  # nothing asked of PyPI
    ]
    if os.geteuid() == 0:  # CI's containers run as root
        command.append("--allow-root")
    _settings(home / "lab-settings")
    log = (home / "server.log").open("w")
    process = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)  # noqa: S603
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + START_LIMIT
        while not _answers(f"{url}api/status?token={token}"):
            if process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"jupyter lab did not start: {(home / 'server.log').read_text()[-2000:]}")
            time.sleep(0.2)
        yield Server(url, token, root)
    finally:
        _stop_kernels(url, token)
        # The server is in a process group of its own.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(30)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(30)
        log.close()


def _stop_kernels(url: str, token: str) -> None:
    """Ask the server to shut its kernels down (they run in sessions of their own)."""
    headers = {"Authorization": f"token {token}"}
    try:
        listing = urllib.request.Request(f"{url}api/kernels", headers=headers)  # noqa: S310
        with urllib.request.urlopen(listing, timeout=10) as r:  # noqa: S310 - our own server on 127.0.0.1
            kernels = json.loads(r.read())
        for kernel in kernels:
            address = f"{url}api/kernels/{kernel['id']}"
            request = urllib.request.Request(address, headers=headers, method="DELETE")  # noqa: S310
            with urllib.request.urlopen(request, timeout=30):  # noqa: S310 - our own server on 127.0.0.1
                pass
    except (urllib.error.URLError, OSError, ValueError):
        return  # the server is gone already; its kernels went with it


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
        from playwright.sync_api import TimeoutError as Timeout

        try:
            return self.page.wait_for_function(f"() => {condition}", timeout=WAIT_MS).json_value()
        except Timeout:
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
