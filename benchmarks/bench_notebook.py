"""How fast the notebook widget runs the robot at full speed, and how many frames it sends.

The widget's kernel side (``situated.notebook``) runs in an asyncio loop, as in ipykernel, with a
comm that encodes every message to JSON as the kernel does and counts it, in place of a front
end. Prints, for each window of ``--seconds`` (after a second's warm-up) and their median over
``--repeat``:

* ticks per second at full speed, wall clock and per second of this process's CPU time;
* frames per second the widget sent (and per CPU-second: a frame goes out after each 25 ms slice of
  ticks, so on a busy machine, where a slice takes longer by the clock, fewer go out a second), and
  the mean time to build and encode one;
* the bare runner's ticks per second on the same world, in this process, for comparison.

The world is the default one with its plan repeated 1,000 times, as ``bench_web.py`` runs it;
when the plan is finished the benchmark resets and plays again, as that page does.

With ``--jupyterlab`` it also runs the widget in a real JupyterLab 4 in Debian's Chromium (a server
on 127.0.0.1 with a token, started here and stopped after) and prints the frames per second the
widget's canvas drew, and the ticks per second the kernel ran meanwhile.

    python benchmarks/bench_notebook.py [--seconds 5] [--repeat 3] [--jupyterlab]
"""

# The benchmark reads the widget's and the session's counters, and delivers the front end's message as
# ipywidgets does, through private names.
# ruff: noqa: SLF001

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from comm import DummyComm

from situated.delivery import delivery_robot, plan_finished
from situated.delivery.scenario import Scenario, load_scenario
from situated.notebook import show
from situated.runner import Runner, StopReason


def long_plan() -> Scenario:
    scenario = load_scenario("default")
    return dataclasses.replace(scenario, plan=scenario.plan * 1000, source="default, plan x 1000")


class CountingComm(DummyComm):  # type: ignore[misc]
    """A front end that takes every message as the kernel would send it: encoded to JSON."""

    def __init__(self) -> None:
        self.frames = 0
        self.encode_seconds = 0.0
        super().__init__()

    def publish_msg(self, msg_type: str, data: Any = None, *_: Any, **__: Any) -> None:
        del msg_type
        t0 = time.perf_counter()
        json.dumps(data, allow_nan=False)
        self.encode_seconds += time.perf_counter() - t0
        if data and data.get("content", {}).get("type") == "frame":
            self.frames += 1


async def widget_window(seconds: float) -> dict[str, float]:
    widget = show(long_plan(), speed=None)
    comm = CountingComm()
    widget.comm = comm
    widget._handle_msg(
        {"content": {"data": {"method": "custom", "content": {"type": "connect"}}}, "buffers": []}
    )
    session = widget.session
    build = 0.0
    frame = session.frame

    def timed(watcher: Any) -> dict[str, Any]:
        nonlocal build
        t0 = time.perf_counter()
        out = frame(watcher)
        build += time.perf_counter() - t0
        return out

    session.frame = timed  # type: ignore[method-assign]

    async def keep_going() -> None:
        while True:
            if session.status.value == "finished":
                widget.reset()
                widget.play()
            await asyncio.sleep(0.05)

    keeper = asyncio.get_running_loop().create_task(keep_going())
    widget.play()
    await asyncio.sleep(1.0)  # warm up: the full-speed slices size themselves to the machine
    ticks0, frames0 = session.pacer.ticks_run, comm.frames
    wall0, cpu0 = time.perf_counter(), time.process_time()
    build, comm.encode_seconds = 0.0, 0.0
    await asyncio.sleep(seconds)
    ticks, frames = session.pacer.ticks_run - ticks0, comm.frames - frames0
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    keeper.cancel()
    widget.close()
    return {
        "tps": ticks / wall,
        "tps_cpu": ticks / cpu,
        "fps": frames / wall,
        "fps_cpu": frames / cpu,
        "frame_ms": 1000 * (build + comm.encode_seconds) / max(1, frames),
    }


