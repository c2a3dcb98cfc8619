"""Sweep specifications: YAML validated by pydantic, counted, checked against their worlds, expanded."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import random
from collections.abc import Hashable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Generic, Literal, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError
from typing_extensions import TypeAliasType

from situated.errors import SituatedError

__all__ = [
    "MAX_EPISODES",
    "MAX_SPEC_BYTES",
    "MAX_TICKS",
    "PARAMETERS",
    "Episode",
    "SweepSpec",
    "count",
    "expand",
    "load_spec",
]

#: Controller and body numbers a sweep may vary, with their defaults.
PARAMETERS: dict[str, float | int | None] = {
    "speed": 1.0,
    "turn": 18.0,
    "whisker_angle": 30.0,
    "whisker_length": 6.0,
    "straight_within": 11.0,
    "arrive_within": 3.0,
    "give_up_after": 200,
}

MAX_EPISODES = 1_000_000
"""Episodes one sweep may have: about ten minutes on two cores, and 100 MB of episodes in memory."""
MAX_TICKS = 10_000_000
"""The largest ``max_ticks``: 2,000 times the default, a few seconds of CPU per robot."""
MAX_SPEC_BYTES = 1_000_000
"""A sweep file is a few lines; a larger one is a mistake, and is not read."""
MAX_RECORDED = 100
"""Episodes one sweep may record as traces: each is run again, by the single-robot engine."""
MAX_SEED = 2**63 - 1
"""Seeds are stored in the table as 64-bit integers."""
MAX_DISTANCE = 1e6
"""Distances (per tick, or of a whisker or an arrival) are kept where float arithmetic stays exact enough."""

T = TypeVar("T")


def _shape(value: object) -> str:
    return "mapping" if isinstance(value, dict) else "plain"


# Union members are chosen by the input's shape, so that an error comes from the member the user
# meant (a mapping is a range or a generated world, anything else a list or a name); _describe drops
# these tags from the error's location.
_TAGS = frozenset({"mapping", "plain"})


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Range(_Strict, Generic[T]):
    min: T
    max: T


# A parameter's values: a list (a grid axis), or a range {min, max} to sample from. A TypeAliasType
# (typing_extensions comes with pydantic), not a plain generic alias: pydantic substitutes the item
# type, with its bounds, into _Range only through one.
Values = TypeAliasType(
    "Values",
    Annotated[
        Annotated[list[T], Field(min_length=1), Tag("plain")] | Annotated[_Range[T], Tag("mapping")],
        Discriminator(_shape),
    ],
    type_params=(T,),
)

Distance = Annotated[float, Field(ge=0, le=MAX_DISTANCE, allow_inf_nan=False)]
Degrees = Annotated[float, Field(ge=0, le=360, allow_inf_nan=False)]
Seed = Annotated[int, Field(ge=-MAX_SEED, le=MAX_SEED)]


class _Parameters(_Strict):
    """The numbers a sweep varies; each is a list of values or a range ``{min, max}``."""

    speed: Values[Distance] | None = None
    turn: Values[Degrees] | None = None
    whisker_angle: Values[Degrees] | None = None
    whisker_length: Values[Annotated[float, Field(gt=0, le=MAX_DISTANCE, allow_inf_nan=False)]] | None = None
    straight_within: Values[Annotated[float, Field(ge=0, le=180, allow_inf_nan=False)]] | None = None
    arrive_within: Values[Distance] | None = None
    give_up_after: Values[Annotated[float, Field(ge=0, le=MAX_TICKS, allow_inf_nan=False)]] | None = None
    """Ticks; 0 never gives up."""


class _Generated(_Strict):
    generate: Literal["random_world", "office_floor", "maze"]
    seed: Seed = 0
    size: Annotated[int, Field(ge=1, le=200)] = 5
    """Rooms or cells along each side (office floors and mazes)."""


World = Annotated[
    Annotated[str, Field(min_length=1), Tag("plain")] | Annotated[_Generated, Tag("mapping")],
    Discriminator(_shape),
]


class SweepSpec(_Strict):
    """A sweep file."""

    worlds: list[World] = Field(default=["default"], min_length=1)
    plans: list[Annotated[list[str], Field(min_length=1)] | None] = Field(default=[None], min_length=1)
    parameters: _Parameters = _Parameters()
    seeds: list[Seed] = Field(default=[0], min_length=1)
    sample: Literal["grid", "random"] = "grid"
    samples: Annotated[int, Field(ge=1, le=MAX_EPISODES)] = 100
    sample_seed: Seed = 0
    start_jitter: Annotated[float, Field(ge=0, le=MAX_DISTANCE, allow_inf_nan=False)] = 0.0
    max_ticks: Annotated[int, Field(ge=1, le=MAX_TICKS)] = 5000
    output: Annotated[str, Field(min_length=1)] | None = None
    record: Annotated[list[Annotated[int, Field(ge=0, lt=MAX_EPISODES)]], Field(max_length=MAX_RECORDED)] = []
    """Episodes (by number, in the sweep's order from 0) to record as traces for ``serve --replay``."""

    def varied(self) -> dict[str, list[float] | _Range[float]]:
        """The parameters the file sets, by name."""
        return {name: v for name, v in self.parameters if v is not None}


@dataclass(frozen=True, slots=True)
class Episode:
    """One simulation of a sweep."""

    world: str
    """A shipped name, a file path, or a generated world as ``generate:KIND:SIZE:SEED``."""
    plan: tuple[str, ...] | None
    params: tuple[tuple[str, float | int | None], ...]
    seed: int
    start_jitter: float
    max_ticks: int

    @property
    def id(self) -> str:
        """A stable identity, so a resumed sweep knows what it has done."""
        text = json.dumps([self.world, self.plan, self.params, self.seed, self.start_jitter, self.max_ticks])
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _describe(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    where = ".".join(str(part) for part in first["loc"] if part not in _TAGS) or "(top level)"
    got = first.get("input")
    shown = "" if isinstance(got, dict | list) else f", got {got!r}"
    return f"{source}: {where}: {first['msg'].lower()}{shown}"


class _DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping gives the same key twice."""


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (PyYAML keeps the last)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Hashable, Any]:
        seen: set[object] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, Hashable) and key in seen:
                mark = key_node.start_mark
                raise _DuplicateKeyError(None, None, f"the key {key!r} is given twice", mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _read(path: Path) -> object:
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_SPEC_BYTES + 1)
    except FileNotFoundError:
        raise SituatedError(f"{path}: no such sweep file") from None
    except OSError as err:
        raise SituatedError(f"{path}: cannot read: {err.strerror or err}") from None
    if len(raw) > MAX_SPEC_BYTES:
        raise SituatedError(f"{path}: a sweep file is at most {MAX_SPEC_BYTES:,} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SituatedError(f"{path}: not UTF-8 text (byte {err.start})") from None
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        what = "" if isinstance(err, _DuplicateKeyError) else "malformed YAML: "
        raise SituatedError(f"{path}{line}: {what}{getattr(err, 'problem', None) or 'error'}") from None


def count(spec: SweepSpec) -> int:
    """How many episodes ``spec`` has, without making them."""
    if spec.sample == "random":
        return spec.samples
    axes = [len(v) for v in spec.varied().values() if isinstance(v, list)]
    return len(spec.worlds) * len(spec.plans) * len(spec.seeds) * math.prod(axes)


def load_spec(path: Path) -> SweepSpec:
    """Read and validate a sweep file; a bad one raises a one-line :class:`SituatedError`.

    Besides each key's type and range, it checks that the sweep has at most
    :data:`MAX_EPISODES` episodes (counted, not made) and that every plan names
    locations every world has.
    """
    data = _read(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SituatedError(
            f"{path}: expected a mapping of keys (worlds, plans, parameters, ...) at the top level"
        )
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        raise SituatedError(_describe(err, str(path))) from None
    for name, values in spec.varied().items():
        if isinstance(values, _Range) and values.min > values.max:
            raise SituatedError(f"{path}: parameters.{name}: min is greater than max")
        if isinstance(values, _Range) and spec.sample == "grid":
            raise SituatedError(f"{path}: parameters.{name}: a range needs sample: random")
    n = count(spec)
    if n > MAX_EPISODES:
        raise SituatedError(
            f"{path}: the sweep has {n:,} episodes (worlds x plans x parameter values x seeds);"
            f" at most {MAX_EPISODES:,} a sweep: split it into several"
        )
    _check_worlds(spec, path)
    return spec


def _check_worlds(spec: SweepSpec, path: Path) -> None:
    """Load each world once and check each plan against it: a mismatch is one line, not a column of errors."""
    from ._run import load_world

    base = path.parent
    for i, w in enumerate(spec.worlds):
        key = _world_key(w, base)
        try:
            world, own_plan, _ = load_world(key)
        except SituatedError as err:
            raise SituatedError(f"{path}: worlds.{i}: {err}") from None
        for j, plan in enumerate(spec.plans):
            names = plan if plan is not None else own_plan
            missing = [name for name in names if name not in world.locations]
            if missing:
                known = sorted(world.locations)
                shown = ", ".join(known[:8]) + (f", ... ({len(known)} in all)" if len(known) > 8 else "")
                which = f"plans.{j}" if plan is not None else f"plans.{j} (null: the world's own plan)"
                raise SituatedError(
                    f"{path}: {which}: worlds.{i} ({_shown(w)}) has no location {missing[0]!r}"
                    f" (it has: {shown or 'none'})"
                )


def _shown(w: str | _Generated) -> str:
    return w if isinstance(w, str) else f"{w.generate} size {w.size} seed {w.seed}"


def _world_key(w: str | _Generated, base: Path) -> str:
    if isinstance(w, _Generated):
        return f"generate:{w.generate}:{w.size}:{w.seed}"
    if w in ("default", "trap"):
        return w
    p = Path(w)
    return str(p if p.is_absolute() else (base / p))


def _value(name: str, v: float) -> float | int | None:
    if name == "give_up_after":
        return None if v <= 0 else int(v)
    return float(v)


def _values(v: list[float] | _Range[float]) -> list[float]:
    return v if isinstance(v, list) else [v.min, v.max]  # a range is refused for grids by load_spec


def expand(spec: SweepSpec, base: Path) -> list[Episode]:
    """Every episode of the sweep, in a fixed order (``base`` resolves relative world files)."""
    worlds = [_world_key(w, base) for w in spec.worlds]
    plans = [None if p is None else tuple(p) for p in spec.plans]
    varied = spec.varied()
    names = sorted(varied)
    if spec.sample == "grid":
        grids = [[_value(n, v) for v in _values(varied[n])] for n in names]
        # One tuple per combination, shared by the episodes that use it: a million episodes stay small.
        combos = [tuple(zip(names, values, strict=True)) for values in itertools.product(*grids)]
        return [
            Episode(world, plan, params, seed, spec.start_jitter, spec.max_ticks)
            for world, plan, params, seed in itertools.product(worlds, plans, combos, spec.seeds)
        ]
    rng = random.Random(spec.sample_seed)  # noqa: S311 - simulation seeds, not secrets
    episodes: list[Episode] = []
    for _ in range(spec.samples):
        params_list: list[tuple[str, Any]] = []
        for n in names:
            vals = varied[n]
            v = rng.uniform(vals.min, vals.max) if isinstance(vals, _Range) else rng.choice(vals)
            params_list.append((n, _value(n, v)))
        episodes.append(
            Episode(
                rng.choice(worlds),
                rng.choice(plans),
                tuple(params_list),
                rng.choice(spec.seeds),
                spec.start_jitter,
                spec.max_ticks,
            )
        )
    return episodes
