"""The documented Gymnasium lines work as written, in a fresh interpreter, and the spaces keep their seeds."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import situated.gym
from situated.gym import DeliveryParallelEnv, DeliveryVectorEnv

ROOT = Path(__file__).resolve().parents[2]
BATCH_DOC = ROOT / "docs" / "batch.md"
README = ROOT / "README.md"

gym.register_envs(situated.gym)


def section(path: Path, heading: str) -> str:
    """The text under ``heading`` in ``path``, up to the next heading of its level or higher."""
    lines = path.read_text("utf-8").splitlines(keepends=True)
    level = len(heading.split(" ", maxsplit=1)[0])
    start = next(i for i, line in enumerate(lines) if line.startswith(heading))
    fenced = False
    for i in range(start + 1, len(lines)):
        fenced ^= lines[i].startswith("```")
        hashes = len(lines[i]) - len(lines[i].lstrip("#"))
        if not fenced and 0 < hashes <= level and lines[i][hashes : hashes + 1] == " ":
            return "".join(lines[start + 1 : i])
    return "".join(lines[start + 1 :])


def python_blocks(text: str) -> list[str]:
    """The ```python blocks of a Markdown text."""
    return re.findall(r"```python\n(.*?)```", text, re.DOTALL)


def fresh_python(code: str) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a new interpreter (nothing imported or registered beforehand)."""
    return subprocess.run(  # noqa: S603 - our own interpreter and documentation
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MPLBACKEND": "Agg"},
        check=False,
    )


GYM_BLOCKS = python_blocks(section(BATCH_DOC, "## Gymnasium and PettingZoo"))
README_BLOCKS = python_blocks(section(README, "## Many robots"))


def test_the_docs_show_registration_and_the_public_imports():
    """The Gymnasium docs show register_envs and import the vector and PettingZoo envs from situated.gym."""
    text = "\n".join(GYM_BLOCKS)
    assert "gym.register_envs(situated.gym)" in text
    assert (
        "from situated.gym import" in text and "DeliveryVectorEnv" in text and "DeliveryParallelEnv" in text
    )
    assert "situated.gym._" not in section(BATCH_DOC, "## Gymnasium and PettingZoo")
    assert any("gym.register_envs(situated.gym)" in b for b in README_BLOCKS)


@pytest.mark.parametrize("code", GYM_BLOCKS + README_BLOCKS)
def test_documented_gym_code_runs_in_a_fresh_interpreter(code):
    """Each Python block of the Gymnasium docs and the README's "Many robots" runs in a new process."""
    done = fresh_python(code)
    assert done.returncode == 0, done.stderr


def test_make_needs_the_module_imported():
    """Without importing situated.gym the id is unknown (the docs must show the import); module:id works."""
    without = fresh_python("import gymnasium as gym\ngym.make('situated/Delivery-v0')")
    assert without.returncode != 0 and "NamespaceNotFound" in without.stderr
    module_form = fresh_python(
        "import gymnasium as gym\ngym.make('situated.gym:situated/Delivery-v0').reset(seed=0)"
    )
    assert module_form.returncode == 0, module_form.stderr


def test_no_dead_plugin_entry_point():
    """pyproject.toml declares no gymnasium.envs entry point: Gymnasium 1.x never reads one."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]
    assert "gymnasium.envs" not in project.get("entry-points", {})


def _samples(env: gym.Env, seeds: list[int | None]) -> list[np.ndarray]:
    """Samples of a seeded action space across resets with ``seeds``."""
    env.action_space.seed(0)
    out = []
    for s in seeds:
        env.reset(seed=s)
        out += [np.asarray(env.action_space.sample()) for _ in range(3)]
    return out


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("env_id", ["situated/Delivery-v0", "situated/DeliveryGoal-v0"])
@pytest.mark.parametrize("world", [None, "default"])
@pytest.mark.parametrize("seeds", [[0, 1, 2, 3], [5, None, None, 9], [None, None, None]])
def test_a_seeded_action_space_samples_the_same_across_resets(env_id, world, seeds):
    """action_space.seed(0) then sample() repeats over several resets, seeded or not, in two separate envs."""
    a, b = gym.make(env_id, world=world), gym.make(env_id, world=world)
    assert all(np.array_equal(x, y) for x, y in zip(_samples(a, seeds), _samples(b, seeds), strict=True))


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("env_id", ["situated/Delivery-v0", "situated/DeliveryGoal-v0"])
@pytest.mark.parametrize("world", [None, "default"])
def test_spaces_are_the_same_objects_after_every_reset(env_id, world):
    """No reset replaces an env's spaces, and a goal action may span every generated world."""
    env = gym.make(env_id, world=world).unwrapped
    spaces = (env.action_space, env.observation_space)
    for seed in range(6):
        env.reset(seed=seed)
        assert (env.action_space, env.observation_space) == spaces
        assert all(x is y for x, y in zip((env.action_space, env.observation_space), spaces, strict=True))
        if env_id.endswith("Goal-v0"):
            x0, y0, x1, y1 = env.bounds
            assert np.array_equal(env.action_space.low, np.array([x0, y0], dtype=np.float32))
            assert np.array_equal(env.action_space.high, np.array([x1, y1], dtype=np.float32))


def test_vector_and_parallel_spaces_are_kept_and_seeded():
    """The vector and PettingZoo envs keep their spaces across resets, so their seeded samples repeat too."""
    runs = []
    for _ in range(2):
        vec = DeliveryVectorEnv(4, "default")
        par = DeliveryParallelEnv(3)
        vec.action_space.seed(0)
        par.action_space("robot_0").seed(0)
        spaces = (vec.action_space, par.action_space("robot_0"))
        out = []
        for seed in [0, None, 3]:
            vec.reset(seed=seed)
            par.reset(seed=seed)
            assert spaces == (vec.action_space, par.action_space("robot_0"))
            out += [vec.action_space.sample().tolist(), par.action_space("robot_0").sample()]
        runs.append(out)
    assert runs[0] == runs[1]


def test_parallel_env_unseeded_resets_follow_the_seeded_one():
    """reset(seed=s) then reset() draws the same goals in two envs, as Gymnasium's reset does."""

    def goals(env: DeliveryParallelEnv) -> list[object]:
        out: list[object] = []
        for seed in [1, None, None, None]:
            env.reset(seed=seed)
            out.append(sorted((a, g.x, g.y) for a, g in env._goals.items()))
        return out

    assert goals(DeliveryParallelEnv(4)) == goals(DeliveryParallelEnv(4))


BLOCKER = """\
import sys
class _Hide:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {hidden!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
sys.meta_path.insert(0, _Hide())
"""


@pytest.mark.parametrize(
    ("hidden", "name", "extra"),
    [
        ("numba", "DeliveryVectorEnv", "situated[gym,fast]"),
        ("pettingzoo", "DeliveryParallelEnv", "situated[gym]"),
    ],
)
def test_a_missing_extra_is_named(hidden, name, extra):
    """Without numba or PettingZoo, importing the env that needs it says which extra to install."""
    code = BLOCKER.format(hidden={hidden}) + (
        f"from situated.errors import SituatedError\n"
        f"try:\n    from situated.gym import {name}\n"
        f"except SituatedError as err:\n    print(err)\n"
    )
    done = fresh_python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"situated.gym.{name} needs {hidden}: pip install '{extra}'\n"
