"""Train a hover policy on skyloop's training ground, on CPU, in about a minute.

The policy is linear with a tanh, a = tanh(W o + b), on the observation of docs/training.md
(position and velocity error, attitude matrix, body rate); it chooses an attitude and thrust
setpoint (``train.action = "attitude"``) that skyloop's own attitude law flies. It is trained by
an evolution strategy in numpy (antithetic Gaussian perturbations, centred ranks; Salimans et
al., 2017), each generation one batch of episodes: every env flies one perturbation from a
random start to a random target in light turbulence.

    python train_hover.py --out policy.npz            # train, then save W and b
    python train_hover.py --generations 8 --check     # short run: JSON of returns, for tests

(Python 3.11 or later: it reads hover.toml with tomllib.)

It then flies the policy in the env on hover.toml's flight and prints its RMS; policy_position.py
flies the saved policy as a graph's position node on the same flight, in lockstep
(launch/policy.toml) and over the emulated HIL link (launch/hil-policy.toml).
"""

import argparse
import json
import time
import tomllib
from pathlib import Path

import numpy as np

import skyloop

# The task and the flight it is shown on (hover.toml): the same file configures the graphs
# that fly the policy (launch/policy.toml, launch/hil-policy.toml).
CONFIG = Path(__file__).with_name("hover.toml")


def act(theta, obs):
    """Actions of the linear policy `theta` = (W, b) for a batch of observations."""
    w, b = theta
    return np.tanh(obs @ w.T + b).astype(np.float32)


def returns(env, policies, seed):
    """The return of each env's episode, env i flying `policies(i, obs)`; an episode that ended
    adds nothing after its end."""
    obs, _ = env.reset(seed=seed)
    total = np.zeros(env.num_envs)
    alive = np.ones(env.num_envs, bool)
    for _ in range(env.batch.episode_steps):
        obs, reward, terminated, truncated, _ = env.step(policies(obs))
        total += np.where(alive, reward, 0.0)
        alive &= ~(terminated | truncated)
        if not alive.any():
            break
    return total


def train(generations, pairs, seed, sigma=0.05, lr=0.03, log=print):
    rng = np.random.default_rng(seed)
    env = skyloop.VectorEnv(2 * pairs, config=CONFIG, autoreset_mode="Disabled")
    n_obs, n_act = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    theta = np.zeros(n_act * n_obs + n_act)
    split = lambda t: (t[: n_act * n_obs].reshape(n_act, n_obs), t[n_act * n_obs :])  # noqa: E731
    for g in range(generations):
        eps = rng.standard_normal((pairs, theta.size))
        # Env 2k flies θ + σε_k, env 2k+1 θ − σε_k.
        candidates = np.repeat(theta[None], 2 * pairs, 0)
        candidates[0::2] += sigma * eps
        candidates[1::2] -= sigma * eps
        ws = np.stack([split(c)[0] for c in candidates])
        bs = np.stack([split(c)[1] for c in candidates])
        # Both of a pair fly the same episode (start, target, wind): their difference is the
        # perturbation's alone.
        r = returns(
            env,
            lambda obs: np.tanh(np.einsum("nij,nj->ni", ws, obs) + bs).astype(np.float32),
            seed=list(np.repeat(seed + 1000 * (g + 1) + np.arange(pairs), 2)),
        )
        ranks = np.empty(r.size)
        ranks[np.argsort(r)] = np.arange(r.size)
        shaped = ranks / (r.size - 1) - 0.5
        theta += lr / (pairs * sigma) * ((shaped[0::2] - shaped[1::2]) @ eps)
        log(f"generation {g + 1}/{generations}: mean return {r.mean():.3f}, best {r.max():.3f}")
    return split(theta)


def evaluate(theta, envs=64, seed=123):
    """Mean return over `envs` episodes of `theta`, or of uniformly random actions if None."""
    env = skyloop.VectorEnv(envs, config=CONFIG, autoreset_mode="Disabled")
    rng = np.random.default_rng(seed)
    if theta is None:
        policy = lambda obs: rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)  # noqa: E731
    else:
        policy = lambda obs: act(theta, obs)  # noqa: E731
    return float(returns(env, policy, seed).mean())


def fly(theta):
    """The flight of hover.toml's scenario (the mission from the scenario's start, for its
    duration, seeded as a run is) in the env: its RMS and final state, as `skyloop run`'s
    summary gives them for the same flight in the graph."""
    duration = tomllib.loads(CONFIG.read_text())["scenario"]["duration_s"]
    env = skyloop.VectorEnv(
        1,
        config=CONFIG,
        overrides=["train.targets=mission", f"train.episode_s={duration}"],
        autoreset_mode="Disabled",
    )
    obs, _ = env.reset()
    for _ in range(env.batch.episode_steps):
        obs, _, terminated, truncated, _ = env.step(act(theta, obs))
        if terminated[0] or truncated[0]:
            break
    return {"rms": env.batch.rms(0), "final_state_hash": env.batch.state_hash(0)}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--generations", type=int, default=60)
    p.add_argument("--pairs", type=int, default=64, help="antithetic pairs a generation")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", help="where to save the policy (numpy .npz: W, b)")
    p.add_argument("--check", action="store_true", help="print the returns as JSON, no log")
    a = p.parse_args()
    started = time.monotonic()
    theta = train(a.generations, a.pairs, a.seed, log=(lambda _: None) if a.check else print)
    result = {
        "random": evaluate(None),
        "zero": evaluate((np.zeros_like(theta[0]), np.zeros_like(theta[1]))),
        "trained": evaluate(theta),
        "flight": fly(theta),
        "seconds": time.monotonic() - started,
    }
    if a.out:
        np.savez(a.out, W=theta[0], b=theta[1])
    print(json.dumps(result) if a.check else f"returns: {result}")


if __name__ == "__main__":
    main()
