"""How fast the live viewer is, in Debian's Chromium against a real `situated serve` on 127.0.0.1.

Prints two figures:

* frames per second the page draws at normal speed (30 ticks/s) with a path of
  2,000 points or more, and the mean time one frame takes to draw;
* ticks per second the server simulates at full speed while that page watches,
  next to the bare runner's speed on the same world in this process; each
  also per second of CPU time the process got, which says more than wall-clock
  figures on a busy machine (the load average is printed too).

The world is the default one with its plan repeated 1,000 times (about
220,000 ticks). Whenever the plan is finished the page presses reset and play,
and the bare runner resets, so both keep running; the server's count of ticks
run (``ticks_run`` in its frames) goes on across resets. A far longer plan
would measure mostly the Python top layer copying its ``to_do`` at each leg.
``--repeat`` takes several windows of each figure and prints their median.

    python benchmarks/bench_web.py [--seconds 5] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import yaml
from playwright.sync_api import Page, sync_playwright

from situated.delivery import delivery_robot, plan_finished
from situated.runner import Runner, StopReason
from situated.scenario import load_scenario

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
    text = (Path(__file__).parent.parent / "src/situated/worlds/default.yaml").read_text()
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

                # Normal speed with a long path: run 2,000 ticks at once, then play at 30 ticks/s.
                js("() => window.situated.send({type: 'step', ticks: 2000})")
                page.wait_for_function("() => window.situated.state.path.n >= 2000", timeout=15000)
                js("() => window.situated.send({type: 'speed', ticks_per_second: 30})")
                js("() => window.situated.send({type: 'play'})")
                time.sleep(1.0)
                f0, d0, t0 = js(
                    "() => [window.situated.stats.frames, window.situated.stats.drawMs, performance.now()]"
                )
                time.sleep(seconds)
                f1, d1, t1 = js(
                    "() => [window.situated.stats.frames, window.situated.stats.drawMs, performance.now()]"
                )
                n = js("() => window.situated.state.path.n")
                fps = (f1 - f0) / ((t1 - t0) / 1000)
                draw_ms = (d1 - d0) / max(1, f1 - f0)
                print(f"normal speed: {fps:.1f} frames/s drawn, {n}-point path; {draw_ms:.2f} ms per frame")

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
