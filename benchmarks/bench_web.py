"""How fast the live viewer is, in Debian's Chromium against a real `situated serve` on 127.0.0.1.

Prints three figures:

* frames per second the page draws at normal speed (30 ticks/s) with a path of
  2,000 points or more, and the mean time one frame takes to draw;
* ticks per second the server simulates at full speed while that page watches,
  next to the bare runner's speed on the same world in this process; each
  also per second of CPU time the process got, which says more than wall-clock
  figures on a busy machine (the load average is printed too);
* with ``--flood``, the normal-speed page's frames per second again while a
  script floods the server from another connection, as fast as it can, with
  timeline requests of the most rows allowed, then with ``add_wall`` messages
  (reconnecting whenever the server closes it), and how many of its messages
  the server carried out.

The world is the default one with its plan repeated 1,000 times (about
220,000 ticks). Whenever the plan is finished the page presses reset and play,
and the bare runner resets, so both keep running; the server's count of ticks
run (``ticks_run`` in its frames) goes on across resets. A far longer plan
would measure mostly the Python top layer copying its ``to_do`` at each leg.
``--repeat`` takes several windows of each figure and prints their median.

    python benchmarks/bench_web.py [--seconds 5] [--repeat 3] [--flood]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from playwright.sync_api import Page, sync_playwright
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from situated.delivery import delivery_robot, plan_finished
from situated.delivery.scenario import load_scenario
from situated.runner import Runner, StopReason
from situated.web.protocol import MAX_TIMELINE_ROWS

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
SERVE = "import sys; from situated.web.cli import serve; serve.main(sys.argv[1:], prog_name='situated serve')"


def world_file(folder: Path) -> Path:
    """The default world with its plan repeated, so that a run lasts a while between resets."""
    text = (Path(__file__).parent.parent / "src/situated/delivery/worlds/default.yaml").read_text()
    data = yaml.safe_load(text)
    data["plan"] = ["o109", "storage", "o109", "o103"] * 1000
    path = folder / "long.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def bare_runner(path: Path, seconds: float) -> tuple[float, float]:
    """Ticks per second, and per CPU-second, of the runner alone (traces on) on the same world."""
    sc = load_scenario(path)
    runner = Runner(delivery_robot(sc.world, sc.plan, body=sc.body, middle=sc.middle))
    ticks = 0
    t0, c0 = time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        result = runner.run(2000, plan_finished)
        ticks += result.ticks
        if result.reason is StopReason.UNTIL:
            runner.reset()
    return ticks / (time.perf_counter() - t0), ticks / (time.process_time() - c0)


def cpu_seconds(pid: int) -> float:
    """User and system CPU time of process ``pid`` so far (Linux); 0 once it has gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def browser_pids() -> list[int]:
    """The Chromium processes started from this one: the browser, its renderers, GPU and utility processes."""
    parents: dict[int, int] = {}
    commands: dict[int, bytes] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
                commands[int(entry.name)] = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])

    def ours(pid: int) -> bool:
        while pid > 1:
            pid = parents.get(pid, 0)
            if pid == os.getpid():
                return True
        return False

    return [pid for pid, cmd in commands.items() if b"chromium" in cmd and ours(pid)]


# Keeps the page's run going: when the plan is finished it presses reset, then play.
KEEP_RUNNING = """() => {
  const s = window.situated;
  setInterval(() => {
    if (s.state.frame && s.state.frame.status === "finished") {
      s.send({type: "reset"});
      s.send({type: "play"});
    }
  }, 20);
}"""


class Flood(NamedTuple):
    """What a flooding connection got done."""

    sent: int
    """Messages it sent into its socket (the server reads them only as fast as its allowance lets it)."""
    answered: int
    """Replies it got: timelines, and errors (walls past the cap)."""
    closed: int
    """Times the server closed the connection for flooding."""


#: Messages per second the flooding script sends (the issue that asked for the allowance saw 900).
FLOOD_RATE = 1000.0


