"""Axioms edited live: the rule layers' programs shown in the page, checked and applied while the robot runs.

A session run with the rules controller holds a :class:`LiveRules`: the
text of each rule layer's program, and every program applied since the run
started (:class:`~situated.delivery.bundle.ProgramVersion`). A page asks
for the programs (``rules_get``) and sends an edited one (``rules_apply``).
The server checks it as ``situated rules check`` does
(:func:`situated.rules.check_program`) and builds the layer as it would at
start-up (the same externals); every error and warning goes back with its
line and column. A program with errors changes nothing. A valid one
replaces the layer's program before the next tick, and the layer keeps its
fluent history (:func:`situated.delivery.bundle.replace_program`); Reset
starts again from tick 1 with the programs as they are now.

A program sent from a page is text in the rule language, parsed and
compiled by the rule engine: it can call only the built-in predicates, its
own, and the externals its layer supplies (the middle layer's numbers, the
top layer's ``at/2``). It is bounded in size
(:data:`~situated.delivery.bundle.MAX_PROGRAM_BYTES`), and each query it
answers in steps and depth (the engine's ``max_steps`` and ``max_depth``),
so a runaway program stops the run with its error rather than the server.

"Export scenario" (:mod:`situated.web.scenario_export`) writes every program
with the tick it took over (:attr:`LiveRules.versions`).
"""

from __future__ import annotations

import contextlib
import ctypes
import re
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Final

from situated._files import read_input
from situated.delivery import plan_finished
from situated.delivery.bundle import (
    LAYERS,
    MAX_PROGRAM_BYTES,
    ProgramVersion,
    parse_rules,
    replace_program,
    rule_layers,
    rule_robot_of,
    shipped_text,
    swap_in,
)
from situated.errors import SituatedError
from situated.rules import Diagnostic, RuleError, RuleLoadError, check_program
from situated.runner import RunResult, StopReason

if TYPE_CHECKING:
    from pathlib import Path

    from situated.delivery import BodyConfig, MiddleConfig, PlanReport
    from situated.delivery.bundle import Bundle
    from situated.delivery.rules import TopRules
    from situated.web.protocol import RulesApply, RulesGet
    from situated.web.session import Session
    from situated.world import World
    from situated.world_script import WorldScript

__all__ = [
    "APPLY_SECONDS",
    "STUCK_SECONDS",
    "WATCHDOG",
    "LiveRules",
    "RuleTimeout",
    "Watchdog",
    "handle_apply",
    "handle_get",
]

#: Longest a program may take to be built (checked, compiled, its time 0 derived) before it is refused.
APPLY_SECONDS: Final = 5.0
#: Longest the rule layers may go without starting a new tick while the simulation runs, before the run
#: is stopped with an error: a term that doubles at each step, a search that never ends.
STUCK_SECONDS: Final = 2.0
_POLL_SECONDS: Final = 0.1


class RuleTimeout(SituatedError):  # noqa: N818 - it is an error, named for what the user sees
    """A rule layer's program took too long: raised in the thread that runs it by :class:`Watchdog`."""

    def __init__(self, message: str = "") -> None:
        """The watchdog raises the class, so the message is this one unless another is given."""
        super().__init__(
            message
            or f"the rule layers started no new tick for {STUCK_SECONDS:.0f} s, so the run was stopped"
            " (a term or a search growing without end?); edit the program and apply, or reset"
        )


@dataclass(eq=False)
class _Watch:
    thread: int
    progress: Callable[[], object]
    patience: float
    last: object = None
    since: float = field(default_factory=time.monotonic)
    fired: bool = False


# Python cannot interrupt a thread from outside except by an asynchronous exception; a rule program
# running in the event loop's thread (the simulation) cannot be moved elsewhere, and a program stuck
# in one long step (a term of 2^30 nodes) never returns to a place that could check a clock.


