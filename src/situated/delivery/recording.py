"""Recordings: what a trace needs beside its rows to be replayed tick by tick.

A trace (``situated run --trace``) is one row per tick. Its *recording* says
how the run was made: the world file as it was read (its ``events:``
included), the start pose, the robot's and the controller's numbers, the
plan, the controller (Python or rules, with any rule files' text, and every
program that replaced a layer during the run with its tick), the layers'
periods, and the edits made from the viewer, each at its tick. The
engines are deterministic, so that is all a replay needs: it simulates the
run again and shows the world, the pose, the percepts, the commands and the
belief states at any tick, and checks each tick's pose against the row
recorded for it.

Where the recording goes, so that ``pandas.read_parquet`` and ``pandas.read_csv``
still read the trace as before:

* Parquet: the file's schema metadata, under the key :data:`METADATA_KEY`;
* CSV: a sidecar file beside it, ``RUN.csv.recording.json``, written after
  the trace (each whole or absent) and holding the trace's row count and
  SHA-256, so a sidecar left from another run is recognised.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import hashlib
import itertools
import json
import math
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from situated._files import atomic_write, read_input
from situated._yaml import load_yaml
from situated.body import VirtualBody
from situated.errors import SituatedError
from situated.world import Pose

from . import BodyConfig, MiddleConfig, delivery_robot
from .bundle import (
    LAYERS,
    MAX_PROGRAM_BYTES,
    Bundle,
    ProgramVersion,
    dump_yaml,
    world_data,
)
from .scenario import MAX_WORLD_FILE_BYTES, SHIPPED_WORLDS, Scenario, parse_scenario
from .top import PlanReport

__all__ = [
    "MAX_EDITS",
    "MAX_REPLAY_TICKS",
    "METADATA_KEY",
    "RecordedRows",
    "Recording",
    "RulesFile",
    "WorldSource",
    "bundle_world_source",
    "check_rows",
    "read_recording",
    "record_trace",
    "robot_builder",
    "sidecar_of",
    "world_source",
]

#: The Parquet schema metadata key the recording is stored under (JSON).
METADATA_KEY: Final = b"situated.recording"
#: The recording's format; a later situated reads older versions, and refuses newer ones by name.
#: Version 2 added ``programs``.
VERSION: Final = 2
#: The most ticks a replay simulates (a few minutes of CPU); a recording claiming more is refused.
MAX_REPLAY_TICKS: Final = 2_000_000
#: The most viewer edits one recording holds.
MAX_EDITS: Final = 10_000
#: The largest recording read: a world file at its largest, rule files and the edits.
MAX_RECORDING_BYTES: Final = 4 * MAX_WORLD_FILE_BYTES
#: The rule files a recording may hold, per layer.
MAX_RULES_FILES: Final = 64
SIDECAR_SUFFIX: Final = ".recording.json"
_FORMAT: Final = "situated.recording"
_HINT: Final = "record it again with 'situated run WORLD --trace RUN.parquet'"


@dataclass(frozen=True, slots=True)
class WorldSource:
    """The world a run was made in: a world file's text, and how it is named."""

    source: str
    """How the world is named in messages: a path, ``default (shipped)``, a sweep's generated world."""
    text: str

    def scenario(self) -> Scenario:
        """The scenario, as the run loaded it."""
        return parse_scenario(load_yaml(self.text, self.source), self.source)


def world_source(name_or_path: str | Path) -> WorldSource:
    """The text of the world ``load_scenario(name_or_path)`` loads, for a recording."""
    if isinstance(name_or_path, str) and name_or_path in SHIPPED_WORLDS:
        text = resources.files("situated.delivery.worlds").joinpath(f"{name_or_path}.yaml").read_text("utf-8")
        return WorldSource(f"{name_or_path} (shipped)", text)
    path = Path(name_or_path)
    return WorldSource(str(path), read_input(path, what="world file", limit=MAX_WORLD_FILE_BYTES))