def bare_runner(seconds: float) -> float:
    scenario = long_plan()
    runner = Runner(delivery_robot(scenario.world, scenario.plan, body=scenario.body, middle=scenario.middle))
    ticks, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        result = runner.run(20_000, plan_finished)
        ticks += result.ticks
        if result.reason is StopReason.UNTIL:
            runner.reset()
    return ticks / (time.perf_counter() - start)


#: A cell that resets and plays the widget whenever its plan is finished, in the kernel.
KEEP_GOING = """import asyncio

async def keep_going():
    while True:
        if widget.session.status.value == "finished":
            widget.reset()
            widget.play()
        await asyncio.sleep(0.05)

keeper = asyncio.get_running_loop().create_task(keep_going())"""


def jupyterlab_window(seconds: float) -> dict[str, float]:
    """The widget at full speed in a real JupyterLab: frames its canvas drew, ticks the kernel ran."""
    sys.path[:0] = [
        str(Path(__file__).parents[1] / "tests" / "notebook"),
        str(Path(__file__).parents[1] / "tests" / "web"),
    ]
    from jupytertools import Front, jupyter_server, write_notebook
    from livetools import CHROMIUM, CHROMIUM_ARGS
    from playwright.sync_api import sync_playwright

    viewer = "document.querySelector('.situated.widget').situated"
    code = (
        "import dataclasses\nfrom situated.notebook import show\n"
        "from situated.delivery.scenario import load_scenario\n"
        "s = load_scenario('default')\n"
        "widget = show(dataclasses.replace(s, plan=s.plan * 1000), speed=None)\nwidget"
    )
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder) / "notebooks"
        root.mkdir()
        write_notebook(root / "bench.ipynb", code, KEEP_GOING)
        with jupyter_server(root) as server, sync_playwright() as p:
            server.start_kernel("bench.ipynb")
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
            tab = Front(browser, server.lab("bench.ipynb"))
            tab.run_cell(0)
            tab.wait(f"document.querySelector('.situated.widget') && {viewer}.state.frame")
            tab.run_cell(1)
            tab.page.locator(".situated.widget #play").click()
            tab.wait(f"{viewer}.state.frame.ticks_run > 0")
            time.sleep(1.0)
            figures = f"[{viewer}.stats.frames, {viewer}.state.frame.ticks_run, performance.now()]"
            before = tab.js(figures)
            time.sleep(seconds)
            after = tab.js(figures)
            browser.close()
    elapsed = (after[2] - before[2]) / 1000
    return {"fps": (after[0] - before[0]) / elapsed, "tps": (after[1] - before[1]) / elapsed}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--jupyterlab", action="store_true", help="also measure in a real JupyterLab")
    args = parser.parse_args()
    windows = [asyncio.run(widget_window(args.seconds)) for _ in range(args.repeat)]
    bare = [bare_runner(args.seconds) for _ in range(args.repeat)]

    def median(key: str) -> float:
        return statistics.median(w[key] for w in windows)

    print(f"load average {os.getloadavg()[0]:.1f}; {args.repeat} windows of {args.seconds:g} s, medians")
    print(f"widget at full speed: {median('tps'):,.0f} ticks/s ({median('tps_cpu'):,.0f} per CPU-second)")
    each = ", ".join(f"{w['tps']:,.0f}" for w in windows)
    print(f"  windows: {each} ticks/s")
    print(
        f"  frames sent: {median('fps'):.1f} a second ({median('fps_cpu'):.1f} per CPU-second),"
        f" {median('frame_ms'):.2f} ms each to build and encode"
    )
    print(f"bare runner, same world: {statistics.median(bare):,.0f} ticks/s")
    if args.jupyterlab:
        lab = [jupyterlab_window(args.seconds) for _ in range(args.repeat)]
        print(
            f"in JupyterLab 4 (Chromium): {statistics.median(w['fps'] for w in lab):.1f} frames/s drawn,"
            f" {statistics.median(w['tps'] for w in lab):,.0f} ticks/s"
        )


if __name__ == "__main__":
    main()
