"""Small generic bodies and layers used to test the framework itself."""

from __future__ import annotations

from situated import Body, Layer, VirtualBody


class Counter(Body[int, int]):
    """A body whose percept is a running total; a command adds to it."""

    name = "counter"

    def __init__(self) -> None:
        self.total = 0

    def sense(self) -> int:
        return self.total

    def act(self, command: int) -> None:
        self.total += command

    def reset(self) -> None:
        self.total = 0


class Threshold(Layer[int, int, int, bool, int]):
    """Reports an event when the total passes a multiple of 10; always adds 1 to it."""

    name = "threshold"

    def __init__(self, below: VirtualBody[int, int], *, period: int = 1) -> None:
        super().__init__(below, period=period)

    def initial_state(self) -> int:
        return 0

    def perceive(self, state: int, percept: int) -> bool:
        return percept // 10 > state // 10

    def merge(self, earlier: bool, later: bool) -> bool:
        return earlier or later

    def command(self, state: int, percept: int, command: int | None) -> int:
        return 1

    def transition(self, state: int, percept: int, command: int | None) -> int:
        return percept


class EventCounter(Layer[int, bool, int, int, None]):
    """Counts the events it sees; sends down how many it has seen plus one."""

    name = "events"

    def __init__(self, below: VirtualBody[bool, int], *, period: int = 1) -> None:
        super().__init__(below, period=period)

    def initial_state(self) -> int:
        return 0

    def perceive(self, state: int, percept: bool) -> int:
        return state + percept

    def command(self, state: int, percept: bool, command: None) -> int:
        return state + percept + 1

    def transition(self, state: int, percept: bool, command: None) -> int:
        return state + percept
