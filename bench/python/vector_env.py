"""Throughput of skyloop.VectorEnv: env-steps a second at 1 kHz physics (one physics tick an env
step, thrust-and-torque actions, the default wind and no sensors unless --sensors), for batches
of 1, 64, 1024 and 4096 envs, with the per-step cost split into physics, wind, sensors (the new
tick's states, sensors and references), control, the rest of the Rust step (rewards,
observations, resets) and Python (VectorEnv.step around the Rust batch's step).

    python bench/python/vector_env.py [--seconds 3] [--threads N] [--sizes 1,64,1024,4096]

Each size runs warm-up, then --seconds of steps timed one by one; the table gives the step's
wall-time distribution and the throughput. The split is per env-step, in CPU time summed over
the threads (with two threads a step's parts add up to about twice its wall time).
"""

import argparse
import os
import time

import numpy as np

import skyloop


def run(n, seconds, threads, overrides):
    env = skyloop.VectorEnv(
        n,
        overrides=["train.action_rate_hz=1000", "train.episode_s=10", *overrides],
        threads=threads,
        copy=False,
    )
    env.reset(seed=1)
    actions = np.zeros(env.action_space.shape, np.float32)
    b = env.batch
    obs, rew, term, trunc = (np.zeros_like(a) for a in (env._obs, env._reward, env._terminated, env._truncated))
    # Warm-up: threads started, caches and branch predictors on the loop.
    for _ in range(50):
        env.step(actions)
    before = b.timing()
    walls = []
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        t = time.perf_counter()
        env.step(actions)
        walls.append(time.perf_counter() - t)
    after = b.timing()
    # The Rust batch's step alone, without VectorEnv around it: Python's share is the difference.
    rust = []
    for _ in range(min(len(walls), 2000)):
        t = time.perf_counter()
        b.step(actions, obs, rew, term, trunc)
        rust.append(time.perf_counter() - t)
    walls = np.array(walls)
    steps = len(walls)
    per = {k: (after[k] - before[k]) / (steps * n) for k in after}
    python = max(np.median(walls) - np.median(rust), 0.0) / n
    return {
        "envs": n,
        "steps_per_s": n * steps / walls.sum(),
        "p50": np.percentile(walls, 50),
        "p99": np.percentile(walls, 99),
        "p999": np.percentile(walls, 99.9),
        "max": walls.max(),
        "split_ns": {**{k: v * 1e9 for k, v in per.items()}, "python": python * 1e9},
    }


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--sizes", default="1,64,1024,4096")
    p.add_argument("--sensors", action="store_true", help="the gnss-imu sensor stage on")
    a = p.parse_args()
    overrides = ["sensors.preset=gnss-imu"] if a.sensors else []
    print(f"threads {a.threads}, {a.seconds} s a size{', gnss-imu sensors' if a.sensors else ''}")
    print(
        "| envs | env-steps/s | step p50 | p99 | p99.9 | max | ns an env-step: physics | wind | sensors | control | rest | Python |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n in map(int, a.sizes.split(",")):
        r = run(n, a.seconds, a.threads, overrides)
        s = r["split_ns"]
        us = lambda x: f"{x * 1e6:.0f} µs"  # noqa: E731
        print(
            f"| {n} | {r['steps_per_s']:,.0f} | {us(r['p50'])} | {us(r['p99'])} | {us(r['p999'])} | {us(r['max'])} "
            f"| {s['physics']:.0f} | {s['wind']:.0f} | {s['sensors']:.0f} | {s['control']:.0f} | {s['observe']:.0f} | {s['python']:.0f} |"
        )


if __name__ == "__main__":
    main()
