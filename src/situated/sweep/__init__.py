"""Sweeps: many delivery-robot episodes over worlds, plans, parameters and seeds (``situated sweep``).

A sweep file looks like this (every key is optional)::

    worlds: [default, {generate: office_floor, size: 5, seed: 1}]
    plans: [[o109, storage, o109, o103]]      # null: the world's own plan
    parameters:                                # lists form a grid
      straight_within: [5, 11, 20]
      whisker_length: [4, 6]
    seeds: [0, 1]                              # with start_jitter, each seed moves the start
    start_jitter: 1.0
    sample: grid                               # or random, with samples: N and ranges {min, max}
    max_ticks: 5000
    output: results.parquet

See ``docs/batch.md``.
"""

from __future__ import annotations

from ._spec import Episode as Episode
from ._spec import SweepSpec as SweepSpec
from ._spec import expand as expand
from ._spec import load_spec as load_spec

__all__ = ["Episode", "SweepSpec", "expand", "load_spec"]
