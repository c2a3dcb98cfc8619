"""The seed's arguments as experiments: each runs many episodes and writes a plot and a table.

* ``latency``: a perceive-reason-act pipeline against a hierarchy, as the time to think grows;
* ``state``: purely reactive, dead-reckoning and world-model controllers on the same task;
* ``noise``: the same three controllers as the body gets less perfect.

Run one with ``situated experiment NAME`` or :func:`run_experiment`; see ``docs/experiments/``.
"""

from __future__ import annotations

from ._registry import EXPERIMENTS, Experiment, Result, Written, run_experiment

__all__ = ["EXPERIMENTS", "Experiment", "Result", "Written", "run_experiment"]
