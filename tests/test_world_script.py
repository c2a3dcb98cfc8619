"""Scripted worlds: events in world files, played on the same tick by every engine."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from situated import Runner
from situated.batch import COMMANDS, Batch, EventKind, RobotSpec
from situated.cli import main
from situated.delivery import delivery_robot, plan_finished
from situated.delivery.rules import rule_robot
from situated.delivery.scenario import Scenario, load_scenario, parse_scenario
from situated.geometry import Point
from situated.gym import DeliveryEnv, DeliveryParallelEnv, DeliveryVectorEnv
from situated.gym._env import ACTIONS
from situated.world_script import FollowPath, ScriptPlayer
from strategies import scripted_world_files

TICKS = 300
coords = st.integers(-50, 50).map(float)


def reference(sc: Scenario) -> tuple[Runner, list[tuple[float, float, float]], list[object]]:
    """The single-robot Python run, as `situated run` makes it: poses sensed and commands, tick by tick."""
    runner = Runner(delivery_robot(sc.world, sc.plan, body=sc.body, middle=sc.middle, script=sc.script))
    runner.run(TICKS, plan_finished)
    body = runner.boundary("body")
    poses = [(p.x, p.y, p.compass) for p in body.percepts.data]
    return runner, poses, list(body.commands.data)


_slow = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_slow
@given(data=scripted_world_files(moving_plan=False))
def test_rule_controller_matches_python(data):
    """The rule controller in a drawn scripted world senses the Python controller's poses, tick for tick.

    The plan's locations stay put: the seed's top layer reads a goal's coordinates once, when it
    starts the leg (docs/worlds.md), where the Python one reads them every tick.
    """
    _, poses, _ = reference(parse_scenario(data, "drawn"))
    sc = parse_scenario(data, "drawn")
    runner = Runner(rule_robot(sc.world, sc.plan, body=sc.body, middle=sc.middle, script=sc.script))
    runner.run(TICKS, plan_finished)
    assert [(p.x, p.y, p.compass) for p in runner.boundary("body").percepts.data] == poses


@_slow
@given(data=scripted_world_files())
def test_runner_reset_replays_the_script(data):
    """After a reset the world is back at its start and a second run repeats the first bit for bit."""
    sc = parse_scenario(data, "drawn")
    runner, poses, _ = reference(sc)
    runner.reset()
    runner.run(TICKS, plan_finished)
    assert [(p.x, p.y, p.compass) for p in runner.boundary("body").percepts.data] == poses
    fresh = parse_scenario(data, "drawn")
    if sc.script:  # played to the end and reset: the world as the file has it, with tick 1's events
        runner.body.player.reset()
        ScriptPlayer(fresh.world, fresh.script).reset()
    assert dict(sc.world.walls) == dict(fresh.world.walls)
    assert dict(sc.world.locations) == dict(fresh.world.locations)


@_slow
@given(data=scripted_world_files())
def test_gym_env_matches_python(data):
    """The Gymnasium env, given the Python run's commands as actions, reaches its poses tick for tick."""
    _, poses, commands = reference(parse_scenario(data, "drawn"))
    sc = parse_scenario(data, "drawn")
    env = DeliveryEnv(sc.world, body=sc.body, script=sc.script, max_steps=10**6)
    env.reset(seed=0)
    got = []
    for c in commands:
        p = env.body.sense()
        got.append((p.x, p.y, p.compass))
        env.step(np.int64(ACTIONS.index(c)))
    assert got == poses


@_slow
@given(data=scripted_world_files())
def test_parallel_env_with_one_robot_matches_python(data):
    """PettingZoo's env with one robot, steered by the Python run's commands, reaches its poses."""
    _, poses, commands = reference(parse_scenario(data, "drawn"))
    sc = parse_scenario(data, "drawn")
    env = DeliveryParallelEnv(1, sc.world, body=sc.body, script=sc.script, max_steps=10**6)
    env.reset(seed=0)
    body = env._bodies["robot_0"]
    got = []
    for c in commands:
        got.append((body.x, body.y, body.heading))
        if env.agents:
            env.step({"robot_0": np.int64(ACTIONS.index(c))})
        else:  # ended (arrived at a goal it drew, or crashed); the reference goes on in its own way
            break
    assert got == poses[: len(got)]


