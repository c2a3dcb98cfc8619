"""The delivery robot's middle and top layers run from the seed's own rules.

The shipped programs (``situated/delivery/programs``) are the seed's code as the
seed writes it, plus clearly marked files: the predicates the seed leaves
out, and situated's extensions (giving up, and the top layer's report).
The world's controller numbers (``straight_within``, ``arrive_within``,
``give_up_after``) reach the middle layer's program as externals of those
names, as they reach the Python middle layer through its config.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from situated.body import VirtualBody
from situated.delivery.plan import PlanEditing, PlanView
from situated.delivery.programs import load_shipped
from situated.errors import SituatedError
from situated.geometry import Point
from situated.rules import Engine, Program, RuleError
from situated.rules.engine import External
from situated.rules.layer import RuleIO, RuleLayer
from situated.rules.terms import (
    NIL,
    Atom,
    Call,
    Clause,
    Compound,
    DeclKind,
    Term,
    Var,
    list_items,
    make_list,
    make_tuple,
)
from situated.world import World
from situated.world_script import WorldScript

from .body import BodyConfig, BodyPercept, Steer
from .middle import NOTHING, MiddleConfig, Progress, merge_progress
from .scripted import body_in
from .top import PlanReport

if TYPE_CHECKING:
    from situated.rules.layer import RuleBelief

__all__ = [
    "MIDDLE_PROGRAMS",
    "TOP_PROGRAMS",
    "MiddleRules",
    "TopRules",
    "load_rules",
    "plan_program",
    "rule_robot",
    "startup_plan",
]

#: The middle layer's shipped files: the seed's code, what it leaves out, and giving up.
MIDDLE_PROGRAMS = ("delivery_middle.pl", "delivery_missing.pl", "delivery_give_up.pl")
#: The top layer's shipped files: the seed's code, and its report to the runner.
#: The plan (the seed's start-up) is added by :func:`plan_program`.
TOP_PROGRAMS = ("delivery_top.pl", "delivery_report.pl")

_STEER = {s.value: s for s in Steer}
_D, _L, _T = Var("D"), Var("L"), Var("T")


def _goal(name: str, *args: Term) -> Call:
    """The goal ``name(args...)``, built rather than parsed: a layer starts without a parser."""
    return Call(Compound(name, args))


# The queries, built once: a layer's engines (one a reset) then find their code at once.
_STEER_GOAL = _goal("steer", _D, _T)
_ARRIVED_GOAL = _goal("arrived", _T)
_GAVE_UP_GOAL = _goal("gave_up", _T)
_GOAL_POS_GOAL = _goal("val", Atom("goal_pos"), make_tuple((Var("X"), Var("Y"))), Var("_T"))  # answers (X, Y)
_REACHED_GOAL = _goal("reached", _L, _T)
_GIVEN_UP_GOAL = _goal("given_up", _L, _T)
_DONE_GOAL = _goal("done", _T)

_PROGRESS = {
    (a, g, c): Progress(a, g, c) for a in (False, True) for g in (False, True) for c in (False, True)
}


def _shipped(names: Sequence[str]) -> Program:
    try:
        return load_shipped(names)
    except RuleError as err:
        raise SituatedError(str(err)) from None


def load_rules(files: Iterable[str | Path]) -> Program:
    """Read rule files, turning a rule error into a one-line :class:`SituatedError`."""
    from situated.rules.parser import load_program

    try:
        return load_program(list(files))
    except RuleError as err:
        raise SituatedError(str(err)) from None


def plan_program(plan: Sequence[str]) -> Program:
    """The seed's start-up for ``plan``: ``assign(to_do, [goto(...), ...], 0).`` and ``arrived(1).``."""
    to_do = make_list([Compound("goto", (Atom(name),)) for name in plan])
    return Program(
        (
            Clause(Compound("assign", (Atom("to_do"), to_do, 0)), source="<plan>", line=1, column=1),
            Clause(Compound("arrived", (1,)), source="<plan>", line=2, column=1),
        )
    )


def startup_plan(program: Program) -> tuple[str, ...] | None:
    """The plan a program assigns itself (``assign(to_do, [goto(L), ...], 0).``), if it does."""
    for c in program.clauses:
        head = c.head
        if not (isinstance(head, Compound) and c.indicator == "assign/3" and c.is_fact):
            continue
        fluent, value, time = head.args
        if fluent != Atom("to_do") or time != 0:
            continue
        items, tail = list_items(value)
        names = []
        for item in items:
            if not (
                isinstance(item, Compound)
                and item.functor == "goto"
                and len(item.args) == 1
                and isinstance(item.args[0], Atom)
            ):
                raise SituatedError(f"{c.where}: to_do at time 0: expected goto(Location) items, got {item}")
            names.append(item.args[0].name)
        if tail != NIL:
            raise SituatedError(f"{c.where}: to_do at time 0 must be a proper list")
        return tuple(names)
    return None