def bundle_world_source(bundle: Bundle, name: str | Path) -> WorldSource:
    """The world of a scenario folder or zip (``name``) as a world file's text, its events included."""
    sc = bundle.scenario
    data, _ = world_data(sc, sc.world, sc.plan)
    return WorldSource(f"{name}: world.yaml", dump_yaml(data))


@dataclass(frozen=True, slots=True)
class RulesFile:
    """One rule file of a layer's program: its name and its text."""

    name: str
    text: str


@dataclass(frozen=True, slots=True)
class Recording:
    """How a run was made (see the module's docstring)."""

    world: WorldSource
    plan: tuple[str, ...] | None
    """``None``: the top layer's rule files assign the plan themselves."""
    controller: Literal["python", "rules"] = "python"
    body: BodyConfig = dataclasses.field(default_factory=BodyConfig)
    middle: MiddleConfig = dataclasses.field(default_factory=MiddleConfig)
    middle_period: int = 1
    """Base ticks per middle-layer tick."""
    top_period: int = 1
    """Base ticks per top-layer tick."""
    start: Pose | None = None
    """The start pose, when not the world file's (a sweep's jittered start)."""
    middle_rules: tuple[RulesFile, ...] = ()
    top_rules: tuple[RulesFile, ...] = ()
    edits: tuple[tuple[int, dict[str, Any]], ...] = ()
    """The viewer's edits, in order: the tick after which each was made, and its message."""
    programs: tuple[ProgramVersion, ...] = ()
    """The rule layers' programs by the tick each took over (a viewer's session, a scenario's run);
    when given, they are the rule layers' programs instead of ``middle_rules`` and ``top_rules``."""
    ticks: int = 0
    """The ticks the run lasted; the trace has a row for each of ``first_tick..ticks``."""
    first_tick: int = 1

    def scenario(self) -> Scenario:
        """The scenario the run was made in: its world (at the recorded start) and the robot's numbers."""
        sc = self.world.scenario()
        if self.start is not None:
            sc.world.start = self.start
        plan = sc.plan if self.plan is None else self.plan
        return dataclasses.replace(sc, plan=plan, body=self.body, middle=self.middle)

    def to_json(self) -> str:
        """The recording as JSON (what :func:`read_recording` reads)."""
        start = None if self.start is None else dataclasses.asdict(self.start)
        return json.dumps(
            {
                "format": _FORMAT,
                "version": VERSION,
                "world": {"source": self.world.source, "text": self.world.text},
                "plan": None if self.plan is None else list(self.plan),
                "controller": self.controller,
                "robot": dataclasses.asdict(self.body),
                "numbers": dataclasses.asdict(self.middle),
                "middle_period": self.middle_period,
                "top_period": self.top_period,
                "start": start,
                "middle_rules": [dataclasses.asdict(f) for f in self.middle_rules],
                "top_rules": [dataclasses.asdict(f) for f in self.top_rules],
                "edits": [{"tick": t, "message": m} for t, m in self.edits],
                "programs": [dataclasses.asdict(v) for v in self.programs],
                "ticks": self.ticks,
                "first_tick": self.first_tick,
            },
            allow_nan=False,
            separators=(",", ":"),
        )


def robot_builder(rec: Recording) -> Callable[..., VirtualBody[PlanReport, None]]:
    """Builds the recorded robot, called as ``build(world, plan, body=..., middle=..., script=...)``.

    A recording with ``programs`` (a viewer's) is built by the viewer's own rule layers instead.
    """
    if rec.controller == "python":
        return functools.partial(delivery_robot, middle_period=rec.middle_period, top_period=rec.top_period)
    from .rules import load_rules, rule_robot

    middle = _load_rules(load_rules, rec.middle_rules) if rec.middle_rules else None
    top = _load_rules(load_rules, rec.top_rules) if rec.top_rules else None

    def build(world: Any, plan: Sequence[str], **kwargs: Any) -> VirtualBody[PlanReport, None]:
        own = None if rec.plan is None and top is not None else plan
        return rule_robot(
            world,
            own,
            middle_program=middle,
            top_program=top,
            middle_period=rec.middle_period,
            top_period=rec.top_period,
            **kwargs,
        )

    return build