@_slow
@given(data=scripted_world_files())
def test_batched_engine_matches_python(data):
    """The batched engine takes the Python run's commands until its first tie, and ends at its pose."""
    runner, _, commands = reference(parse_scenario(data, "drawn"))
    sc = parse_scenario(data, "drawn")
    batch = Batch(sc.world, [RobotSpec(sc.plan, body=sc.body, middle=sc.middle, max_ticks=TICKS)], sc.script)
    batch.run(TICKS, record_commands=True)
    mine = [COMMANDS[c] for c in batch.commands[0].tolist() if c >= 0]
    tie = int(batch.tie_tick[0])
    if tie:
        assert mine[: tie - 1] == commands[: tie - 1]
        return
    assert mine == commands
    body = runner.body
    assert abs(batch.x[0] - body.x) <= 1e-9 and abs(batch.y[0] - body.y) <= 1e-9
    assert batch.heading[0] == body.heading and bool(batch.crashed[0]) == body.crashed


@_slow
@given(data=scripted_world_files())
def test_many_robots_in_one_scripted_batch_match_one_each(data):
    """Robots from several starts in one scripted batch end where each does alone (the grid patches agree)."""
    sc = parse_scenario(data, "drawn")
    starts = [(x, y, h) for x, y, h in ((0, 0, 90), (40, 10, 0), (90, 30, 200), (10, 60, 300))]
    from situated.world import Pose

    specs = [RobotSpec(sc.plan, start=Pose(*s), max_ticks=TICKS) for s in starts]
    together = Batch(sc.world, specs, sc.script)
    together.run(TICKS)
    for i, spec in enumerate(specs):
        alone_sc = parse_scenario(data, "drawn")
        alone = Batch(alone_sc.world, [spec], alone_sc.script)
        alone.run(TICKS)
        if together.tie_tick[i] or alone.tie_tick[0]:
            continue
        assert (together.x[i], together.y[i], together.heading[i]) == (
            alone.x[0],
            alone.y[0],
            alone.heading[0],
        )


@_slow
@given(data=scripted_world_files(), call=st.sampled_from([1, 7, 60]))
def test_one_call_through_the_edits_equals_calls_split_at_them(data, call):
    """One call through scripted wall edits ends as a run in short calls does, events and all."""
    from situated.batch import _kernel as k
    from situated.world import Pose

    starts = [(0, 0, 90), (40, 10, 0), (90, 30, 200), (10, 60, 300), (-30, -20, 45)]
    batches = []
    for _ in range(2):
        sc = parse_scenario(data, "drawn")
        specs = [RobotSpec(sc.plan, start=Pose(*s), max_ticks=TICKS) for s in starts]
        batches.append(Batch(sc.world, specs, sc.script))
    whole, split = batches
    one = list(whole.run(TICKS))
    parts = []
    while split.tick < TICKS and split.active.any():
        parts.extend(split.run(min(call, TICKS - split.tick)))
    stop = max(int(split.end_tick.max()), 1) if not split.active.any() else TICKS
    assert [e for e in one if e.tick <= stop] == [e for e in parts if e.tick <= stop]
    assert np.array_equal(whole._fst, split._fst)
    assert np.array_equal(whole._ist[:, : k.STOP_TICK], split._ist[:, : k.STOP_TICK])


def test_batch_reports_scripted_edits_on_their_ticks():
    """Each tick with scripted events is a WORLD_EDITED event of the batch, at that tick."""
    data = {
        "walls": [[[20, 0], [30, 20]]],
        "locations": {"a": [50, 10]},
        "plan": ["a"],
        "events": [
            {"at": 5, "add_wall": {"id": "door", "wall": [[40, -5], [40, 25]]}},
            {"every": 10, "from": 20, "until": 40, "move_wall": {"id": "wall-0", "to": [[20, 0], [31, 20]]}},
        ],
    }
    sc = parse_scenario(data, "w")
    events = Batch(sc.world, [RobotSpec(sc.plan)], sc.script).run(100)
    assert [e.tick for e in events.of(EventKind.WORLD_EDITED)] == [5, 20, 30, 40]


