"""skyloop.VectorEnv held to Gymnasium's conventions and to its own promises (tests/training.rs).

    python vector_env.py api            spaces, shapes, dtypes, autoreset, reset_mask
    python vector_env.py determinism    the same seed and actions, the same bits, whatever the
                                        batch size and thread count
    python vector_env.py law LAW SECS   the law's residual env with zero actions on the mission:
                                        prints its final state hash (JSON) for skyloop sim's

Each check asserts; the last line printed is one JSON object.
"""

import json
import sys

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import skyloop


def api():
    n = 4
    # 5 steps an episode at the default 100 Hz.
    env = skyloop.VectorEnv(n, overrides=["train.episode_s=0.05"], threads=2)
    assert isinstance(env, gym.vector.VectorEnv)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.num_envs == n
    assert env.single_observation_space.shape == (18,)
    assert env.single_observation_space.dtype == np.float32
    assert env.single_action_space.shape == (4,)
    assert env.single_action_space.dtype == np.float32
    assert np.all(env.single_action_space.low == -1) and np.all(env.single_action_space.high == 1)
    assert env.observation_space.shape == (n, 18)
    assert env.action_space.shape == (n, 4)

    obs, info = env.reset(seed=3)
    assert isinstance(info, dict)
    assert obs.shape == (n, 18) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    # The attitude part is a rotation matrix; the body starts at rest.
    for row in obs:
        r = row[6:15].reshape(3, 3).astype(np.float64)
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-6), r
        assert np.all(row[3:6] == 0) and np.all(row[15:18] == 0)
    hover = np.zeros((n, 4), np.float32)
    for k in range(5):
        obs, reward, terminated, truncated, info = env.step(hover)
        assert obs.shape == (n, 18) and obs.dtype == np.float32
        assert reward.shape == (n,) and reward.dtype == np.float64
        assert terminated.dtype == np.bool_ and truncated.dtype == np.bool_
        assert not terminated.any()
        # At most dt · alive a step (0.01), less the distance to a target up to 1.5 m away.
        assert np.all(reward <= 0.01) and np.all(reward > 0.01 - 0.01 * 2.0), reward
        assert truncated.all() == (k == 4), (k, truncated)
    # NEXT_STEP: the step after the end begins a new episode, whatever its action.
    wild = np.ones((n, 4), np.float32)
    obs_after, reward, terminated, truncated, _ = env.step(wild)
    assert np.all(reward == 0) and not terminated.any() and not truncated.any()
    again = skyloop.VectorEnv(n, overrides=["train.episode_s=0.05"], threads=1)
    again.reset(seed=3)
    for _ in range(5):
        again.step(hover)
    obs_ignored, *_ = again.step(hover)
    assert np.array_equal(obs_after, obs_ignored), "the reset step's action was not ignored"
    assert np.all(obs_after[:, 3:6] == 0), "a new episode starts at rest"

    # DISABLED: only reset(options={"reset_mask": ...}) begins episodes, and only those masked.
    env = skyloop.VectorEnv(
        n, overrides=["train.episode_s=0.05"], autoreset_mode=AutoresetMode.DISABLED
    )
    assert env.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    env.reset(seed=5)
    for _ in range(5):
        obs, _, _, truncated, _ = env.step(hover)
    assert truncated.all()
    mask = np.array([True, False, True, False])
    fresh, _ = env.reset(options={"reset_mask": mask})
    assert np.array_equal(fresh[~mask], obs[~mask]), "unmasked envs were reset"
    assert np.all(fresh[mask][:, 3:6] == 0) and not np.array_equal(fresh[mask], obs[mask])

    # Bad input is refused with what was wrong, not a crash.
    for bad, words in [
        (np.zeros((n, 3), np.float32), "shape"),
        (np.full((n, 4), np.nan, np.float32), "finite"),
    ]:
        try:
            env.step(bad)
        except ValueError as e:
            assert words in str(e), e
        else:
            raise AssertionError(f"{words}: accepted")
    for overrides, words in [
        (["train.action_rate_hz=300"], "train.action_rate_hz"),
        (["train.law=nope"], "controller"),
        (["train.observe=measurement"], "sensors.preset"),
    ]:
        try:
            skyloop.VectorEnv(2, overrides=overrides)
        except ValueError as e:
            assert words in str(e), (overrides, e)
        else:
            raise AssertionError(f"{overrides}: accepted")
    return {"ok": True}


def rollout(n, threads, steps, overrides, seed=7):
    """Observations, rewards and endings of `n` envs on the actions of the first `n` of a
    fixed stream (one row per env, the same whatever `n`)."""
    env = skyloop.VectorEnv(n, overrides=overrides, threads=threads)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    out = [obs]
    for _ in range(steps):
        actions = rng.uniform(-0.3, 0.3, (8, env.single_action_space.shape[0]))
        obs, reward, terminated, truncated, _ = env.step(actions[:n].astype(np.float32))
        out.append(np.concatenate([obs, reward[:, None], terminated[:, None], truncated[:, None]], 1))
    return out


def determinism():
    cases = {
        "state": ["train.episode_s=0.5"],
        # Sensors, turbulence from the start, the wind observed, the attitude law inside.
        "measured": [
            "train.episode_s=0.5",
            "sensors.preset=gnss-imu",
            "train.observe=measurement",
            "train.observe_wind=true",
            "wind.on_at_s=0",
            "train.action=attitude",
        ],
    }
    ended = {}
    for name, overrides in cases.items():
        solo = rollout(3, 1, 150, overrides)
        wide = rollout(5, 2, 150, overrides)
        replay = rollout(3, 1, 150, overrides)
        for a, b, c in zip(solo, wide, replay):
            assert np.array_equal(a, b[:3]), f"{name}: 3 envs on 1 thread differ from 5 on 2"
            assert np.array_equal(a, c), f"{name}: a replay differs"
        # Three 50-step episodes each: the comparison spans autoresets.
        ended[name] = int(sum(r[:, -1].sum() + r[:, -2].sum() for r in solo[1:]))
        assert ended[name] >= 3 * 2, (name, ended[name])
        other = rollout(3, 1, 150, overrides, seed=8)
        assert not np.array_equal(solo[1], other[1]), f"{name}: the seed changes nothing"
    return {"episodes_ended": ended}


def law(name, seconds):
    env = skyloop.VectorEnv(
        1,
        overrides=[
            "train.action=residual",
            f"train.law={name}",
            "train.targets=mission",
            f"train.episode_s={seconds}",
            f"scenario.duration_s={seconds}",
        ],
    )
    env.reset()
    zero = np.zeros((1, 4), np.float32)
    steps = env.batch.episode_steps
    for k in range(steps):
        _, _, terminated, truncated, _ = env.step(zero)
        assert not terminated[0], f"terminated at step {k}"
    assert truncated[0]
    return {"final_state_hash": env.batch.state_hash(0), "steps": steps}


if __name__ == "__main__":
    check = sys.argv[1]
    if check == "law":
        result = law(sys.argv[2], float(sys.argv[3]))
    else:
        result = {"api": api, "determinism": determinism}[check]()
    print(json.dumps(result))