class Flooder:
    """A script on this machine sending one message over and over, reconnecting whenever closed.

    The server stops reading a connection that sends faster than its allowance, so the script's
    sends block; :meth:`stop` shuts its socket to end them.
    """

    def __init__(self, url: str, message: str) -> None:
        """Start flooding the server at ``url`` with ``message`` from a thread."""
        self.address = "ws" + url.removeprefix("http").rstrip("/") + "/ws"
        self.message = message
        self.sent = self.answered = self.closed = 0
        self.stopping = threading.Event()
        self.ws: Any = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _read(self, ws: Any) -> None:
        with contextlib.suppress(ConnectionClosed):
            for text in ws:
                if json.loads(text)["type"] in {"timeline", "error"}:
                    self.answered += 1

    def _run(self) -> None:
        while not self.stopping.is_set():
            try:
                with connect(self.address, max_queue=None) as ws:
                    self.ws = ws
                    threading.Thread(target=self._read, args=(ws,), daemon=True).start()
                    start = time.perf_counter()
                    while not self.stopping.is_set():
                        ws.send(self.message)
                        self.sent += 1
                        # At FLOOD_RATE: as fast as it can would measure this script's share of the
                        # machine's two cores more than the server.
                        time.sleep(max(0.0, start + self.sent / FLOOD_RATE - time.perf_counter()))
            except (ConnectionClosed, OSError):
                if not self.stopping.is_set():
                    self.closed += 1

    def stop(self) -> Flood:
        """Stop, and say what got done."""
        self.stopping.set()
        if self.ws is not None:
            with contextlib.suppress(OSError):
                self.ws.socket.shutdown(socket.SHUT_RDWR)
        self.thread.join(30)
        return Flood(self.sent, self.answered, self.closed)


class Watched(NamedTuple):
    """What the page got over a window."""

    frames: float
    """Frames received per second."""
    drawn: float
    """Frames drawn per second."""
    ticks: float
    """Ticks the simulation advanced per second, as the page's frames show it."""
    server: float
    """The server's CPU share, in cores."""


def watch(page: Page, server: int, seconds: float) -> Watched:
    """Frames the page received and drew, ticks simulated, and the server's CPU share over ``seconds``."""
    read = (
        "() => [window.situated.stats.framesReceived, window.situated.stats.frames,"
        " window.situated.state.frame.ticks_run, performance.now()]"
    )
    r0, d0, k0, t0 = page.evaluate(read)
    c0 = cpu_seconds(server)
    time.sleep(seconds)
    r1, d1, k1, t1 = page.evaluate(read)
    wall = (t1 - t0) / 1000
    return Watched((r1 - r0) / wall, (d1 - d0) / wall, (k1 - k0) / wall, (cpu_seconds(server) - c0) / wall)


def flooded(page: Page, server: int, url: str, message: str, seconds: float) -> tuple[Watched, Flood]:
    """What the page got while another connection flooded the server with ``message``."""
    flooder = Flooder(url, message)
    time.sleep(0.5)
    watched = watch(page, server, seconds)
    return watched, flooder.stop()


def normal_speed(page: Page, seconds: float) -> None:
    """Normal speed with a long path: run 2,000 ticks at once, then play at 30 ticks/s; print frames/s."""
    js = page.evaluate
    js("() => window.situated.send({type: 'step', ticks: 2000})")
    page.wait_for_function("() => window.situated.state.path.n >= 2000", timeout=15000)
    js("() => window.situated.send({type: 'speed', ticks_per_second: 30})")
    js("() => window.situated.send({type: 'play'})")
    time.sleep(1.0)
    read = "() => [window.situated.stats.frames, window.situated.stats.drawMs, performance.now()]"
    f0, d0, t0 = js(read)
    time.sleep(seconds)
    f1, d1, t1 = js(read)
    n = js("() => window.situated.state.path.n")
    fps = (f1 - f0) / ((t1 - t0) / 1000)
    draw_ms = (d1 - d0) / max(1, f1 - f0)
    print(f"normal speed: {fps:.1f} frames/s drawn, {n}-point path; {draw_ms:.2f} ms per frame")


def print_floods(page: Page, server: int, url: str, seconds: float) -> None:
    """The page at normal speed alone, then while a script floods the server with timelines, then walls."""
    w = watch(page, server, seconds)
    print(
        f"normal speed, alone: {w.frames:.1f} frames/s received, {w.drawn:.1f} drawn; {w.ticks:.1f} ticks/s;"
        f" server CPU {w.server:.0%} of a core"
    )
    rows = {"type": "timeline", "level": "body", "first_row": 0, "count": MAX_TIMELINE_ROWS}
    wall = {"type": "add_wall", "start": [300, 300], "end": [301, 301]}
    for name, message in (("timeline", rows), ("add_wall", wall)):
        w, f = flooded(page, server, url, json.dumps(message), seconds)
        print(
            f"normal speed, a script flooding with {name}: {w.frames:.1f} frames/s received,"
            f" {w.drawn:.1f} drawn; {w.ticks:.1f} ticks/s; server CPU {w.server:.0%} of a core;"
            f" the script sent {f.sent / seconds:,.0f} messages/s, {f.answered} carried out,"
            f" and was disconnected {f.closed} times"
        )


