"""A real Jupyter server (JupyterLab 4 and Notebook 7) on 127.0.0.1 with a token, for the browser tests."""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import nbformat

#: Longest a server may take to start, in seconds (a cold start on a loaded machine takes 10-20).
START_LIMIT = 120.0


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
    jupyter = shutil.which("jupyter")
    if jupyter is None:
        raise RuntimeError("jupyter is not installed: pip install 'situated[test]'")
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
