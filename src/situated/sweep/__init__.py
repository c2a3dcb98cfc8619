"""Sweeps: many delivery-robot episodes over worlds, plans, parameters and seeds (``situated sweep``).

A sweep file looks like this (every key is optional); ``examples/sweep.yaml``
is one to start from::

    worlds: [default, {generate: office_floor, size: 5, seed: 1}]
    plans: [null]                              # null: each world's own plan; a plan must suit every world
    parameters:                                # lists form a grid
      straight_within: [5, 11, 20]
      whisker_length: [4, 6]
    seeds: [0, 1]                              # with start_jitter, each seed moves the start
    start_jitter: 1.0
    sample: grid                               # or random, with samples: N and ranges {min, max}
    max_ticks: 5000
    output: results.parquet

A file is checked whole before anything runs: each key's type and range, the
number of episodes (at most :data:`MAX_EPISODES`), and each plan against each
world. See ``docs/batch.md``.
"""

from __future__ import annotations

from ._spec import MAX_EPISODES as MAX_EPISODES
from ._spec import MAX_TICKS as MAX_TICKS
from ._spec import Episode as Episode
from ._spec import SweepSpec as SweepSpec
from ._spec import count as count
from ._spec import expand as expand
from ._spec import load_spec as load_spec

__all__ = ["MAX_EPISODES", "MAX_TICKS", "Episode", "SweepSpec", "count", "expand", "load_spec"]