class _MiddleIO(RuleIO[BodyPercept, Steer, Progress, "Point | None"]):
    def __init__(self, engine: Engine) -> None:
        super().__init__(engine)
        self.steer = engine.compile_query(_STEER_GOAL).first_fn("T")
        self.arrived = engine.compile_query(_ARRIVED_GOAL).holds_fn("T")
        self.gave_up = (
            engine.compile_query(_GAVE_UP_GOAL).holds_fn("T") if _defines(engine, "gave_up/1") else None
        )
        self.whisker = engine.fact_adder("whisker_sensor", 2)
        self.position = engine.fact_adder("robot_pos", 2)
        self.compass = engine.fluent_setter("compass")
        self.goal = engine.fluent_setter("goal_pos")
        self._goal: tuple[Point | None, tuple[float, float] | None] = (None, None)

    def percept_in(self, percept: BodyPercept, tick: int) -> None:
        self.whisker("on" if percept.whisker else "off", tick)
        self.position((percept.x, percept.y), tick)
        self.compass(percept.compass)

    def command_in(self, command: Point | None, tick: int) -> None:
        del tick
        if command is not None:
            point, xy = self._goal
            if command is not point:  # the same goal tick after tick: the same pair, entered quickly
                xy = (command.x, command.y)
                self._goal = (command, xy)
            self.goal(xy)

    def percept_out(self, percept: BodyPercept, tick: int) -> Progress:
        arrived = self.arrived(tick)
        gave_up = self.gave_up is not None and self.gave_up(tick)
        if not (arrived or gave_up or percept.crashed):
            return NOTHING
        return _PROGRESS[arrived, gave_up, percept.crashed]

    def command_out(self, tick: int) -> Steer:
        answer = self.steer(tick)
        if answer is None:
            raise SituatedError(f"middle layer rules: steer(D, {tick}) has no answer at tick {tick}")
        d = answer[0]
        if not isinstance(d, str) or d not in _STEER:
            raise SituatedError(f"middle layer rules: steer({d!r}, {tick}): expected left, straight or right")
        return _STEER[d]


class _TopIO(RuleIO[Progress, "Point | None", PlanReport, None]):
    def __init__(self, engine: Engine) -> None:
        super().__init__(engine)
        self.goal = engine.compile_query(_GOAL_POS_GOAL).first_fn("_T")
        self.reached = _first(engine, _REACHED_GOAL, "reached/2")
        self.given_up = _first(engine, _GIVEN_UP_GOAL, "given_up/2")
        self.done = engine.compile_query(_DONE_GOAL).holds_fn("T") if _defines(engine, "done/1") else None
        self.takes_gave_up = "gave_up/1" in engine.compiled.info.inputs
        self._last: tuple[object, ...] | None = None
        self._point: Point | None = None

    def percept_in(self, percept: Progress, tick: int) -> None:
        if percept is NOTHING:  # the usual tick: nothing happened below
            return
        if percept.arrived:
            self.engine.add_fact("arrived", (tick,))
        if percept.gave_up and self.takes_gave_up:
            self.engine.add_fact("gave_up", (tick,))

    def command_in(self, command: None, tick: int) -> None:
        del command, tick

    def percept_out(self, percept: Progress, tick: int) -> PlanReport:
        reached = self.reached(tick) if self.reached is not None else None
        given_up = self.given_up(tick) if self.given_up is not None else None
        done = self.done is not None and self.done(tick)
        if reached is None and given_up is None and not done and not percept.crashed:
            return _QUIET
        return PlanReport(
            arrived=None if reached is None else str(reached[0]),
            gave_up=None if given_up is None else str(given_up[0]),
            done=done,
            crashed=percept.crashed,
        )

    def command_out(self, tick: int) -> Point | None:
        answer = self.goal(tick)
        if answer is None:
            return None
        if answer != self._last:  # the same goal (X, Y) tick after tick: keep one Point
            x, y = answer
            if not isinstance(x, int | float) or not isinstance(y, int | float):
                raise SituatedError(f"top layer rules: goal_pos {answer!r} at tick {tick}: expected numbers")
            self._last, self._point = answer, Point(float(x), float(y))
        return self._point


_QUIET = PlanReport()


def _first(engine: Engine, goal: Call, indicator: str) -> Callable[[int], tuple[object, ...] | None] | None:
    return engine.compile_query(goal).first_fn("T") if _defines(engine, indicator) else None


def _defines(engine: Engine, indicator: str) -> bool:
    return indicator in engine.compiled.defined