class FullSpeed(NamedTuple):
    """One window at full speed."""

    tps: float
    """Ticks simulated per second."""
    per_cpu: float
    """Ticks per CPU-second the server process got."""
    fps: float
    """Frames per second the page received."""
    server: float
    """The server's CPU share, in cores."""
    browser: float
    """All of Chromium's processes' CPU share, in cores."""


def full_speed(page: Page, server: subprocess.Popen[str], seconds: float) -> FullSpeed:
    """Ticks per second and per server CPU-second at full speed, frames the page got, and CPU shares."""
    js = page.evaluate
    read = "() => [situated.state.frame.ticks_run, situated.stats.framesReceived, performance.now()]"
    browser = browser_pids()
    k0, f0, t0 = js(read)
    c0 = cpu_seconds(server.pid)
    b0 = sum(map(cpu_seconds, browser))
    time.sleep(seconds)
    k1, f1, t1 = js(read)
    cpu = cpu_seconds(server.pid) - c0
    b1 = sum(map(cpu_seconds, browser))
    wall = (t1 - t0) / 1000
    ticks = k1 - k0
    return FullSpeed(ticks / wall, ticks / max(cpu, 1e-9), (f1 - f0) / wall, cpu / wall, (b1 - b0) / wall)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="length of each measurement")
    parser.add_argument("--repeat", type=int, default=1, help="windows per figure; the median is printed")
    parser.add_argument("--flood", action="store_true", help="the page while a script floods the server")
    args = parser.parse_args()
    seconds, repeat = args.seconds, max(1, args.repeat)
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as folder:
        path = world_file(Path(folder))
        server = subprocess.Popen(  # noqa: S603 - our own interpreter and fixed arguments
            [sys.executable, "-c", SERVE, str(path), "--port", "0"], stdout=subprocess.PIPE, text=True
        )
        try:
            if server.stdout is None:
                raise RuntimeError("the server's output is not readable")
            url = server.stdout.readline().split(" at ")[1].split()[0]
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
                page = browser.new_page(viewport={"width": 1400, "height": 850})
                page.goto(url)
                page.wait_for_function("() => window.situated && window.situated.state.frame", timeout=15000)
                js = page.evaluate

                normal_speed(page, seconds)
                if args.flood:
                    print_floods(page, server.pid, url, seconds)

                # Full speed with the same page watching.
                js(KEEP_RUNNING)
                js("() => window.situated.send({type: 'speed', ticks_per_second: null})")
                time.sleep(1.0)
                runs = [full_speed(page, server, seconds) for _ in range(repeat)]
                for r in runs:
                    print(
                        f"full speed: {r.tps:,.0f} ticks/s simulated, one page watching"
                        f" ({r.fps:.0f} frames/s sent); {r.per_cpu:,.0f} ticks per server CPU-second;"
                        f" CPU: server {r.server:.0%}, browser {r.browser:.0%} of a core"
                    )
                if repeat > 1:
                    print(
                        f"full speed, median: {statistics.median(r.tps for r in runs):,.0f} ticks/s,"
                        f" {statistics.median(r.per_cpu for r in runs):,.0f} per server CPU-second;"
                        f" browser {statistics.median(r.browser for r in runs):.0%} of a core"
                        f" at {statistics.median(r.fps for r in runs):.0f} frames/s"
                    )
                browser.close()
        finally:
            server.send_signal(signal.SIGINT)
            server.wait(timeout=30)
        bare = [bare_runner(path, seconds) for _ in range(repeat)]
        for tps, per_cpu in bare:
            print(f"bare runner, same world, this process: {tps:,.0f} ticks/s; {per_cpu:,.0f} per CPU-second")
        if repeat > 1:
            print(
                f"bare runner, median: {statistics.median(r[0] for r in bare):,.0f} ticks/s,"
                f" {statistics.median(r[1] for r in bare):,.0f} per CPU-second"
            )
        print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
