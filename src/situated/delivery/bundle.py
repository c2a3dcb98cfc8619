"""Scenario bundles: a world (with its events), a plan and the rule programs, in one folder or one zip.

A bundle is what the viewer's "Export scenario" writes, and what ``situated
run`` and ``situated serve`` open where they take a world file. It holds::

    scenario.yaml     # what the bundle holds: the files below, the plan, the controller
    world.yaml        # a world file, its events: included
    middle.pl         # the middle layer's program from tick 1 (rules controller only)
    top.pl            # the top layer's program (without the plan: scenario.yaml has it)
    middle-212.pl     # a program that replaced the middle layer at tick 212, if one did

``scenario.yaml`` lists each layer's programs with the tick each took over,
so a run in which programs were replaced live is run again tick for tick: a
program replaced at tick ``t`` is swapped in just before tick ``t``, keeping
the layer's fluent history (see :func:`replace_program`). It also lists the
plan's changes (``plan_changes``: the plan editor's edits, each as the plan
it left and the tick before which it was made), and the world file's
``events:`` hold the world's edits made by hand while the robot ran.

Bundles are read within bounds: at most :data:`MAX_MEMBERS` files, each at
most :data:`MAX_MEMBER_BYTES` (a world file at most
:data:`~situated.delivery.scenario.MAX_WORLD_FILE_BYTES`), together at most
:data:`MAX_BUNDLE_BYTES`. A zip's members are read into memory, never
extracted; a member with an absolute path or ``..`` in it, a link, or sizes
past the bounds (a zip bomb) is refused in one line.
"""

from __future__ import annotations

import dataclasses
import io
import re
import shutil
import tempfile
import zipfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Annotated, Any, Final, Literal, cast

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from situated._files import atomic_write, read_input
from situated._yaml import load_yaml
from situated.errors import SituatedError
from situated.world import MAX_LOCATIONS, World
from situated.world_script import (
    AddLocation,
    AddObstacle,
    AddWall,
    FollowPath,
    MoveLocation,
    MoveWall,
    RemoveLocation,
    RemoveObstacle,
    RemoveWall,
    ScriptEvent,
    WorldEdit,
    WorldScript,
)

from .body import BodyConfig
from .middle import MiddleConfig
from .scenario import MAX_WORLD_FILE_BYTES, Scenario, load_scenario, parse_scenario

if TYPE_CHECKING:
    from situated.rules import Program
    from situated.runner import Runner, RunResult

    from .plan import PlanLayer
    from .rules import MiddleRules, TopRules
    from .top import PlanReport

__all__ = [
    "LAYERS",
    "MAX_BUNDLE_BYTES",
    "MAX_MEMBERS",
    "MAX_MEMBER_BYTES",
    "MAX_PROGRAM_BYTES",
    "Bundle",
    "PlanChange",
    "ProgramVersion",
    "dump_yaml",
    "is_bundle",
    "open_bundle",
    "open_world",
    "parse_rules",
    "replace_program",
    "rule_layers",
    "rule_robot_of",
    "run_scheduled",
    "shipped_text",
    "split_programs",
    "swap_in",
    "world_data",
    "world_file_data",
    "write_bundle",
]

LayerName = Literal["middle", "top"]
#: The rule layers a bundle may hold programs for, bottom first.
LAYERS: Final[tuple[LayerName, ...]] = ("middle", "top")
_LAYER_NAMES: Final[tuple[LayerName, ...]] = LAYERS
#: The longest rule program read from a bundle or sent from a page, in bytes of UTF-8.
MAX_PROGRAM_BYTES: Final = 128 * 1024
#: The most files a bundle may hold.
MAX_MEMBERS: Final = 64
#: The largest file of a bundle other than its world file.
MAX_MEMBER_BYTES: Final = MAX_PROGRAM_BYTES
#: The most bytes a bundle's files may hold together, uncompressed.
MAX_BUNDLE_BYTES: Final = MAX_WORLD_FILE_BYTES + 8 * 1024 * 1024
#: The most plan changes a bundle may list.
MAX_PLAN_CHANGES: Final = 10_000
#: The name of a bundle's manifest.
MANIFEST: Final = "scenario.yaml"

_FILE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


