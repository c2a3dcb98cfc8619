"""The Gymnasium and PettingZoo environments."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import situated.gym  # noqa: F401 - registers the environments
from situated import Point
from situated.gym import DeliveryEnv, DeliveryGoalEnv, DeliveryParallelEnv, DeliveryVectorEnv
from situated.gym._env import observe


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("env_id", ["situated/Delivery-v0", "situated/DeliveryGoal-v0"])
@pytest.mark.parametrize("world", [None, "default"])
def test_check_env_passes(env_id, world):
    """Both registered environments pass Gymnasium's checker, on generated and shipped worlds."""
    check_env(gym.make(env_id, world=world).unwrapped)


def test_reset_seed_reproduces_the_episode():
    """The same seed draws the same world and goal, and the same actions give the same observations."""
    a, b = DeliveryEnv(), DeliveryEnv()
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    assert (oa == ob).all() and len(a.world.walls) == len(b.world.walls)
    for action in [0, 1, 2, 1, 1, 0]:
        assert (a.step(action)[0] == b.step(action)[0]).all()


def test_rgb_array_render_is_an_image():
    """rgb_array rendering gives an RGB uint8 image with something drawn on it."""
    env = DeliveryEnv("default", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert (
        frame is not None and frame.shape == (256, 256, 3) and frame.dtype == np.uint8 and (frame < 255).any()
    )


def test_goal_env_reaches_a_goal_given_as_action():
    """Sending the task's goal as the action lets the middle layer take the robot there."""
    env = DeliveryGoalEnv("default", max_steps=200)
    env.reset(seed=1)
    goal = np.array([env.goal.x, env.goal.y], dtype=np.float32)
    for _ in range(200):
        _, _, terminated, truncated, info = env.step(goal)
        if terminated or truncated:
            break
    assert info["arrived"]


def test_vector_env_matches_single_env():
    """The native vector env gives the single env's observations for the same goal and actions."""
    vec = DeliveryVectorEnv(3, "default")
    vec.reset(seed=0)
    single = DeliveryEnv("default")
    single.reset(seed=0)
    single.goal = type(single.goal)(*vec._goal[1])
    single._dist = float(np.hypot(*(vec._goal[1] - vec._pose[1, :2])))
    rng = np.random.default_rng(0)
    for _ in range(60):
        actions = rng.integers(0, 3, size=3)
        obs, reward, term, _, _ = vec.step(actions)
        sobs, sreward, sterm, _, _ = single.step(actions[1])
        assert np.allclose(obs[1], sobs, atol=1e-5) and abs(reward[1] - sreward) < 1e-6 and term[1] == sterm
        if sterm:
            break


def _same_goal(single: DeliveryEnv, vec: DeliveryVectorEnv, i: int) -> np.ndarray:
    """Give ``single`` sub-environment ``i``'s goal (they draw goals differently); return its observation."""
    single.goal = Point(*(float(v) for v in vec._goal[i]))
    p = single.body.sense()
    single._dist = math.hypot(single.goal.x - p.x, single.goal.y - p.y)
    return observe(p, single.goal)


@pytest.mark.parametrize(
    ("num_envs", "max_steps", "arrive_within"),
    [(1, 5, 3.0), (4, 30, 3.0), (7, 120, 3.0), (3, 1, 1e3), (5, 4, 40.0)],
)
def test_single_and_vector_envs_agree_step_for_step(num_envs, max_steps, arrive_within):
    """Each sub-environment of the vector env is the single env, step for step, truncations and resets too.

    With ``arrive_within`` large every episode ends on its first step, which is also
    its last when ``max_steps`` is 1: it is terminated there, not truncated, in both.
    """
    ended = {"terminated": 0, "truncated": 0}
    for seed in range(4):
        vec = DeliveryVectorEnv(num_envs, "default", max_steps=max_steps, arrive_within=arrive_within)
        first, _ = vec.reset(seed=seed)
        singles = [DeliveryEnv("default", max_steps=max_steps, arrive_within=arrive_within) for _ in first]
        restart = [False] * num_envs
        for i, single in enumerate(singles):
            single.reset(seed=seed)
            assert np.allclose(first[i], _same_goal(single, vec, i), atol=1e-5)
        rng = np.random.default_rng(seed)
        for _ in range(3 * max_steps + 10):
            actions = rng.integers(0, 3, size=num_envs)
            obs, reward, term, trunc, _ = vec.step(actions)
            for i, single in enumerate(singles):
                if restart[i]:  # the vector env's autoreset step: the new episode's first observation
                    single.reset()
                    sobs, sreward, sterm, strunc = _same_goal(single, vec, i), 0.0, False, False
                else:
                    sobs, sreward, sterm, strunc, _ = single.step(actions[i])
                assert np.allclose(obs[i], sobs, atol=1e-5) and abs(reward[i] - sreward) < 1e-6
                assert (bool(term[i]), bool(trunc[i])) == (sterm, strunc)
                assert not (sterm and strunc)
                ended["terminated"] += sterm
                ended["truncated"] += strunc
                restart[i] = sterm or strunc
    if arrive_within < 1e3:
        assert ended["truncated"] > 0
    else:
        assert ended["terminated"] > 0 and ended["truncated"] == 0


def _vector_run(vec: DeliveryVectorEnv, steps: int) -> list[np.ndarray]:
    """All the vector env returns over ``steps`` random steps after a seeded reset, and a second reset."""
    rng = np.random.default_rng(7)
    out = [vec.reset(seed=3)[0]]
    for t in range(steps):
        obs, reward, term, trunc, _ = vec.step(rng.integers(0, 3, size=vec.num_envs))
        out += [obs, reward, term, trunc]
        if t == steps // 2:
            out.append(vec.reset(seed=4)[0])
    return out


def test_vector_env_serial_and_parallel_kernels_agree(monkeypatch):
    """The serial step (restarts in the kernel) and the threaded one (start_envs first) agree bit for bit."""
    import situated.gym._vector as vector_module

    serial = _vector_run(DeliveryVectorEnv(70, "default", max_steps=9), 120)
    monkeypatch.setattr(vector_module, "PARALLEL_ENVS", 64)
    threaded = _vector_run(DeliveryVectorEnv(70, "default", max_steps=9), 120)
    assert len(serial) == len(threaded)
    assert all(np.array_equal(a, b) for a, b in zip(serial, threaded, strict=True))
    again = _vector_run(DeliveryVectorEnv(70, "default", max_steps=9), 120)
    assert all(np.array_equal(a, b) for a, b in zip(threaded, again, strict=True))


def test_vector_env_restarts_at_the_worlds_current_start():
    """A start pose set on the world after the env was made is where its sub-environments restart."""
    vec = DeliveryVectorEnv(2, "default", max_steps=1)
    vec.reset(seed=0)
    start = vec.world.start
    vec.world.start = type(start)(start.x + 1.0, start.y, start.heading)
    vec.step(np.ones(2, dtype=np.int64))
    obs, reward, _, _, _ = vec.step(np.ones(2, dtype=np.int64))
    assert (reward == 0).all() and np.allclose(obs[:, 1], start.x + 1.0)


def test_vector_env_from_make_vec():
    """make_vec with the vector entry point builds the native env, which autoresets at the next step."""
    vec = gym.make_vec(
        "situated/Delivery-v0", num_envs=2, vectorization_mode="vector_entry_point", max_steps=5
    )
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (2, 6)
    for _ in range(5):
        _, _, _, truncated, _ = vec.step(np.ones(2, dtype=np.int64))
    assert truncated.all()
    _, reward, _, _, _ = vec.step(np.ones(2, dtype=np.int64))
    assert (reward == 0).all()


def test_parallel_env_passes_api_test():
    """The PettingZoo env passes parallel_api_test."""
    parallel_api_test(DeliveryParallelEnv(3), num_cycles=100)


def test_whisker_feels_another_robot():
    """A robot standing in front of another's whisker turns that whisker on."""
    env = DeliveryParallelEnv(2)
    env.reset(seed=0)
    ahead = env._bodies["robot_1"]
    behind = env._bodies["robot_0"]
    ahead.x, ahead.y = behind.x + 2.5, behind.y + 3.0
    assert env._obs("robot_0")[0] == 1.0
    ahead.x, ahead.y = behind.x - 20, behind.y
    assert env._obs("robot_0")[0] == 0.0


def test_human_render_runs_headless():
    """With matplotlib's off-screen backend, human rendering draws each frame into its figure, then closes."""
    import matplotlib.pyplot as plt

    plt.switch_backend("agg")
    env = DeliveryEnv("default", render_mode="human")
    env.reset(seed=0)
    for action in [1, 1, 0]:
        env.step(action)
    assert env.render() is None
    window = env._window
    assert window is not None and window.figure_open
    shown = np.asarray(plt.figure(window.title).axes[0].images[0].get_array())
    assert (shown == env.frame()).all()
    env.close()
    assert not window.figure_open


def test_rgb_array_frame_follows_the_robot():
    """An rgb_array frame draws walls, goal and robot, and changes as the robot moves."""
    env = DeliveryEnv("default", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(10):
        env.step(1)
    later = env.render()
    assert first is not None and later is not None
    colours = {tuple(c) for c in first.reshape(-1, 3).tolist()}
    assert {(40, 40, 40), (220, 120, 0), (30, 90, 220)} <= colours
    assert (first != later).any()


def test_vector_env_renders_a_frame_per_env():
    """The native vector env's rgb_array render gives one image per sub-environment, as SyncVectorEnv does."""
    vec = DeliveryVectorEnv(3, "default", render_mode="rgb_array")
    vec.reset(seed=0)
    vec.step(np.ones(3, dtype=np.int64))
    frames = vec.render()
    assert frames is not None and len(frames) == 3
    assert all(f.shape == (256, 256, 3) and f.dtype == np.uint8 for f in frames)
