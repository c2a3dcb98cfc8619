"""Steps per second of the native vector env against gymnasium.vector.SyncVectorEnv over DeliveryEnv.

Run: ``python benchmarks/bench_vector_env.py [--envs 1024] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

from situated.gym import DeliveryEnv, DeliveryVectorEnv


def steps_per_second(env: gym.vector.VectorEnv, n: int, steps: int, repeats: int) -> float:
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 3, size=(steps, n))
    rates = []
    for _ in range(repeats):
        env.reset(seed=0)
        start = time.perf_counter()
        for a in actions:
            env.step(a)
        rates.append(n * steps / (time.perf_counter() - start))
    return statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    native = DeliveryVectorEnv(args.envs, "default")
    native.reset(seed=0)
    native.step(np.ones(args.envs, dtype=np.int64))  # compile or load the kernel outside the timings
    fast = steps_per_second(native, args.envs, 300, args.repeats)
    sync = gym.vector.SyncVectorEnv([lambda: DeliveryEnv("default") for _ in range(64)])
    slow = steps_per_second(sync, 64, 100, args.repeats)
    print(f"native DeliveryVectorEnv ({args.envs} envs): {fast:>12,.0f} env-steps/s")
    print(f"SyncVectorEnv (64 DeliveryEnv):          {slow:>12,.0f} env-steps/s")
    print(f"ratio: {fast / slow:.0f}x")


if __name__ == "__main__":
    main()