def _load_rules(load: Callable[[list[Path]], Any], files: tuple[RulesFile, ...]) -> Any:
    """A program from rule files' texts: written to a folder of their own, as the run read them."""
    with tempfile.TemporaryDirectory(prefix="situated-replay-") as folder:
        paths = []
        for i, f in enumerate(files):
            path = Path(folder) / f"{i:02d}-{Path(f.name).name or 'rules.pl'}"
            path.write_text(f.text, encoding="utf-8")
            paths.append(path)
        return load(paths)


# -- writing -------------------------------------------------------------------------------------------


def sidecar_of(trace: Path) -> Path:
    """Where a CSV trace's recording is kept: ``RUN.csv.recording.json`` beside it."""
    return trace.with_name(trace.name + SIDECAR_SUFFIX)


def _digest(path: Path) -> tuple[int, str]:
    """A CSV file's data rows (lines less the header) and its SHA-256, read a block at a time."""
    sha = hashlib.sha256()
    lines = 0
    with path.open("rb") as fh:
        for block in iter(functools.partial(fh.read, 1 << 20), b""):
            sha.update(block)
            lines += block.count(b"\n")
    return max(0, lines - 1), sha.hexdigest()


def write_sidecar(trace: Path, rec: Recording) -> None:
    """Write a CSV trace's recording beside it (whole or absent), with the trace's rows and digest."""
    rows, sha = _digest(trace)
    data = json.loads(rec.to_json())
    data["trace"] = {"name": trace.name, "rows": rows, "sha256": sha}
    text = json.dumps(data, separators=(",", ":"))
    atomic_write(sidecar_of(trace), lambda tmp: tmp.write_text(text, encoding="utf-8"))


def record_trace(path: Path, rec: Recording, run: Callable[[Any], Any]) -> Any:
    """Like :func:`situated.tables.record_table`, with the recording in the file (Parquet) or beside it (CSV).

    ``rec.ticks`` is filled in from the runner ``run`` returns first in its result (``(runner, ...)``).
    """
    from situated.tables import record_table

    holder: dict[str, Recording] = {}

    def finished(result: Any) -> Recording:
        runner = result[0] if isinstance(result, tuple) else result
        return dataclasses.replace(rec, ticks=int(runner.tick))

    if path.suffix == ".parquet":

        def with_metadata(writer: Any) -> Any:
            writer.metadata = lambda: {METADATA_KEY: holder.get("rec", rec).to_json().encode("utf-8")}
            result = run(writer)
            holder["rec"] = finished(result)
            return result

        return record_table(path, with_metadata)
    result = record_table(path, run)
    write_sidecar(path, finished(result))
    return result


# -- reading -------------------------------------------------------------------------------------------


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


