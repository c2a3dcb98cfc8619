"""Edit the world while the robot drives, export the run as a scenario, and run it again.

A viewer's session (:class:`situated.web.Session`, what ``situated serve``
and the notebook widget drive) is edited here from Python as a page edits it:
a wall is drawn across the robot's way after tick 30, and a new location is
put first in the plan. "Export scenario" writes the run as ``scenario.zip``
(the edits become the world file's events and the plan's changes), and
``situated run scenario.zip`` runs it again. Run it with
``python examples/edit_and_export.py`` (it needs ``pip install '.[web]'``);
it prints::

    scenario.zip: 2 events, 1 plan change; its run is the session's, byte for byte: True
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path

import yaml

from situated.cli import main
from situated.delivery.bundle import write_bundle
from situated.delivery.scenario import load_scenario
from situated.web import Session
from situated.web.export import trace_job
from situated.web.scenario_export import scenario_files

session = Session(load_scenario("closing_wall"), speed=None)
page = session.attach()  # the edits come from a "page", as they would from the browser
session.advance(30)
for edit in (
    {"type": "add_wall", "start": [50, -5], "end": [50, 5]},
    {"type": "add_location", "name": "corner", "at": [40, 20]},
    {"type": "plan_insert", "name": "corner", "index": 0},
):
    session.carry_out(json.dumps(edit), page)
session.advance(400)

files, warnings = scenario_files(session)
write_bundle(Path("scenario.zip"), files)
events = yaml.safe_load(files["world.yaml"])["events"]
changes = yaml.safe_load(files["scenario.yaml"])["plan_changes"]
hand = len(events) - len(load_scenario("closing_wall").script.events)

with tempfile.TemporaryDirectory() as folder:
    again = Path(folder) / "again.csv"
    ticks = str(session.runner.tick)
    with contextlib.redirect_stdout(io.StringIO()):  # the run's own summary, not shown here
        code = main(["run", "scenario.zip", "--steps", ticks, "--no-plot", "--trace", str(again)])
    same = code == 0 and again.read_bytes() == trace_job(session)()
print(f"scenario.zip: {hand} events, {len(changes)} plan change;", "its run is the session's, byte for byte:", same)