@dataclass(frozen=True, slots=True)
class ProgramVersion:
    """A layer's program ``text``, run from tick ``from_tick`` on (1: from the start)."""

    layer: LayerName
    from_tick: int
    text: str


@dataclass(frozen=True, slots=True)
class PlanChange:
    """The plan made ``plan`` just before tick ``from_tick`` (the first name the current goal)."""

    from_tick: int
    plan: tuple[str, ...]

    def as_edit(self) -> tuple[int, dict[str, Any]]:
        """The change as a viewer's logged edit: the tick after which it is made, and its message."""
        return self.from_tick - 1, {"type": "plan_set", "names": list(self.plan)}


@dataclass(frozen=True, slots=True)
class Bundle:
    """An opened scenario: the world and plan, and, for the rules controller, each layer's programs."""

    scenario: Scenario
    versions: tuple[ProgramVersion, ...] = ()
    """Every program of the rule layers, by layer and tick; empty for the Python controller."""
    plan_changes: tuple[PlanChange, ...] = ()
    """The plan's changes during the run, in tick order."""

    @property
    def rules(self) -> bool:
        """Whether the bundle runs the rules controller."""
        return bool(self.versions)

    def first(self, layer: str) -> str:
        """The text ``layer`` starts with."""
        return next(v.text for v in self.versions if v.layer == layer and v.from_tick == 1)

    def robot(self, plan: Sequence[str] | None, *, middle_period: int = 1, top_period: int = 1) -> TopRules:
        """The rules robot with the programs the bundle starts with (``plan``: the bundle's by default)."""
        sc = self.scenario
        return rule_robot_of(
            sc.world,
            sc.plan if plan is None else plan,
            parse_rules(self.first("middle"), f"{sc.source}: middle.pl"),
            parse_rules(self.first("top"), f"{sc.source}: top.pl"),
            body=sc.body,
            middle=sc.middle,
            script=sc.script,
            middle_period=middle_period,
            top_period=top_period,
        )

    def programs(self) -> tuple[str, str, tuple[ProgramVersion, ...]]:
        """The middle and top programs the run starts with, and those swapped in later (tick order)."""
        return split_programs(self.versions)

    def later(self) -> tuple[ProgramVersion, ...]:
        """The programs swapped in during the run, in tick order."""
        return split_programs(self.versions)[2]


def split_programs(versions: Sequence[ProgramVersion]) -> tuple[str, str, tuple[ProgramVersion, ...]]:
    """The middle and top programs of tick 1, and the programs swapped in later (tick order)."""
    first = {v.layer: v.text for v in versions if v.from_tick == 1}
    later = tuple(sorted((v for v in versions if v.from_tick > 1), key=lambda v: v.from_tick))
    return first.get("middle", ""), first.get("top", ""), later


# -- the shipped programs as one text per layer ------------------------------------------------


def shipped_text(layer: str) -> str:
    """The shipped program of ``layer`` as one text: its files one after another."""
    from .rules import MIDDLE_PROGRAMS, TOP_PROGRAMS

    names = MIDDLE_PROGRAMS if layer == "middle" else TOP_PROGRAMS
    folder = resources.files("situated.delivery.programs")
    return "\n".join(folder.joinpath(name).read_text("utf-8").rstrip("\n") + "\n" for name in names)


def parse_rules(text: str, source: str) -> Program:
    """A program from ``text`` (at most :data:`MAX_PROGRAM_BYTES`); a syntax error is a one-line error."""
    from situated.rules import parse_program

    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_PROGRAM_BYTES:
        raise SituatedError(
            f"{source}: {size:,} bytes; a rule program may have at most {MAX_PROGRAM_BYTES:,}"
        )
    return parse_program(text, source)


# -- building and changing the rule layers ---------------------------------------------------------


def rule_robot_of(  # noqa: PLR0913 - the world, its plan, the two programs and the robot's numbers
    world: World,
    plan: Sequence[str],
    middle_program: Program,
    top_program: Program,
    *,
    body: BodyConfig,
    middle: MiddleConfig,
    script: WorldScript | None = None,
    middle_period: int = 1,
    top_period: int = 1,
) -> TopRules:
    """The rules robot in ``world``; a top program that assigns ``to_do`` itself keeps its own plan.

    Otherwise ``plan`` becomes the top layer's start-up, as with ``situated run --top-rules``.
    """
    from .rules import rule_robot, startup_plan

    own = startup_plan(top_program)
    if own is not None:
        world.check_plan(own)
    return rule_robot(
        world,
        None if own is not None else plan,
        middle_program=middle_program,
        top_program=top_program,
        body=body,
        middle=middle,
        middle_period=middle_period,
        top_period=top_period,
        script=script or None,
    )


