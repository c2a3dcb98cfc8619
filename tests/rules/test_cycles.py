"""The load-time check for fluents that depend on themselves at one tick: right on any graph, any size."""

from __future__ import annotations

import itertools
import re

from hypothesis import given
from hypothesis import strategies as st

from situated.rules import parse_program
from situated.rules.check import check_program

CYCLE = re.compile(r"(\w+) at T depends on itself at T \((.*)\); read it with was/4")


def cycles(text: str) -> list[tuple[str, list[str]]]:
    """Each cycle reported: the fluent named first, and the chain of fluents and predicates."""
    out = []
    for d in check_program(parse_program(text, source="p.pl")):
        found = CYCLE.search(d.message)
        if d.code == "cycle" and found:
            out.append((found.group(1), found.group(2).split(" -> ")))
    return out


def reaches(edges: dict[str, set[str]], start: str) -> set[str]:
    """Every fluent reachable from ``start`` by one read or more (a plain search, for small graphs)."""
    seen: set[str] = set()
    todo = list(edges.get(start, ()))
    while todo:
        f = todo.pop()
        if f not in seen:
            seen.add(f)
            todo.extend(edges.get(f, ()))
    return seen


# A program of fluents f0..f5, each reading some others at T: directly with val, through a predicate
# of its own (pN), or from the past (was, T - 1), which is never a cycle.
READ = st.tuples(st.integers(0, 5), st.sampled_from(["val", "pred", "was", "before"]))


@given(st.lists(st.tuples(st.integers(0, 5), st.lists(READ, max_size=3)), min_size=1, max_size=8))
def test_every_reported_cycle_is_real_and_each_cyclic_group_is_reported_once(clauses):
    """Checked against a plain search: a report is a true cycle; each knot of fluents gets exactly one."""
    lines = [f"p{i}(V, T) <- val(f{i}, V, T)." for i in range(6)]
    now: dict[str, set[str]] = {}
    for head, reads in clauses:
        goals = ["V = 1"]
        fluent = f"f{head}"
        now.setdefault(fluent, set())
        for target, how in reads:
            if how == "val":
                goals.append(f"val(f{target}, _, T)")
                now[fluent].add(f"f{target}")
            elif how == "pred":
                goals.append(f"p{target}(_, T)")
                now[fluent].add(f"f{target}")
            elif how == "was":
                goals.append(f"was(f{target}, _, _, T)")
            else:
                goals.append(f"T0 is T - 1 ∧ val(f{target}, _, T0)")
        lines.append(f"assign({fluent}, V, T) <- {' ∧ '.join(goals)}.")
    reported = cycles("\n".join(lines) + "\n")
    cyclic = {f for f in now if f in reaches(now, f)}
    for first, chain in reported:
        fluents = [c for c in chain if c.startswith("f")]
        assert fluents[0] == first == fluents[-1]
        for a, b in itertools.pairwise(fluents):
            assert b in now[a]  # each step is a read at T
    named = [{c for c in chain if c.startswith("f")} for _, chain in reported]
    assert set().union(*named) <= cyclic
    # Fluents that reach each other form one knot: one report each, and every knot is reported.
    knots = {frozenset(g for g in cyclic if g in reaches(now, f) and f in reaches(now, g)) for f in cyclic}
    assert len(reported) == len(knots)
    assert all(any(n <= k for k in knots) for n in named)


def test_a_chain_of_thousands_of_fluents_and_predicates_is_checked_without_recursion():
    """3,000 fluents in a chain, and a fluent read through 3,000 predicates: no cycle, no RecursionError."""
    n = 3000
    chain = ["assign(f0, 1, T) <- T >= 0."]
    chain += [f"assign(f{i}, V, T) <- val(f{i - 1}, V, T)." for i in range(1, n)]
    preds = [f"p{i}(V, T) <- p{i + 1}(V, T)." for i in range(n)]
    preds += [f"p{n}(V, T) <- val(f0, V, T).", "assign(g, V, T) <- p0(V, T)."]
    assert cycles("\n".join(chain + preds) + "\n") == []


def test_a_cycle_through_a_long_chain_of_predicates_names_every_step():
    """A fluent that reads itself through 3,000 predicates is one report, with the whole path."""
    n = 3000
    lines = [f"p{i}(V, T) <- p{i + 1}(V, T)." for i in range(n)]
    lines += [f"p{n}(V, T) <- val(f, V, T).", "assign(f, V, T) <- p0(V, T)."]
    [(first, chain)] = cycles("\n".join(lines) + "\n")
    assert first == "f"
    assert chain == ["f", *(f"p{i}" for i in range(n + 1)), "f"]


def test_one_knot_of_thousands_of_fluents_is_one_report():
    """A ring of 3,000 fluents is reported once, naming each of them in order."""
    n = 3000
    lines = [f"assign(f{i}, V, T) <- val(f{(i + 1) % n}, V, T)." for i in range(n)]
    [(first, chain)] = cycles("\n".join(lines) + "\n")
    assert first == "f0"
    assert chain == [*(f"f{i}" for i in range(n)), "f0"]


def test_a_chain_of_thousands_of_fluents_is_derived_without_waiting_on_each_other():
    """Each fluent is derived after those it reads at T, so a 3,000-long chain needs no deep recursion."""
    from situated.rules import Engine

    n = 3000
    lines = [f"assign(f{i}, V, T) <- val(f{i + 1}, V, T)." for i in range(n)]
    lines.append(f"assign(f{n}, T, T) <- T > 0.")
    engine = Engine(parse_program("\n".join(lines) + "\n"))
    for t in (1, 2, 3):
        engine.begin_tick(t)
        engine.derive()
        assert engine.query(f"val(f0, V, {t}), val(f{n // 2}, W, {t})") == [{"V": t, "W": t}]
