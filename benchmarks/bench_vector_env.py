"""Steps per second of the native vector env against gymnasium.vector.SyncVectorEnv over DeliveryEnv.

Run: ``python benchmarks/bench_vector_env.py [--envs 1024] [--repeats 5]``.

Both have ``--envs`` sub-environments in the default world and take the same
random actions (ending episodes reset as they go); the figures are env-steps
per second, medians over ``--repeats``. The kernel is compiled (or loaded from
numba's cache) before the clock starts. Native and Sync runs alternate, and the
ratio is the median of the pairs' ratios.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numpy as np

from situated.gym import DeliveryEnv, DeliveryVectorEnv


def steps_per_second(env: gym.vector.VectorEnv, n: int, steps: int) -> float:
    """Env-steps per second of ``steps`` steps of random actions after a seeded reset."""
    actions = np.random.default_rng(0).integers(0, 3, size=(steps, n))
    env.reset(seed=0)
    start = time.perf_counter()
    for a in actions:
        env.step(a)
    return n * steps / (time.perf_counter() - start)


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    native = DeliveryVectorEnv(args.envs, "default")
    native.reset(seed=0)
    native.step(np.ones(args.envs, dtype=np.int64))  # compile or load the kernel outside the timings
    sync = gym.vector.SyncVectorEnv([lambda: DeliveryEnv("default") for _ in range(args.envs)])
    # The two alternate, so that a change in the machine's load hits both alike.
    pairs = [
        (steps_per_second(native, args.envs, 1000), steps_per_second(sync, args.envs, 50))
        for _ in range(args.repeats)
    ]
    fast = statistics.median(f for f, _ in pairs)
    slow = statistics.median(s for _, s in pairs)
    ratio = statistics.median(f / s for f, s in pairs)
    print(f"native DeliveryVectorEnv ({args.envs} envs): {fast:>12,.0f} env-steps/s")
    print(f"SyncVectorEnv ({args.envs} DeliveryEnv):     {slow:>12,.0f} env-steps/s")
    print(f"ratio: {ratio:.0f}x (median of the {args.repeats} pairs' ratios)")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