def replace_program(layer: MiddleRules | TopRules, program: Program, world: World) -> None:
    """Run ``program`` in ``layer`` from its next tick on, keeping the layer's fluent history.

    The new program's layer is built as the old one was (the same externals,
    the same period), so it is checked as it would be at start-up: a
    :class:`SituatedError` leaves ``layer`` as it was. Its fluents start with
    the old program's history, as was/4 and val/3 read it; the new program's
    own time-0 assignments are not made, since time 0 is past. A layer that
    has not run a tick yet starts afresh from the new program instead.
    """
    from situated.rules import Engine

    from .rules import MiddleRules, TopRules

    new: MiddleRules | TopRules
    if isinstance(layer, MiddleRules):
        new = MiddleRules(layer.below, program, layer.config, period=layer.period)
    else:
        new = TopRules(layer.below, world, None, program, period=layer.period)
    belief = layer.state
    old = belief.engine
    engine = Engine(new.compiled)  # a rule error at time 0 is a SituatedError, the layer left as it was
    io = new.make_io(engine)
    if old.tick > 0:
        # Time 0 is past: the store is the old one's, whose histories the engine's code reads.
        engine.adopt_history(old)
    layer.compiled, layer.program = new.compiled, new.compiled.program
    belief.engine, belief.io = engine, io


def rule_layers(top: object) -> dict[str, MiddleRules | TopRules]:
    """A rules robot's layers by name: its top layer (``top``) and the middle layer below it."""
    rules_top = cast("TopRules", top)
    return {"top": rules_top, "middle": cast("MiddleRules", rules_top.below)}


def swap_in(layers: Mapping[str, MiddleRules | TopRules], version: ProgramVersion, world: World) -> None:
    """Run ``version``'s program in its layer from the next tick on (see :func:`replace_program`)."""
    program = parse_rules(version.text, f"{version.layer} from tick {version.from_tick}")
    replace_program(layers[version.layer], program, world)


def run_scheduled(  # noqa: PLR0913 - runner.run's arguments, and what to change on the way
    runner: Runner[PlanReport],
    top: PlanLayer,
    steps: int,
    until: Callable[[PlanReport], bool],
    world: World,
    *,
    versions: Sequence[ProgramVersion] = (),
    plan_changes: Sequence[PlanChange] = (),
) -> RunResult[PlanReport]:
    """``runner.run(steps, until)``, making each plan change and then each program swap just before its tick.

    That is the order a viewer's session makes them in at one tick. ``versions`` are for a rules
    robot (``top`` a :class:`~situated.delivery.rules.TopRules`), in tick order, as are ``plan_changes``.
    """
    from situated.runner import RunResult, StopReason

    changes: list[tuple[int, int, PlanChange | ProgramVersion]] = [(c.from_tick, 0, c) for c in plan_changes]
    changes += [(v.from_tick, 1, v) for v in versions]
    changes.sort(key=lambda c: (c[0], c[1]))
    done = 0
    result = None
    for k, (from_tick, _, change) in enumerate(changes):
        ahead = min(steps - done, from_tick - 1 - runner.tick)
        if ahead > 0:
            result = runner.run(ahead, until)
            done += result.ticks
            # A finished plan given more to do right after (a viewer's plan editor did) runs on.
            goes_on = isinstance(change, PlanChange) and from_tick == runner.tick + 1
            if result.reason is StopReason.UNTIL and not (goes_on and not _crashed(result.report)):
                return RunResult(done, runner.tick, result.reason, result.report)
        if done >= steps:
            break
        if isinstance(change, PlanChange):
            try:
                top.set_plan(world.check_plan(change.plan))
            except SituatedError as err:
                raise SituatedError(f"plan_changes.{k}, from tick {from_tick}: {err}") from None
            continue
        swap_in(rule_layers(top), change, world)
    if done < steps or result is None:
        result = runner.run(steps - done, until)
        done += result.ticks
    return RunResult(done, runner.tick, result.reason, result.report)