def test_grid_patches_survive_rebuilds():
    """A wall moved back and forth hundreds of times leaves the batch where a fresh batch gets to."""
    data = {
        "walls": [[[20, 0], [30, 20]], [[70, -5], [70, 25]]],
        "locations": {"a": [100, 10], "b": [0, 50]},
        "plan": ["a", "b", "a", "b"],
        "events": [
            {"every": 2, "move_wall": {"id": "wall-1", "to": [[71, -5], [71, 25]]}},
            {"every": 2, "from": 2, "move_wall": {"id": "wall-1", "to": [[70, -5], [70, 25]]}},
        ],
    }
    sc = parse_scenario(data, "w")
    _, poses, _ = reference(parse_scenario(data, "w"))
    batch = Batch(sc.world, [RobotSpec(sc.plan, max_ticks=TICKS)], sc.script)
    got = []
    for _ in poses:
        got.append((float(batch.x[0]), float(batch.y[0])))
        batch.run(1)
    assert got[1:] == [(x, y) for x, y, _ in poses[1:]]


@_slow
@given(
    data=scripted_world_files(),
    seed=st.integers(0, 2**16),
    max_steps=st.integers(3, 80),
    n=st.integers(1, 4),
)
def test_vector_env_matches_single_envs(data, seed, max_steps, n):
    """Each native vector sub-env, reset at its own ticks, steps as a single env in its own scripted world."""
    from situated.gym._env import observe

    sc = parse_scenario(data, "drawn")
    vec = DeliveryVectorEnv(n, sc.world, script=sc.script, body=sc.body, max_steps=max_steps)
    names = vec._timeline.names if vec._timeline is not None else tuple(sorted(sc.world.locations))
    singles = []
    for _ in range(n):
        own = parse_scenario(data, "drawn")
        singles.append(DeliveryEnv(own.world, script=own.script, body=own.body, max_steps=max_steps))

    def restart(i):
        env = singles[i]
        env.reset(seed=0)
        if vec._timeline is not None:
            env._goal_name = names[int(vec._goal_of[i])]
        else:  # no events: the goal the vector env drew, by its position
            at = tuple(vec._goal[i].tolist())
            places = env.world.locations
            env._goal_name = next(m for m in names if (places[m].x, places[m].y) == at)
        env.goal = env.world.locations[env._goal_name]
        p = env.body.sense()
        env._dist = math.hypot(env.goal.x - p.x, env.goal.y - p.y)
        return observe(p, env.goal)

    obs, _ = vec.reset(seed=seed)
    assert all(np.array_equal(obs[i, :4], restart(i)[:4]) for i in range(n))
    rng = np.random.default_rng(seed)
    ended = np.zeros(n, dtype=bool)
    for _ in range(TICKS):
        actions = rng.integers(0, 3, n)
        obs, reward, terminated, truncated, _ = vec.step(actions)
        for i in range(n):
            if ended[i]:
                first = restart(i)
                assert np.array_equal(obs[i, :4], first[:4]) and reward[i] == 0
                assert np.allclose(obs[i, 4:], first[4:], rtol=1e-6, atol=1e-5)
                continue
            o, r, term, trunc, _ = singles[i].step(np.int64(actions[i]))
            # The pose exactly; the goal's bearing and distance, and the reward, to within the rounding
            # of the C library's hypot and atan2 (numba's) against CPython's own.
            assert np.array_equal(obs[i, :4], o[:4])
            assert np.allclose(obs[i, 4:], o[4:], rtol=1e-6, atol=1e-5) and abs(reward[i] - r) < 1e-9
            assert (bool(terminated[i]), bool(terminated[i] or truncated[i])) == (term, term or trunc)
        ended = terminated | truncated


def test_shipped_scenarios_run_as_documented():
    """The three shipped scenarios end as their docs page says."""
    moving = Runner(_robot("moving_target"))
    assert moving.run(2000, plan_finished).report.done
    closing = _robot("closing_wall")
    runner = Runner(closing)
    runner.run(2000, plan_finished)
    assert runner.body.crashed is False and runner.report.done
    trap = Runner(_robot("trap_closing"))
    trap.run(2000, plan_finished)
    assert trap.body.crashed


def _robot(name: str):
    sc = load_scenario(name)
    return delivery_robot(sc.world, sc.plan, body=sc.body, middle=sc.middle, script=sc.script)