class MiddleRules(RuleLayer[BodyPercept, Steer, Progress, "Point | None"]):
    """The seed's middle layer, run from rules, with the controller's numbers as externals."""

    name = "middle"

    def __init__(
        self,
        below: VirtualBody[BodyPercept, Steer],
        program: Program | None = None,
        config: MiddleConfig | None = None,
        *,
        period: int = 1,
    ) -> None:
        """Run ``program`` (the shipped middle-layer files by default) on ``below``.

        The program may declare the externals ``straight_within/1``,
        ``arrive_within/1`` and ``give_up_after/1``; they hold the numbers of
        ``config`` (no ``give_up_after`` fact when it never gives up).
        """
        program = program if program is not None else _shipped(MIDDLE_PROGRAMS)
        self.config = cfg = config if config is not None else MiddleConfig()
        limit = cfg.give_up_after
        numbers: dict[str, External] = {
            "straight_within/1": [(cfg.straight_within,)],
            "arrive_within/1": [(cfg.arrive_within,)],
            "give_up_after/1": [] if limit is None else [(limit,)],
        }
        declared = {d.indicator for d in program.declared(DeclKind.EXTERNAL)}
        super().__init__(
            below, program, externals={k: v for k, v in numbers.items() if k in declared}, period=period
        )

    def make_io(self, engine: Engine) -> _MiddleIO:
        """Whisker, position and compass in; steer and arrived out."""
        return _MiddleIO(engine)

    def merge(self, earlier: Progress, later: Progress) -> Progress:
        """Keep arrival and giving up until the top layer has seen them, as the Python layer does."""
        return merge_progress(earlier, later)


class _LocationsAt:
    """The external ``at/2``: each location's name and position, from the world's live mapping.

    A class rather than a closure, so that a snapshot of the layer (situated.snapshots) can be pickled.
    """

    def __init__(self, locations: Mapping[str, Point]) -> None:
        self.locations = locations
        self._rows: dict[str, tuple[Point, tuple[object, ...]]] = {}

    def __call__(self) -> list[tuple[object, ...]]:
        # The same row for a location that has not moved: the engine then keeps its facts.
        rows = self._rows
        out = []
        for name, p in self.locations.items():
            row = rows.get(name)
            if row is None or row[0] is not p:
                row = rows[name] = (p, (name, (p.x, p.y)))
            out.append(row[1])
        return out


class TopRules(RuleLayer[Progress, "Point | None", PlanReport, None]):
    """The seed's top layer, run from rules; ``at/2`` comes live from the world's locations."""

    name = "top"

    def __init__(
        self,
        below: VirtualBody[Progress, Point | None],
        world: World,
        plan: Sequence[str] | None = None,
        program: Program | None = None,
        *,
        period: int = 1,
    ) -> None:
        """Run ``program`` (the shipped files with ``plan`` as start-up by default) on ``below``."""
        if program is None:
            program = _shipped(TOP_PROGRAMS) + plan_program(world.check_plan(plan or ()))
        elif plan is not None:
            program = program + plan_program(world.check_plan(plan))
        super().__init__(below, program, externals={"at/2": _LocationsAt(world.locations)}, period=period)

    def make_io(self, engine: Engine) -> _TopIO:
        """Arrived in; the goal position down; reached, given up and done to the runner."""
        return _TopIO(engine)

    # -- what the viewer, the notebook and the CLI are told (situated.delivery.plan.PlanLayer) --

    def plan_view(self) -> PlanView:
        """The goal_loc fluent (situated's extension), the goal_pos the rules derived, and to_do."""
        fluents = self.state.engine.fluents
        goal, to_do = fluents.latest("goal_loc"), fluents.latest("to_do")
        # The seed's rules read at/2 when a leg starts, so a goal moved meanwhile is not followed.
        xy = None if goal is None else fluents.latest("goal_pos")
        at = None
        if isinstance(xy, tuple) and len(xy) == 2 and all(isinstance(v, int | float) for v in xy):
            at = Point(float(xy[0]), float(xy[1]))
        items = to_do if isinstance(to_do, list | tuple) else ()
        return PlanView(None if goal is None else str(goal), at, tuple(_location_name(i) for i in items))

    def plan_editing(self) -> PlanEditing:
        """The plan cannot be edited: to_do is derived by the rules."""
        return _RULES_PLAN_READONLY

    def set_plan(self, names: Sequence[str]) -> None:
        """Refused: see :meth:`plan_editing`."""
        del names
        raise SituatedError(_RULES_PLAN_READONLY.reason)

    def describe_state(self, state: RuleBelief) -> Mapping[str, object]:
        """The latest value of each of the program's fluents."""
        return state.describe()


_RULES_PLAN_READONLY = PlanEditing(
    editable=False,
    reason="the plan cannot be edited with the rules controller: to_do is a fluent the top layer's rules"
    " derive, not an input, so it can only change by the rules; use --controller python to edit it",
)


def _location_name(item: object) -> str:
    """The location of a to_do item of the seed's rules, ``goto(Location)``."""
    args = getattr(item, "args", None)
    if getattr(item, "functor", None) == "goto" and isinstance(args, tuple) and len(args) == 1:
        name = getattr(args[0], "name", None)
        return name if isinstance(name, str) else str(args[0])
    return str(item)


def rule_robot(  # noqa: PLR0913 - each part of the robot may be replaced
    world: World,
    plan: Sequence[str] | None,
    *,
    middle_program: Program | None = None,
    top_program: Program | None = None,
    body: BodyConfig | None = None,
    middle: MiddleConfig | None = None,
    middle_period: int = 1,
    top_period: int = 1,
    script: WorldScript | None = None,
) -> TopRules:
    """The delivery robot with both controller layers run from rules; returns the top layer."""
    mid = MiddleRules(body_in(world, body, script), middle_program, middle, period=middle_period)
    return TopRules(mid, world, plan, top_program, period=top_period)