def _crashed(report: PlanReport | None) -> bool:
    return report is not None and report.crashed


# -- writing ---------------------------------------------------------------------------------------


def _xy(p: Any) -> list[float]:
    return [p.x, p.y]


def _edit_data(edit: WorldEdit) -> tuple[str, dict[str, Any]]:  # noqa: PLR0911 - one return per edit
    if isinstance(edit, AddWall):
        return "add_wall", {"id": edit.id, "wall": [_xy(edit.start), _xy(edit.end)]}
    if isinstance(edit, MoveWall):
        return "move_wall", {"id": edit.id, "to": [_xy(edit.start), _xy(edit.end)]}
    if isinstance(edit, RemoveWall):
        return "remove_wall", {"id": edit.id}
    if isinstance(edit, AddObstacle):
        return "add_obstacle", {"name": edit.name, "corners": [_xy(c) for c in edit.corners]}
    if isinstance(edit, RemoveObstacle):
        return "remove_obstacle", {"name": edit.name}
    if isinstance(edit, AddLocation):
        return "add_location", {"name": edit.name, "position": _xy(edit.position)}
    if isinstance(edit, MoveLocation):
        return "move_location", {"name": edit.name, "to": _xy(edit.position)}
    if isinstance(edit, RemoveLocation):
        return "remove_location", {"name": edit.name}
    f: FollowPath = edit
    return "follow", {
        "name": f.name,
        "path": [_xy(p) for p in f.path],
        "speed": f.speed,
        "back_and_forth": f.back_and_forth,
    }


def _event_data(event: ScriptEvent) -> dict[str, Any]:
    key, edit = _edit_data(event.edit)
    if event.every is None:
        return {"at": event.first, key: edit}
    out: dict[str, Any] = {"every": event.every, "from": event.first}
    if event.until is not None:
        out["until"] = event.until
    out[key] = edit
    return out


def _obstacles(walls: Mapping[str, Any]) -> tuple[list[tuple[str, Any]], list[tuple[str, list[Any]]]]:
    """The walls split into plain walls and obstacles (edges ``NAME.0``, ``NAME.1``, ... round a polygon)."""
    groups: dict[str, list[tuple[int, Any]]] = {}
    for wall_id, seg in walls.items():
        name, dot, index = wall_id.rpartition(".")
        if dot and index.isdigit():
            groups.setdefault(name, []).append((int(index), seg))
    obstacles: dict[str, list[Any]] = {}
    for name, edges in groups.items():
        segs = [seg for _, seg in sorted(edges, key=lambda e: e[0])]
        if [i for i, _ in sorted(edges, key=lambda e: e[0])] != list(range(len(segs))):
            continue
        if len(segs) == 1:
            obstacles[name] = [segs[0].start, segs[0].end]
        elif len(segs) > 2 and all(segs[i].end == segs[(i + 1) % len(segs)].start for i in range(len(segs))):
            obstacles[name] = [s.start for s in segs]
    edge_ids = {
        f"{name}.{i}"
        for name, corners in obstacles.items()
        for i in range(len(corners) if len(corners) > 2 else 1)
    }
    plain = [(wall_id, seg) for wall_id, seg in walls.items() if wall_id not in edge_ids]
    return plain, list(obstacles.items())


def _wall_entries(walls: Sequence[tuple[str, Any]]) -> list[Any]:
    """The walls as a world file lists them: a segment where the file's own numbering gives its id.

    A file names its segments ``wall-0``, ``wall-1``, ... in order; any other wall is written with its id.
    """
    out: list[Any] = []
    segments = 0
    for wall_id, seg in walls:
        if wall_id == f"wall-{segments}":
            out.append([_xy(seg.start), _xy(seg.end)])
            segments += 1
        else:
            out.append({"id": wall_id, "wall": [_xy(seg.start), _xy(seg.end)]})
    return out


def world_data(
    scenario: Scenario,
    world: World,
    plan: Sequence[str],
    events: Sequence[ScriptEvent] | None = None,
) -> tuple[dict[str, Any], list[str]]:
    """``world`` (as before tick 1) as a world file's data with ``events`` (``scenario``'s); any warnings."""
    return world_file_data(
        world,
        plan,
        scenario.script.events if events is None else events,
        body=scenario.body,
        middle=scenario.middle,
    )