Ticks = Annotated[int, Field(ge=0, le=MAX_REPLAY_TICKS, strict=True)]
Period = Annotated[int, Field(ge=1, le=MAX_REPLAY_TICKS, strict=True)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


class _World(_Strict):
    source: Annotated[str, Field(max_length=4096)]
    text: Annotated[str, Field(max_length=MAX_WORLD_FILE_BYTES)]


class _Pose(_Strict):
    x: Finite
    y: Finite
    heading: Finite


class _Rules(_Strict):
    name: Annotated[str, Field(max_length=4096)]
    text: Annotated[str, Field(max_length=MAX_WORLD_FILE_BYTES)]


class _Robot(_Strict):
    speed: Finite
    turn: Finite
    whisker_angle: Finite
    whisker_length: Finite


class _Numbers(_Strict):
    straight_within: Finite
    arrive_within: Finite
    give_up_after: Annotated[int, Field(ge=1, strict=True)] | None


class _Edit(_Strict):
    tick: Ticks
    message: dict[str, Any]


class _Program(_Strict):
    layer: Literal["middle", "top"]
    from_tick: Annotated[int, Field(ge=1, le=MAX_REPLAY_TICKS + 1, strict=True)]
    text: Annotated[str, Field(max_length=MAX_PROGRAM_BYTES)]


class _Header(_Strict):
    format: Literal["situated.recording"]
    version: Annotated[int, Field(ge=1, strict=True)]
    world: _World
    plan: Annotated[list[Annotated[str, Field(min_length=1)]], Field(max_length=1_000_000)] | None
    controller: Literal["python", "rules"]
    robot: _Robot
    numbers: _Numbers
    middle_period: Period
    top_period: Period
    start: _Pose | None = None
    middle_rules: Annotated[list[_Rules], Field(max_length=MAX_RULES_FILES)] = []
    top_rules: Annotated[list[_Rules], Field(max_length=MAX_RULES_FILES)] = []
    edits: Annotated[list[_Edit], Field(max_length=MAX_EDITS)] = []
    programs: Annotated[list[_Program], Field(max_length=2 * MAX_RULES_FILES)] = []
    ticks: Ticks
    first_tick: Annotated[int, Field(ge=1, le=MAX_REPLAY_TICKS + 1, strict=True)] = 1
    trace: dict[str, Any] | None = None


def _describe(err: ValidationError) -> str:
    first = err.errors(include_url=False)[0]
    where = ".".join(str(p) for p in first["loc"]) or "(top level)"
    return f"{where}: {first['msg'][:1].lower()}{first['msg'][1:]}"


def _recording_of(header: _Header, where: str) -> Recording:
    if header.version > VERSION:
        raise SituatedError(
            f"{where}: a recording of version {header.version}, newer than this situated reads ({VERSION});"
            " upgrade situated"
        )
    w = header.world
    try:
        r, n = header.robot, header.numbers
        body = BodyConfig(r.speed, r.turn, r.whisker_angle, r.whisker_length)
        middle = MiddleConfig(n.straight_within, n.arrive_within, n.give_up_after)
        start = None if header.start is None else Pose(header.start.x, header.start.y, header.start.heading)
    except (TypeError, ValueError, SituatedError) as err:
        raise SituatedError(f"{where}: robot or numbers: {err}") from None
    if header.top_period % header.middle_period:
        raise SituatedError(f"{where}: top_period: {header.top_period} is not a multiple of middle_period")
    if header.first_tick > header.ticks + 1:
        raise SituatedError(
            f"{where}: first_tick: {header.first_tick} is after the last tick, {header.ticks}"
        )
    programs = tuple(ProgramVersion(p.layer, p.from_tick, p.text) for p in header.programs)
    _check_programs(programs, header.controller, where)
    return Recording(
        WorldSource(w.source, w.text),
        None if header.plan is None else tuple(header.plan),
        header.controller,
        body,
        middle,
        header.middle_period,
        header.top_period,
        start,
        tuple(RulesFile(f.name, f.text) for f in header.middle_rules),
        tuple(RulesFile(f.name, f.text) for f in header.top_rules),
        tuple((e.tick, e.message) for e in header.edits),
        programs,
        header.ticks,
        header.first_tick,
    )


def _check_programs(programs: tuple[ProgramVersion, ...], controller: str, where: str) -> None:
    """Programs are for the rules controller: each layer's first from tick 1, the ticks increasing."""
    if not programs:
        return
    if controller != "rules":
        raise SituatedError(f"{where}: recording: programs: they are for controller 'rules'")
    for layer in LAYERS:
        ticks = [p.from_tick for p in programs if p.layer == layer]
        if ticks[:1] != [1] or ticks != sorted(set(ticks)):
            raise SituatedError(
                f"{where}: recording: programs: the {layer} layer's must start at tick 1 and increase"
            )


def _parse_header(raw: bytes | str, where: str) -> _Header:
    try:
        data = json.loads(raw)
    except (ValueError, RecursionError):
        raise SituatedError(f"{where}: the recording is not valid JSON; {_HINT}") from None
    if not isinstance(data, dict):
        raise SituatedError(f"{where}: the recording is not a JSON object; {_HINT}")
    try:
        return _Header.model_validate(data)
    except ValidationError as err:
        raise SituatedError(f"{where}: recording: {_describe(err)}") from None


def _parquet_footer_length(path: Path) -> int:
    """The length of a Parquet file's footer, read from its last 8 bytes, before pyarrow reads the footer."""
    with path.open("rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        if size < 12:
            raise SituatedError(f"{path}: not a Parquet file (only {size} bytes); {_HINT}")
        fh.seek(size - 8)
        tail = fh.read(8)
    if tail[4:] != b"PAR1":
        raise SituatedError(f"{path}: not a Parquet file, or cut short (no footer); {_HINT}")
    length = int.from_bytes(tail[:4], "little")
    if length > min(size - 12, MAX_RECORDING_BYTES + (1 << 20)):
        raise SituatedError(
            f"{path}: a Parquet footer of {length:,} bytes is more than the file holds or replay reads"
        )
    return length


def read_recording(path: Path) -> Recording:
    """The recording of the trace at ``path`` (Parquet, or CSV with its sidecar); one-line errors.

    Checks the recording against the file: its row count must be the run's ticks.
    """
    if not path.is_file():
        raise SituatedError(f"{path}: no such trace file")
    if path.suffix == ".parquet":
        return _read_parquet(path)
    if path.suffix != ".csv":
        raise SituatedError(f"{path}: expected a trace ending in .parquet or .csv")
    return _read_csv(path)


def _read_parquet(path: Path) -> Recording:
    _parquet_footer_length(path)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise SituatedError(
            f"{path}: reading Parquet needs pyarrow: pip install 'situated[parquet]'"
        ) from None
    try:
        meta = pq.read_metadata(path)
    except (pa.ArrowException, OSError) as err:
        raise SituatedError(f"{path}: not a readable Parquet file ({_one_line(err)}); {_HINT}") from None
    raw = (meta.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise SituatedError(
            f"{path}: no recording in the file (a trace written before situated recorded its runs); {_HINT}"
        )
    rec = _recording_of(_parse_header(raw, str(path)), str(path))
    _check_rows(path, rec, meta.num_rows)
    return rec


def _read_csv(path: Path) -> Recording:
    side = sidecar_of(path)
    if not side.is_file():
        raise SituatedError(
            f"{path}: no recording beside it ({side.name} is missing: a trace written before situated"
            f" recorded its runs, or copied without it); {_HINT}"
        )
    raw = read_input(side, what="recording", limit=MAX_RECORDING_BYTES)
    header = _parse_header(raw, str(side))
    rec = _recording_of(header, str(side))
    info = header.trace or {}
    rows, sha = _digest(path)
    if info.get("sha256") != sha:
        raise SituatedError(
            f"{side}: the recording is of another trace (the trace's SHA-256 differs: it was written"
            f" again, or edited, after the recording); {_HINT}"
        )
    _check_rows(path, rec, rows)
    return rec


def _check_rows(path: Path, rec: Recording, rows: int) -> None:
    expected = rec.ticks - rec.first_tick + 1
    if rows != expected:
        raise SituatedError(
            f"{path}: {rows:,} rows, but the recording is of ticks {rec.first_tick} to {rec.ticks}"
            f" ({expected:,} rows); {_HINT}"
        )


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())[:200]


# -- checking a replay against the trace --------------------------------------------------------------

#: Rows read from a trace at a time: what a replay holds of the file, however long the run.
_BLOCK_ROWS: Final = 1 << 14
#: The longest value shown in an error about a cell.
_SHOWN: Final = 60


class RecordedRows:
    """A trace's rows, read a block at a time (bounded memory), handed out as columns of the next rows.

    A Parquet trace's cells are its values; a CSV trace's are the text of
    each cell, as :mod:`csv` reads it back. The trace must have a ``tick``
    column and the body's ``x`` and ``y`` (``level`` names the body).
    """

    def __init__(self, path: Path, level: str = "body") -> None:
        """Open the trace at ``path`` and read its column names."""
        self.path = path
        self.csv = path.suffix != ".parquet"
        self._rows = 0
        self._buffer: dict[str, list[Any]] = {}
        self._blocks = self._csv_blocks() if self.csv else self._parquet_blocks()
        self.names: list[str] = next(self._blocks)
        for name in ("tick", f"{level}.percept.x", f"{level}.percept.y"):
            if name not in self.names:
                raise SituatedError(f"{path}: no column {name!r}; expected a trace of 'situated run --trace'")
        self._buffer = {name: [] for name in self.names}

    def take(self, rows: int) -> dict[str, list[Any]]:
        """The next ``rows`` rows (fewer at the end of the file), a list of cells per column."""
        buffer = self._buffer
        while len(buffer["tick"]) < rows:
            block = next(self._blocks, None)
            if block is None:
                break
            for name, cells in zip(self.names, block, strict=True):
                buffer[name].extend(cells)
        out = {name: cells[:rows] for name, cells in buffer.items()}
        for cells in buffer.values():
            del cells[:rows]
        self._rows += len(out["tick"])
        return out

    @property
    def rows(self) -> int:
        """How many rows have been taken so far."""
        return self._rows

    def _parquet_blocks(self) -> Iterator[Any]:
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            source = pq.ParquetFile(self.path)
            yield list(source.schema_arrow.names)
            for batch in source.iter_batches(batch_size=_BLOCK_ROWS):
                yield [column.to_pylist() for column in batch.columns]
        except (pa.ArrowException, OSError) as err:
            raise SituatedError(f"{self.path}: cannot read the trace ({_one_line(err)}); {_HINT}") from None

    def _csv_blocks(self) -> Iterator[Any]:
        # Fields are bounded by csv's field size limit; a longer one, or a NUL, is csv.Error.
        with self.path.open(newline="", encoding="utf-8", errors="replace") as fh:
            reader = csv.reader(fh)
            try:
                header = next(reader, [])
                yield header
                width = len(header)
                while True:
                    block = []
                    for row in itertools.islice(reader, _BLOCK_ROWS):
                        if len(row) != width:
                            raise SituatedError(
                                f"{self.path}:{reader.line_num}: {len(row)} cells, the header {width}"
                            )
                        block.append(row)
                    if not block:
                        return
                    yield list(zip(*block, strict=True))
            except csv.Error as err:
                raise SituatedError(f"{self.path}:{reader.line_num}: not a trace's CSV ({err})") from None


def _same(recorded: object, replayed: object) -> bool:
    """Equal, exactly (a float only as itself); a NaN recorded where the replay has NaN too."""
    if recorded == replayed:
        return True
    if isinstance(recorded, float) and isinstance(replayed, float):
        return math.isnan(recorded) and math.isnan(replayed)
    return False


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= _SHOWN else text[: _SHOWN - 1] + "…"


def check_rows(recorded: RecordedRows, replayed: dict[str, list[Any]], ticks: range) -> int:
    """Check the trace's next rows against ``replayed``, the replay's table of ``ticks``; return the rows.

    Every column the trace has is checked, cell by cell, exactly (a column
    the replay does not make must be empty); a column the trace lacks (a
    trace written before situated recorded belief states) is not. The first
    cell that differs, or a row out of order, is a one-line error naming its
    tick and column.
    """
    from situated.tables import csv_texts

    path = recorded.path
    rows = recorded.take(len(ticks))
    got = rows["tick"]
    expected = list(map(str, ticks)) if recorded.csv else list(ticks)
    if got != expected:
        i = next((i for i, (a, b) in enumerate(zip(got, expected, strict=False)) if a != b), len(got))
        row = recorded.rows - len(got) + i + 1
        if i == len(got):
            raise SituatedError(f"{path}: the trace ends at row {row - 1}, before tick {ticks[i]}; {_HINT}")
        raise SituatedError(f"{path}: row {row}: tick {got[i]}, expected {expected[i]}")
    empty: list[Any] = [None] * len(ticks)
    for name in recorded.names[1:]:
        mine = replayed.get(name, empty)
        if recorded.csv:
            mine = csv_texts(mine)
        theirs = rows[name]
        if theirs == mine:
            continue
        for tick, a, b in zip(ticks, theirs, mine, strict=True):
            if not _same(a, b):
                raise SituatedError(
                    f"{path}: tick {tick}: {name} is {_shown(a)} in the trace, {_shown(b)} in its replay;"
                    " the trace was edited, or written by another version of situated"
                )
    return len(ticks)