BAD = [
    ({"at": 3, "move_wall": {"id": "wall-0", "to": [[1, 2]]}}, "events.1.move_wall.to.1: field required"),
    (
        {"at": 3, "move_wall": {"id": "nope", "to": [[1, 2], [3, 4]]}},
        "events.1.move_wall.id: unknown wall 'nope'",
    ),
    ({"every": 3, "remove_wall": {"id": "wall-0"}}, "events.1: expected at: for remove_wall"),
    ({"at": 0, "remove_wall": {"id": "wall-0"}}, "events.1.at: input should be greater than or equal to 1"),
    ({"at": 3}, "events.1: expected exactly one of add_wall"),
    (
        {"at": 3, "remove_wall": {"id": "wall-0"}, "remove_location": {"name": "a"}},
        "events.1: expected exactly one",
    ),
    (
        {"from": 3, "every": 2, "until": 1, "move_location": {"name": "a", "to": [1, 1]}},
        "events.1: expected until:",
    ),
    (
        {"at": 3, "add_wall": {"id": "wall-0", "wall": [[0, 0], [1, 0]]}},
        "events.1.add_wall.id: there is already a wall",
    ),
    (
        {"at": 3, "add_location": {"name": "a", "position": [1, 1]}},
        "events.1.add_location.name: there is already",
    ),
    ({"at": 3, "remove_obstacle": {"name": "box"}}, "events.1.remove_obstacle.name: unknown obstacle 'box'"),
    (
        {"at": 3, "move_location": {"name": "a", "to": [1, 2e6]}},
        "events.1.move_location.to.1: input should be less",
    ),
    (
        {"at": 3, "follow": {"name": "a", "path": [], "speed": 1}},
        "events.1.follow.path: list should have at least 1",
    ),
    (
        {"at": 3, "follow": {"name": "a", "path": [[0, 0]], "speed": -1}},
        "events.1.follow.speed: input should be greater",
    ),
    (
        {"at": 3, "move_wall": {"id": "wall-0", "to": [[0, 0], [1, 1]], "extra": 1}},
        "events.1.move_wall.extra: extra",
    ),
    ({"at": 1.5, "remove_location": {"name": "a"}}, "events.1.at: input should be a valid integer"),
    (
        {"at": 2, "remove_location": {"name": "a"}},
        "events.1.remove_location.name: events.0 moves 'a' after events.1 removes it at tick 2",
    ),
]


@pytest.mark.parametrize(("event", "expected"), BAD)
def test_bad_event_is_one_line_naming_index_and_key(tmp_path, capsys, event, expected):
    """A bad event is refused in one line naming the file, the event's index and key; exit status 2."""
    path = tmp_path / "w.yaml"
    timing = {"every": 1} if "moves 'a'" in expected else {"at": 1}
    first = {**timing, "move_location": {"name": "a", "to": [2, 2]}}
    data = {"walls": [[[10, 10], [11, 11]]], "locations": {"a": [1, 1]}, "events": [first, event]}
    path.write_text(yaml.safe_dump(data))
    code = main(["run", str(path), "--no-plot"])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2 and not out
    assert len(lines) == 1 and "Traceback" not in err
    assert f"{path}: {expected}" in lines[0]


def test_a_repeated_event_never_grows_the_world():
    """A move repeated for thousands of ticks leaves as many walls and locations as it found."""
    data = {
        "walls": [[[0, 0], [1, 1]]],
        "locations": {"a": [5, 5]},
        "events": [
            {"every": 1, "move_wall": {"id": "wall-0", "to": [[2, 2], [3, 3]]}},
            {"follow": {"name": "a", "path": [[0, 0], [10, 0]], "speed": 0.7, "back_and_forth": True}},
        ],
    }
    sc = parse_scenario(data, "w")
    player = ScriptPlayer(sc.world, sc.script)
    player.reset()
    for t in range(2, 5000):
        player.advance(t)
    assert len(sc.world.walls) == 1 and len(sc.world.locations) == 1
    assert 0.0 <= sc.world.locations["a"].x <= 10.0


@pytest.mark.parametrize("name", ["moving_target", "closing_wall", "trap_closing"])
def test_sweep_episode_plays_the_events(name):
    """A sweep's episode in a scripted world ends on the single-robot run's tick, with its outcome."""
    from situated.sweep._run import run_task
    from situated.sweep._spec import Episode

    runner, _, _ = reference(load_scenario(name))
    (row,) = run_task([Episode(name, None, (), 0, 0.0, TICKS)])
    assert row["error"] is None
    assert row["ticks"] == runner.tick and row["crashed"] == runner.body.crashed


