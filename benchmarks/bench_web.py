"""How fast the live viewer is, in Debian's Chromium against a real `situated serve` on 127.0.0.1.

Prints two figures:

* frames per second the page draws at normal speed (30 ticks/s) with a path of
  2,000 points or more, and the mean time one frame takes to draw;
* ticks per second the server simulates at full speed while that page watches,
  next to the bare runner's speed on the same world in this process.

    python benchmarks/bench_web.py [--seconds 5]
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml
from playwright.sync_api import sync_playwright

from situated.delivery import MiddleConfig, delivery_robot, plan_finished
from situated.runner import Runner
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
    """The default world with its plan repeated, so a full-speed run lasts well past the measurement."""
    text = (Path(__file__).parent.parent / "src/situated/worlds/default.yaml").read_text()
    data = yaml.safe_load(text)
    data["plan"] = ["o109", "storage", "o109", "o103"] * 5000
    path = folder / "long.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def bare_runner(path: Path, seconds: float) -> float:
    """Ticks per second of the runner alone (traces on) on the same world."""
    sc = load_scenario(path)
    runner = Runner(delivery_robot(sc.world, sc.plan, middle=MiddleConfig(give_up_after=200)))
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        runner.run(2000, plan_finished)
    return runner.tick / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    seconds = parser.parse_args().seconds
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
                js("() => window.situated.send({type: 'speed', ticks_per_second: null})")
                time.sleep(1.0)
                k0, t0 = js("() => [window.situated.state.frame.tick, performance.now()]")
                f0 = js("() => window.situated.stats.framesReceived")
                time.sleep(seconds)
                k1, t1 = js("() => [window.situated.state.frame.tick, performance.now()]")
                f1 = js("() => window.situated.stats.framesReceived")
                tps = (k1 - k0) / ((t1 - t0) / 1000)
                rate = (f1 - f0) / ((t1 - t0) / 1000)
                print(
                    f"full speed: {tps:,.0f} ticks/s simulated, one page watching ({rate:.0f} frames/s sent)"
                )
                browser.close()
        finally:
            server.send_signal(signal.SIGINT)
            server.wait(timeout=30)
        print(f"bare runner, same world, this process: {bare_runner(path, seconds):,.0f} ticks/s")


if __name__ == "__main__":
    main()
