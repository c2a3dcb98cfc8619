"""Sweep specifications: YAML validated by pydantic, expanded into episodes."""

from __future__ import annotations

import hashlib
import itertools
import json
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from situated.errors import SituatedError

__all__ = ["PARAMETERS", "Episode", "SweepSpec", "expand", "load_spec"]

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

Number = Annotated[float, Field(allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Range(_Strict):
    min: Number
    max: Number


class _Generated(_Strict):
    generate: Literal["random_world", "office_floor", "maze"]
    seed: int = 0
    size: Annotated[int, Field(ge=1, le=200)] = 5
    """Rooms or cells along each side (office floors and mazes)."""


class SweepSpec(_Strict):
    """A sweep file."""

    worlds: list[str | _Generated] = Field(default=["default"], min_length=1)
    plans: list[list[str] | None] = Field(default=[None], min_length=1)
    parameters: dict[
        Literal[
            "speed",
            "turn",
            "whisker_angle",
            "whisker_length",
            "straight_within",
            "arrive_within",
            "give_up_after",
        ],
        list[Number] | _Range,
    ] = {}
    seeds: list[int] = Field(default=[0], min_length=1)
    sample: Literal["grid", "random"] = "grid"
    samples: Annotated[int, Field(ge=1)] = 100
    sample_seed: int = 0
    start_jitter: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    max_ticks: Annotated[int, Field(ge=1)] = 5000
    output: str | None = None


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
    where = ".".join(str(part) for part in first["loc"]) or "(top level)"
    got = first.get("input")
    shown = "" if isinstance(got, dict | list) else f", got {got!r}"
    return f"{source}: {where}: {first['msg'].lower()}{shown}"


def load_spec(path: Path) -> SweepSpec:
    """Read and validate a sweep file; a bad one raises a one-line :class:`SituatedError`."""
    try:
        text = path.read_text("utf-8")
    except FileNotFoundError:
        raise SituatedError(f"{path}: no such sweep file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise SituatedError(f"{path}: cannot read: {err}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        raise SituatedError(
            f"{path}{line}: malformed YAML: {getattr(err, 'problem', None) or 'error'}"
        ) from None
    if not isinstance(data, dict):
        raise SituatedError(
            f"{path}: expected a mapping of keys (worlds, plans, parameters, ...) at the top level"
        )
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        raise SituatedError(_describe(err, str(path))) from None
    for name, values in spec.parameters.items():
        if isinstance(values, list) and not values:
            raise SituatedError(f"{path}: parameters.{name}: expected at least one value")
        if isinstance(values, _Range) and values.min > values.max:
            raise SituatedError(f"{path}: parameters.{name}: min is greater than max")
        if isinstance(values, _Range) and spec.sample == "grid":
            raise SituatedError(f"{path}: parameters.{name}: a range needs sample: random")
    return spec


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


def _values(v: list[float] | _Range) -> list[float]:
    return v if isinstance(v, list) else [v.min, v.max]  # a range is refused for grids by load_spec


def expand(spec: SweepSpec, base: Path) -> list[Episode]:
    """Every episode of the sweep, in a fixed order (``base`` resolves relative world files)."""
    worlds = [_world_key(w, base) for w in spec.worlds]
    plans = [None if p is None else tuple(p) for p in spec.plans]
    names = sorted(spec.parameters)
    episodes: list[Episode] = []
    if spec.sample == "grid":
        grids = [[_value(n, v) for v in _values(spec.parameters[n])] for n in names]
        for world, plan, values, seed in itertools.product(
            worlds, plans, itertools.product(*grids), spec.seeds
        ):
            params = tuple(zip(names, values, strict=True))
            episodes.append(Episode(world, plan, params, seed, spec.start_jitter, spec.max_ticks))
        return episodes
    rng = random.Random(spec.sample_seed)  # noqa: S311 - simulation seeds, not secrets
    for _ in range(spec.samples):
        params_list: list[tuple[str, Any]] = []
        for n in names:
            vals = spec.parameters[n]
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