def test_experiment_robot_with_noise_plays_the_events():
    """The experiments' robots (noisy or not) play a world's events, on the same ticks as the plain robot."""
    from situated.delivery.agents import Agent, agent_robot
    from situated.delivery.noise import NoiseConfig

    _, poses, _ = reference(load_scenario("closing_wall"))
    for noise in (None, NoiseConfig()):
        sc = load_scenario("closing_wall")
        runner = Runner(agent_robot(Agent.REACTIVE, sc.world, sc.plan, noise=noise, script=sc.script))
        runner.run(TICKS, plan_finished)
        assert [(p.x, p.y, p.compass) for p in runner.boundary("body").percepts.data] == poses


@given(
    path=st.lists(st.builds(Point, coords, coords), min_size=1, max_size=6),
    speed=st.floats(0, 5),
    back=st.booleans(),
    ticks=st.integers(0, 10**6),
)
def test_a_moving_target_moves_at_most_its_speed_along_its_path(path, speed, back, ticks):
    """A location following a path moves at most ``speed`` a tick and stays within the path's box."""
    f = FollowPath("a", tuple(path), speed, back)
    p, q = f.position(ticks), f.position(ticks + 1)
    assert math.hypot(q.x - p.x, q.y - p.y) <= speed * (1 + 1e-9) + 1e-9
    xs, ys = [c.x for c in path], [c.y for c in path]
    assert min(xs) - 1e-9 <= p.x <= max(xs) + 1e-9 and min(ys) - 1e-9 <= p.y <= max(ys) + 1e-9
    assert f.position(0) == path[0]


@pytest.mark.parametrize("name", ["moving_target", "closing_wall", "trap_closing"])
def test_scripted_runs_repeat_bit_for_bit(tmp_path, capsys, name):
    """Two `situated run --trace` of a scripted world write the same trace, byte for byte."""
    traces = []
    for i in range(2):
        path = tmp_path / f"run{i}.csv"
        assert main(["run", name, "--no-plot", "--json", "--trace", str(path)]) == 0
        traces.append(path.read_bytes())
    capsys.readouterr()
    assert traces[0] == traces[1] and len(traces[0]) > 1000


@pytest.mark.parametrize("name", ["moving_target", "closing_wall", "trap_closing"])
def test_sync_vector_env_matches_python(name):
    """SyncVectorEnv over the env, each sub-env with its own scripted world, follows the Python run."""
    import gymnasium

    _, poses, commands = reference(load_scenario(name))
    envs = gymnasium.vector.SyncVectorEnv([lambda: DeliveryEnv(name, max_steps=10**6)] * 2)
    envs.reset(seed=1)
    for t, c in enumerate(commands):
        for env in envs.envs:
            body = env.unwrapped.body
            assert (body.x, body.y, body.heading) == poses[t]
        _, _, terminated, _, _ = envs.step(np.full(2, ACTIONS.index(c)))
        if terminated.any():
            break
    envs.close()


@settings(max_examples=40, deadline=None)
@given(data=scripted_world_files(), ticks=st.integers(1, 150))
def test_patched_wall_index_equals_a_fresh_one(data, ticks):
    """After scripted edits the batch's patched cells list the walls a fresh index of the same grid lists."""
    from situated.batch import _kernel as k

    sc = parse_scenario(data, "drawn")
    batch = Batch(sc.world, [RobotSpec(sc.plan, max_ticks=10**6)], sc.script)
    batch.run(ticks)
    idx = batch._index[0]
    ox, oy, cell, nx, ny = idx.grid
    if not nx:
        return
    move, whisker = idx.move, idx.whisker
    segs = np.asarray([(s.start.x, s.start.y, s.end.x, s.end.y) for s in sc.world.walls.values()])
    fresh, rows, _ = k.build_grid(
        segs.reshape(-1, 4), max(move, whisker) * 1.01 + 1e-6, move * 1.01 + 1e-6, cell, ox, oy, nx, ny
    )
    cells, walls = batch._cells, batch._walls
    for c in range(nx * ny + 1):
        lo, near, hi = cells[c, :3]
        flo, fnear, fhi = fresh[c]
        assert sorted(map(tuple, walls[lo:near, :4].tolist())) == sorted(
            map(tuple, rows[flo:fnear, :4].tolist())
        )
        assert sorted(map(tuple, walls[lo:hi, :4].tolist())) == sorted(map(tuple, rows[flo:fhi, :4].tolist()))