def world_file_data(
    world: World,
    plan: Sequence[str],
    events: Sequence[ScriptEvent] = (),
    *,
    body: BodyConfig | None = None,
    middle: MiddleConfig | None = None,
) -> tuple[dict[str, Any], list[str]]:
    """``world`` as a world file's data (obstacles as obstacles), with ``events``; and any warnings.

    Each wall keeps its id (a wall the file's numbering would not give it is written with its
    id). The data is read back and compared with ``world``; a difference (an events list that
    no longer fits the world) is a warning. The robot's and the controller's numbers are
    written when given.
    """
    plain, obstacles = _obstacles(world.walls)
    data: dict[str, Any] = {
        "walls": _wall_entries(plain),
        "obstacles": [{"name": name, "corners": [_xy(c) for c in corners]} for name, corners in obstacles],
        "locations": {name: _xy(p) for name, p in world.locations.items()},
        "start": {"x": world.start.x, "y": world.start.y, "heading": world.start.heading},
        "plan": [name for name in plan if name in world.locations],
    }
    if body is not None:
        data["robot"] = dataclasses.asdict(body)
    if middle is not None:
        data["controller"] = dataclasses.asdict(middle)
    if events:
        data["events"] = [_event_data(e) for e in events]
    warnings = []
    try:
        again = parse_scenario(data, "the exported world").world
    except SituatedError as err:
        return data, [f"the exported world does not load again: {err}"]
    if dict(again.walls) != dict(world.walls):
        lost = sorted(set(world.walls) - set(again.walls))[:5]
        warnings.append(
            "the world file does not give every wall its id"
            f" ({', '.join(lost) or 'their order'}): events naming them may not find them"
        )
    if dict(again.locations) != dict(world.locations) or again.start != world.start:
        warnings.append("the exported world's locations or start differ from the live world's")
    return data, warnings


def dump_yaml(data: Any) -> str:
    """``data`` as YAML, as the bundle's files are written."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, allow_unicode=True)


def bundle_files(
    world: Mapping[str, Any],
    plan: Sequence[str],
    versions: Iterable[ProgramVersion],
    header: str = "",
    plan_changes: Sequence[PlanChange] = (),
) -> dict[str, bytes]:
    """The files of a bundle, by name: the manifest, the world file and each program."""
    manifest: dict[str, Any] = {"world": "world.yaml", "plan": list(plan)}
    if plan_changes:
        manifest["plan_changes"] = [{"from_tick": c.from_tick, "plan": list(c.plan)} for c in plan_changes]
    files: dict[str, bytes] = {}
    versions = list(versions)
    manifest["controller"] = "rules" if versions else "python"
    for layer in LAYERS:
        listed = []
        for v in sorted((v for v in versions if v.layer == layer), key=lambda v: v.from_tick):
            name = f"{layer}.pl" if v.from_tick == 1 else f"{layer}-{v.from_tick}.pl"
            files[name] = v.text.encode("utf-8")
            listed.append({"from_tick": v.from_tick, "file": name})
        if listed:
            manifest[layer] = listed
    note = "".join(f"# {line}\n" for line in header.splitlines())
    files["world.yaml"] = (note + dump_yaml(dict(world))).encode("utf-8")
    files[MANIFEST] = (note + dump_yaml(manifest)).encode("utf-8")
    return {MANIFEST: files.pop(MANIFEST), **files}


def zip_bytes(files: Mapping[str, bytes]) -> bytes:
    """A zip of ``files`` whose bytes depend only on the files (fixed dates), so an export is reproducible."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, body in files.items():
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, body)
    return out.getvalue()


def write_bundle(path: Path, files: Mapping[str, bytes]) -> None:
    """Write ``files`` as the zip ``path`` or the new folder ``path``, whole or not at all.

    A folder is written beside its place and renamed into it once complete; an existing one is refused.
    """
    if path.suffix.lower() == ".zip":
        body = zip_bytes(files)
        atomic_write(path, lambda tmp: tmp.write_bytes(body))
        return
    if path.exists() or path.is_symlink():
        raise SituatedError(f"{path}: already exists; a scenario is written as a new folder (or a .zip)")
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}-", dir=path.parent))
    except OSError as err:
        raise SituatedError(f"{path}: cannot write: {err.strerror or err}") from None
    try:
        for name, body in files.items():
            (tmp / name).write_bytes(body)
        tmp.rename(path)
    except OSError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise SituatedError(f"{path}: cannot write: {err.strerror or err}") from None


