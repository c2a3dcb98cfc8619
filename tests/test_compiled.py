"""The installed package runs its hot path as compiled code, with the behaviour of its source.

Under ``SITUATED_PURE=1`` the same tests check that the hot path runs from source instead.
"""

from __future__ import annotations

import copy
import importlib
import os
import pickle
import subprocess
import sys

import pytest

from compiled import COMPILED_MODULES
from situated import Runner
from situated._pure import is_pure
from situated.delivery import MiddleConfig, PlanReport, Progress, TopState, delivery_robot, plan_finished
from situated.delivery.body import BodyConfig
from situated.delivery.scenario import load_scenario
from situated.geometry import Point, Segment, SegmentGrid, SegmentTable
from situated.world import Pose
from toys import Counter, Threshold


@pytest.mark.parametrize("name", COMPILED_MODULES)
def test_hot_modules_are_compiled(name):
    """Installing the package built these modules as extension modules (a failed build would be silent).

    With ``SITUATED_PURE`` set, each runs from its source instead.
    """
    module = importlib.import_module(name)
    assert module.__file__ is not None
    if is_pure():
        assert module.__file__.endswith(".py"), f"{name} runs compiled although SITUATED_PURE is set"
    else:
        assert not module.__file__.endswith(".py"), f"{name} runs from source: was mypyc skipped?"


def test_pure_mode_reaches_a_fresh_interpreter():
    """``SITUATED_PURE=1`` makes a new process import every hot module from its ``.py`` source."""
    code = (
        "import importlib, sys;"
        " print(all(importlib.import_module(n).__file__.endswith('.py') for n in sys.argv[1:]))"
    )
    env = {**os.environ, "SITUATED_PURE": "1"}
    out = subprocess.run(  # noqa: S603 - our own interpreter and code
        [sys.executable, "-c", code, *COMPILED_MODULES], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "True"


@pytest.mark.parametrize(
    "value",
    [
        Point(1.5, -2.0),
        Segment(Point(0.0, 0.0), Point(3.0, 4.0)),
        SegmentTable.of((Segment(Point(0.0, 0.0), Point(3.0, 4.0)),)),
        SegmentGrid.of(SegmentTable.of((Segment(Point(0.0, 0.0), Point(3.0, 4.0)),)), 2.0),
        Pose(1.0, 2.0, 370.0),
        BodyConfig(speed=2.0),
        MiddleConfig(give_up_after=None),
        Progress(arrived=True),
        TopState(("a", "b"), "c"),
        PlanReport(arrived="o109", done=True),
    ],
    ids=type,
)
def test_frozen_values_copy_and_pickle(value):
    """Compiled frozen dataclasses still deep-copy and pickle (the checkers and the sweeps rely on it)."""
    assert copy.deepcopy(value) == value
    assert pickle.loads(pickle.dumps(value)) == value  # noqa: S301 - our own bytes


def test_python_subclass_names_reach_the_traces():
    """A Python subclass's class attribute ``name`` is what the runner and repr see."""
    runner = Runner(Threshold(Counter()))
    assert [(b.lower, b.upper) for b in runner.boundaries] == [
        ("counter", "threshold"),
        ("threshold", "runner"),
    ]
    assert repr(runner.top) == "<threshold<counter>>"


def test_a_run_pickles_its_traces():
    """The traces of a compiled run can be sent to another process."""
    sc = load_scenario("default")
    runner = Runner(delivery_robot(sc.world, sc.plan))
    runner.run(400, plan_finished)
    body = runner.boundaries[0]
    again = pickle.loads(pickle.dumps(body))  # noqa: S301 - our own bytes
    assert again.percepts == body.percepts
    assert again.commands == body.commands
