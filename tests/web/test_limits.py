"""A page's allowance: a token bucket of messages, charged for the server's time they take."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from situated.web.limits import Allowance, Limits


class Clock:
    """A clock that moves only when told."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def allowance(limits: Limits, work: Clock | None = None) -> tuple[Allowance, Clock]:
    """An allowance on a clock of its own, and that clock."""
    clock = Clock()
    return Allowance(limits, clock=clock, work_clock=work if work is not None else Clock()), clock


def send(a: Allowance) -> bool:
    """One message: admitted (and charged) or refused."""
    if not a.admit():
        return False
    a.done()
    return True


def test_the_allowance_refills_at_its_rate_up_to_its_burst():
    """A full bucket lets a burst through, then one message per 1/rate seconds; a quiet spell refills it."""
    a, clock = allowance(Limits(rate=2, burst=3))
    assert [send(a) for _ in range(4)] == [True, True, True, False]
    clock.now += 0.5
    assert [send(a), send(a)] == [True, False]
    clock.now += 100
    assert sum(send(a) for _ in range(10)) == 3


def test_the_allowance_says_whether_it_was_full():
    """A page that keeps sending never lets its bucket fill; one that stops long enough does."""
    a, clock = allowance(Limits(rate=10, burst=5))
    assert send(a)
    assert a.full  # a new page's bucket is full
    for _ in range(50):  # flooding: a message is admitted now and then as a unit comes back
        clock.now += 0.01
        send(a)
        assert not a.full
    clock.now += 0.5
    assert send(a)
    assert a.full


def test_messages_are_charged_for_the_servers_time():
    """A message that takes the server 10 ms costs 11 units; the bucket may go into debt for the last one."""
    work = Clock()
    a, clock = allowance(Limits(rate=10, burst=100, units_per_cpu_second=1000), work)
    admitted = 0
    while a.admit():
        work.now += 0.010
        a.done()
        admitted += 1
    assert admitted == 10  # 9 messages leave 1 unit, enough to admit the tenth
    assert a.units == pytest.approx(100 - 10 * 11)
    clock.now += 1.0  # 10 units back: still in debt
    assert not a.admit()


def test_debt_is_bounded_by_a_burst():
    """One very long message leaves the page at most one burst in debt."""
    work = Clock()
    a, clock = allowance(Limits(rate=10, burst=50, units_per_cpu_second=1000), work)
    assert a.admit()
    work.now += 3600.0
    a.done()
    assert a.units == -50
    clock.now += 5.2  # back above one unit a little after a burst's worth of refill
    assert a.admit()


@given(
    rate=st.integers(0, 50),
    burst=st.integers(1, 50),
    waits=st.lists(st.floats(0, 0.5, allow_nan=False), max_size=300),
)
def test_no_page_gets_more_than_its_burst_and_rate(rate, burst, waits):
    """However a page spaces its messages, it is admitted at most burst + rate x elapsed of them."""
    a, clock = allowance(Limits(rate=rate, burst=burst, units_per_cpu_second=0))
    admitted = 0
    for wait in waits:
        clock.now += wait
        admitted += send(a)
    assert admitted <= burst + rate * clock.now + 1e-6


@given(rate=st.sampled_from([1, 2, 4, 8, 16]), steps=st.lists(st.integers(1, 4), max_size=200))
def test_a_page_that_keeps_to_the_rate_is_never_refused(rate, steps):
    """Messages no closer than 1/rate seconds apart are all admitted, even with no burst to spare."""
    a, clock = allowance(Limits(rate=rate, burst=1, units_per_cpu_second=0))
    for k in steps:
        assert send(a)
        clock.now += k / rate  # exact in binary: the rates are powers of two


@pytest.mark.parametrize(
    "bad", [{"pages": 0}, {"burst": 0.5}, {"rate": -1}, {"units_per_cpu_second": float("nan")}, {"walls": -1}]
)
def test_limits_that_would_let_nothing_through_are_refused(bad):
    """Limits are checked when made."""
    with pytest.raises(ValueError, match="limits"):
        Limits(**bad)