# -- reading ---------------------------------------------------------------------------------------


class _Version(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    from_tick: Annotated[int, Field(ge=1, le=10**12, strict=True)]
    file: Annotated[str, Field(pattern=_FILE_NAME.pattern)]


class _PlanChange(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    from_tick: Annotated[int, Field(ge=1, le=10**12, strict=True)]
    plan: Annotated[list[Annotated[str, Field(min_length=1)]], Field(max_length=MAX_LOCATIONS)]


class _Manifest(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    world: Annotated[str, Field(pattern=_FILE_NAME.pattern)] = "world.yaml"
    plan: list[Annotated[str, Field(min_length=1)]] | None = None
    plan_changes: list[_PlanChange] = Field([], max_length=MAX_PLAN_CHANGES)
    controller: Literal["python", "rules"] = "python"
    middle: list[_Version] = Field([], max_length=MAX_MEMBERS)
    top: list[_Version] = Field([], max_length=MAX_MEMBERS)


def is_bundle(name_or_path: str | Path) -> bool:
    """Whether ``name_or_path`` names a bundle (a folder, or a ``.zip``), not a world file."""
    from .scenario import SHIPPED_WORLDS

    if isinstance(name_or_path, str) and name_or_path in SHIPPED_WORLDS:
        return False
    path = Path(name_or_path)
    return path.suffix.lower() == ".zip" or path.is_dir()


def _member_name(name: str, source: str) -> str:
    pure = PurePosixPath(name.replace("\\", "/"))
    if pure.is_absolute() or name.startswith(("/", "\\")) or re.match(r"[A-Za-z]:", name):
        raise SituatedError(f"{source}: member {name!r}: absolute paths are not allowed in a scenario zip")
    if ".." in pure.parts:
        raise SituatedError(f"{source}: member {name!r}: '..' is not allowed in a scenario zip")
    return name


def _read_zip(path: Path) -> dict[str, bytes]:
    source = str(path)
    data = read_input(path, what="scenario zip", limit=MAX_BUNDLE_BYTES, decode=False)
    try:
        z = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, OSError, ValueError) as err:
        raise SituatedError(f"{source}: not a zip file ({err})") from None
    with z:
        infos = z.infolist()
        if len(infos) > MAX_MEMBERS:
            raise SituatedError(
                f"{source}: {len(infos):,} members; a scenario zip may hold at most {MAX_MEMBERS}"
            )
        files: dict[str, bytes] = {}
        total = 0
        for info in infos:
            name = _member_name(info.filename, source)
            if info.is_dir():
                continue
            if (info.external_attr >> 16) & 0o170000 == 0o120000:
                raise SituatedError(f"{source}: member {name!r}: links are not allowed in a scenario zip")
            limit = MAX_WORLD_FILE_BYTES if name.endswith((".yaml", ".yml")) else MAX_MEMBER_BYTES
            if info.file_size > limit:
                raise SituatedError(f"{source}: member {name!r}: {info.file_size:,} bytes; at most {limit:,}")
            try:
                with z.open(info) as member:
                    # Read past the bound by one byte: the header's size may lie (a zip bomb).
                    body = member.read(limit + 1)
            except (zipfile.BadZipFile, OSError, ValueError, NotImplementedError, EOFError) as err:
                raise SituatedError(f"{source}: member {name!r}: cannot read it ({err})") from None
            total += len(body)
            if len(body) > limit or total > MAX_BUNDLE_BYTES:
                raise SituatedError(f"{source}: member {name!r}: more than {limit:,} bytes uncompressed")
            files[name] = body
    return files


def _read_folder(path: Path) -> Callable[[str], bytes | None]:
    def read(name: str) -> bytes | None:
        member = path / name
        if not member.exists() and not member.is_symlink():
            return None
        limit = MAX_WORLD_FILE_BYTES if name.endswith((".yaml", ".yml")) else MAX_MEMBER_BYTES
        return read_input(member, what="scenario file", limit=limit, decode=False)

    return read


def _text(body: bytes, where: str) -> str:
    try:
        return body.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SituatedError(f"{where}: not UTF-8 text (byte {err.start})") from None


def _plan_changes(listed: Sequence[_PlanChange], scenario: Scenario, where: str) -> tuple[PlanChange, ...]:
    """The manifest's plan changes, each naming locations the world has or its events add."""
    known = set(scenario.world.locations)
    known.update(e.edit.name for e in scenario.script.events if isinstance(e.edit, AddLocation))
    ticks = [c.from_tick for c in listed]
    if ticks != sorted(ticks):
        raise SituatedError(f"{where}: plan_changes: from_tick must not decrease")
    for i, change in enumerate(listed):
        for j, name in enumerate(change.plan):
            if name not in known:
                raise SituatedError(f"{where}: plan_changes.{i}.plan.{j}: unknown location {name!r}")
    return tuple(PlanChange(c.from_tick, tuple(c.plan)) for c in listed)


def open_bundle(path: str | Path) -> Bundle:  # noqa: C901, PLR0912 - one check per part of the bundle
    """Open the bundle at ``path``; any problem is a one-line :class:`SituatedError`."""
    path = Path(path)
    source = str(path)
    read: Callable[[str], bytes | None]
    if path.suffix.lower() == ".zip":
        read, sep = _read_zip(path).get, ":"
    else:
        read, sep = _read_folder(path), "/"

    def where(name: str) -> str:
        return f"{source}{sep}{name}"

    body = read(MANIFEST)
    if body is None:
        raise SituatedError(
            f"{source}: no {MANIFEST} in the scenario (is it a folder that 'Export scenario' wrote?)"
        )
    data = load_yaml(_text(body, where(MANIFEST)), where(MANIFEST))
    if not isinstance(data, dict):
        raise SituatedError(f"{where(MANIFEST)}: expected a mapping of keys (world, plan, controller, ...)")
    try:
        manifest = _Manifest.model_validate(data)
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        key = ".".join(str(p) for p in first["loc"]) or "(top level)"
        raise SituatedError(f"{where(MANIFEST)}: {key}: {first['msg'].lower()}") from None
    world_body = read(manifest.world)
    if world_body is None:
        raise SituatedError(f"{where(manifest.world)}: missing (scenario.yaml names it as the world)")
    scenario = parse_scenario(
        load_yaml(_text(world_body, where(manifest.world)), where(manifest.world)), where(manifest.world)
    )
    scenario = dataclasses.replace(scenario, source=source)
    if manifest.plan is not None:
        for i, name in enumerate(manifest.plan):
            if name not in scenario.world.locations:
                raise SituatedError(f"{where(MANIFEST)}: plan.{i}: unknown location {name!r}")
        scenario = dataclasses.replace(scenario, plan=tuple(manifest.plan))
    plan_changes = _plan_changes(manifest.plan_changes, scenario, where(MANIFEST))
    versions: list[ProgramVersion] = []
    for layer in _LAYER_NAMES:
        listed: list[_Version] = getattr(manifest, layer)
        if manifest.controller == "python" and listed:
            raise SituatedError(f"{where(MANIFEST)}: {layer}: programs are for controller: rules")
        if manifest.controller == "rules" and [v.from_tick for v in listed][:1] != [1]:
            raise SituatedError(f"{where(MANIFEST)}: {layer}: expected a first program with from_tick: 1")
        ticks = [v.from_tick for v in listed]
        if ticks != sorted(set(ticks)):
            raise SituatedError(f"{where(MANIFEST)}: {layer}: from_tick must increase")
        for v in listed:
            member = read(v.file)
            if member is None:
                raise SituatedError(
                    f"{where(v.file)}: missing (scenario.yaml names it for the {layer} layer)"
                )
            text = _text(member, where(v.file))
            parse_rules(text, where(v.file))  # a syntax error names the file, now, not mid-run
            versions.append(ProgramVersion(layer, v.from_tick, text))
    return Bundle(scenario, tuple(versions), plan_changes)


def open_world(name_or_path: str | Path) -> Bundle:
    """A shipped world, a world file, or a bundle, opened as a :class:`Bundle`."""
    if is_bundle(name_or_path):
        return open_bundle(name_or_path)
    return Bundle(load_scenario(name_or_path))