def _raise_in(thread: int, exc: type[BaseException] | None) -> None:
    """Raise ``exc`` in ``thread`` at its next bytecode; ``None`` drops one not yet raised."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(
        ctypes.c_ulong(thread), None if exc is None else ctypes.py_object(exc)
    )


class Watchdog:
    """Stops work that makes no progress for too long, by raising :class:`RuleTimeout` in its thread.

    :meth:`watch` guards a block: a thread of the watchdog's own looks every
    tenth of a second at ``progress()`` (the rule layers' ticks) and, when it
    has not changed for ``patience`` seconds, raises :class:`RuleTimeout`
    in the guarded thread, where the block gets it as it would any error.
    One watchdog (:data:`WATCHDOG`) serves every session, one block per thread.
    """

    def __init__(self) -> None:
        """A watchdog with nothing to watch; its thread starts with the first :meth:`watch`."""
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._watches: dict[int, _Watch] = {}
        self._thread: threading.Thread | None = None

    def _run(self) -> None:
        while True:
            with self._wake:
                while not self._watches:
                    self._wake.wait()
                self._wake.wait(_POLL_SECONDS)
                now = time.monotonic()
                for w in list(self._watches.values()):
                    if w.fired:
                        continue
                    p = w.progress()
                    if p != w.last:
                        w.last, w.since = p, now
                    elif now - w.since > w.patience:
                        w.fired = True
                        _raise_in(w.thread, RuleTimeout)

    @contextlib.contextmanager
    def watch(self, progress: Callable[[], object], patience: float) -> Iterator[None]:
        """Guard the block: :class:`RuleTimeout` is raised in it if ``progress()`` stays ``patience`` s."""
        thread = threading.get_ident()
        w = _Watch(thread, progress, patience, progress())
        with self._wake:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="situated-rules-watchdog", daemon=True)
                self._thread.start()
            outer = self._watches.get(thread)  # a block inside another keeps the outer one's place
            self._watches[thread] = w
            self._wake.notify()
        try:
            yield
        finally:
            try:
                with self._lock:
                    self._restore(thread, outer)
            except RuleTimeout:  # raised just as the block ended: it is the one that fired
                self._restore(thread, outer)
            if w.fired:  # raised, or still to be raised: drop one that was not raised yet
                _raise_in(w.thread, None)

    def _restore(self, thread: int, outer: _Watch | None) -> None:
        if outer is None:
            self._watches.pop(thread, None)
        else:
            self._watches[thread] = outer


#: The watchdog of every session's rule layers.
WATCHDOG: Final = Watchdog()


_WHERE = re.compile(r"^(?P<source>.*?):(?P<line>\d+):(?P<column>\d+): (?P<message>.*)$")


class LiveRules:
    """The programs of a session's rule layers, as the page edits them."""

    def __init__(
        self,
        middle: str | None = None,
        top: str | None = None,
        scheduled: Sequence[ProgramVersion] = (),
        *,
        middle_period: int = 1,
        top_period: int = 1,
    ) -> None:
        """Start with these texts (the shipped programs by default); they are checked when the robot is built.

        ``scheduled`` are programs to swap in at their ticks, as an exported run did (tick order);
        a program applied from the page drops those still to come. The periods are the layers'
        base ticks per tick (a recorded run's).
        """
        self.periods = (middle_period, top_period)
        self.texts: dict[str, str] = {
            "middle": shipped_text("middle") if middle is None else middle,
            "top": shipped_text("top") if top is None else top,
        }
        self._start = dict(self.texts)
        self.scheduled = tuple(scheduled)
        self.pending: list[ProgramVersion] = []
        """The scheduled programs not yet swapped in in this run."""
        self.versions: list[ProgramVersion] = []
        """Every program run since tick 1, with the tick it took over."""
        self.watchdog = WATCHDOG

    def watch_ticks(self, session: Session) -> contextlib.AbstractContextManager[None]:
        """Guard running ticks: stop them when the rule layers start no new tick for :data:`STUCK_SECONDS`."""
        layers = rule_layers(session.top)

        def ticks() -> tuple[int, ...]:
            return tuple(layer.state.engine.tick for layer in layers.values())

        return self.watchdog.watch(ticks, STUCK_SECONDS)

    def run(self, session: Session, ticks: int) -> RunResult[PlanReport]:
        """``session.runner.run(ticks, plan_finished)``, each scheduled program swapped in at its tick."""
        runner, pending = session.runner, self.pending
        done, result = 0, None
        while True:
            while pending and pending[0].from_tick <= runner.tick + 1:
                v = pending.pop(0)
                swap_in(rule_layers(session.top), v, session.world)
                self.texts[v.layer] = v.text
                self.versions.append(v)
            room = ticks - done
            if pending:
                room = min(room, pending[0].from_tick - 1 - runner.tick)
            result = runner.run(room, plan_finished)
            done += result.ticks
            if result.reason is StopReason.UNTIL or done >= ticks or not result.ticks:
                return RunResult(done, runner.tick, result.reason, result.report)

    def rewound(self) -> None:
        """The robot is to be built again from tick 0, to go back: first programs, later ones pending."""
        first: dict[str, str] = {v.layer: v.text for v in self.versions if v.from_tick == 1}
        self.texts = {layer: first.get(layer, self.texts[layer]) for layer in LAYERS}
        self.pending = sorted((v for v in self.versions if v.from_tick > 1), key=lambda v: v.from_tick)

    def build(
        self,
        world: World,
        plan: Sequence[str],
        *,
        body: BodyConfig,
        middle: MiddleConfig,
        script: WorldScript | None = None,
    ) -> TopRules:
        """The robot with the programs as they are now (a session's ``robot`` builder: at start and reset)."""
        if self.scheduled:  # the run is played again as it was exported
            self.texts = dict(self._start)
            self.pending = list(self.scheduled)
        top = rule_robot_of(
            world,
            plan,
            parse_rules(self.texts["middle"], "middle"),
            parse_rules(self.texts["top"], "top"),
            body=body,
            middle=middle,
            script=script,
            middle_period=self.periods[0],
            top_period=self.periods[1],
        )
        self.versions = [ProgramVersion(layer, 1, self.texts[layer]) for layer in LAYERS]
        return top

    def programs(self) -> dict[str, Any]:
        """The page's ``rules`` message: each layer's program and the tick it runs from."""
        latest = {v.layer: v.from_tick for v in self.versions}
        return {
            "type": "rules",
            "layers": [{"name": n, "text": self.texts[n], "from_tick": latest.get(n, 1)} for n in LAYERS],
            "max_program_bytes": MAX_PROGRAM_BYTES,
        }


def live_rules_for(bundle: Bundle, middle: Sequence[Path], top: Sequence[Path]) -> LiveRules | None:
    """The programs ``situated serve`` starts with: the bundle's, or the files given, or none."""
    if bundle.rules:
        if middle or top:
            raise SituatedError("--middle-rules/--top-rules: the scenario has rule programs of its own")
        return LiveRules(*bundle.programs())
    if not (middle or top):
        return None
    return LiveRules(_read_files(middle), _read_files(top))


def _read_files(paths: Sequence[Path]) -> str | None:
    """Rule files as one text for the editor (checked like any program when the robot is built)."""
    if not paths:
        return None
    from situated.delivery.rules import load_rules

    load_rules(paths)  # a syntax error names its file and line, as `situated run --middle-rules` does
    parts = [read_input(p, what="rule file", limit=MAX_PROGRAM_BYTES) for p in paths]
    return "\n".join(part.rstrip("\n") + "\n" for part in parts)


def _diagnostic(d: Diagnostic) -> dict[str, Any]:
    return {"severity": d.severity, "line": d.line, "column": d.column, "message": d.message, "code": d.code}


def _error_at(line: int, column: int, message: str, code: str) -> dict[str, Any]:
    return {"severity": "error", "line": line, "column": column, "message": message, "code": code}


def _errors_of(err: SituatedError) -> list[dict[str, Any]]:
    """A rule error (or a layer's one-line wrapping of one) as diagnostics at its line and column."""
    cause = err if isinstance(err, RuleError) else err.__context__
    if isinstance(cause, RuleLoadError):
        return [_diagnostic(d) for d in cause.diagnostics if d.severity == "error"]
    if isinstance(cause, RuleError):
        return [_error_at(cause.line, cause.column, cause.message, type(cause).__name__)]
    found = _WHERE.match(str(err))
    if found:
        return [_error_at(int(found["line"]), int(found["column"]), found["message"], "error")]
    return [_error_at(1, 1, str(err), "error")]


def check_and_apply(session: Session, live: LiveRules, layer: str, text: str) -> dict[str, Any]:
    """Check ``text`` for ``layer``; with no errors, run it from the next tick. The reply for the page.

    Checking and building are stopped after :data:`APPLY_SECONDS` (some programs take the checker or
    the compiler far longer than their size says), and nothing changes.
    """
    old = dict(live.texts)
    try:
        with live.watchdog.watch(lambda: None, APPLY_SECONDS):
            return _check_and_apply(session, live, layer, text)
    except RuleTimeout:
        live.texts = old
        if session.runner.tick == 0:
            session.reset()
        message = (
            f"checking and building the program took over {APPLY_SECONDS:.0f} s: stopped, nothing changed"
        )
        return {
            "type": "rules_checked",
            "layer": layer,
            "ok": False,
            "diagnostics": [_error_at(1, 1, message, "timeout")],
        }


def _check_and_apply(session: Session, live: LiveRules, layer: str, text: str) -> dict[str, Any]:
    reply: dict[str, Any] = {"type": "rules_checked", "layer": layer, "ok": False, "diagnostics": []}
    try:
        program = parse_rules(text, layer)
    except SituatedError as err:  # a syntax error, or too long
        reply["diagnostics"] = _errors_of(err)
        return reply
    diagnostics = [_diagnostic(d) for d in check_program(program)]  # as `situated rules check` checks it
    reply["diagnostics"] = diagnostics
    if any(d["severity"] == "error" for d in diagnostics):
        return reply
    tick = session.runner.tick
    old_text = live.texts[layer]
    try:
        if tick == 0:  # nothing has run: the robot is built again, from time 0 of the new program
            live.texts[layer] = text
            playing = session.playing
            session.reset()
            if playing:
                session.play()
        else:
            replace_program(rule_layers(session.top)[layer], program, session.world)
            live.texts[layer] = text
            live.scheduled, live.pending = (), []
            live.versions.append(ProgramVersion(layer, tick + 1, text))  # type: ignore[arg-type]
    except RuleTimeout:
        raise
    except SituatedError as err:  # the layer refused it (an external it does not supply, time 0 failed)
        live.texts[layer] = old_text
        if tick == 0:
            session.reset()
        reply["diagnostics"] = diagnostics + _errors_of(err)
        return reply
    from situated.web.session import Status

    if session.status is Status.FAILED:  # the old program's error stopped the run; the new one may go on
        session.status = Status.PAUSED
        session.message = f"the {layer} program was replaced; press play to go on"
    session.edits += 1
    reply.update(ok=True, from_tick=tick + 1)
    return reply


def _live(session: Session) -> LiveRules:
    live = session.rules
    if live is None:
        raise SituatedError("the rule editor needs the rules controller: situated serve --controller rules")
    return live


def handle_get(session: Session, m: RulesGet) -> dict[str, Any]:
    """The programs, for the page that asked."""
    del m
    return _live(session).programs()


def handle_apply(session: Session, m: RulesApply) -> dict[str, Any]:
    """Check and apply a program; every page is sent the programs when one was applied."""
    live = _live(session)
    reply = check_and_apply(session, live, m.layer, m.text)
    reply["ref"] = m.ref
    if reply["ok"]:
        programs = live.programs()
        for w in session.watchers:
            w.post(programs)
    return reply
