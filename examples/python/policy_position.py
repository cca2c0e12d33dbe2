"""A trained policy (train_hover.py's .npz) as a graph's position node.

It computes the training ground's observation from the tick's state and reference (position
and velocity error, attitude matrix, body rate: docs/training.md, "Observations") and maps the
policy's action to the attitude setpoint the env's ``attitude`` action gives (roll and pitch up
to ``train.max_tilt_deg``, yaw over ±180°, thrust m g (1 + a · train.thrust_range)); skyloop's
attitude node flies it. It acts at the rate it was trained at, ``train.action_rate_hz``, and
holds its setpoint in between, as the env holds an action.

    [[nodes]]
    id = "position"
    role = "position"
    command = ["python3", "examples/python/policy_position.py", "policy.npz"]

The policy's own ``[train]`` overrides (saved with it) are laid over the run's configuration,
so the node maps actions as the env it was trained in did.
"""

import sys

import numpy as np


def quat_from_euler_zyx(roll, pitch, yaw):
    """[w, x, y, z] of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def rotation(q):
    """Row-major body-to-world rotation matrix of [w, x, y, z]."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def observation(state, reference):
    return np.concatenate(
        [
            np.subtract(state["p"], reference["p"]),
            np.subtract(state["v"], reference["v"]),
            rotation(state["q"]).ravel(),
            state["omega"],
        ]
    ).astype(np.float32)


def make_law(config, policy):
    """The node's step for the run configuration `config` and a loaded policy."""
    w, b = policy["W"], policy["b"]
    train, vehicle, scenario = config["train"], config["vehicle"], config["scenario"]
    overrides = dict(o.split("=", 1) for o in policy["overrides"])
    rate = float(overrides.get("train.action_rate_hz", train["action_rate_hz"]))
    every = max(int(round(1.0 / (rate * scenario["dt_s"]))), 1)
    tilt = np.radians(float(overrides.get("train.max_tilt_deg", train["max_tilt_deg"])))
    thrust_range = float(overrides.get("train.thrust_range", train["thrust_range"]))
    hover = vehicle["mass_kg"] * vehicle["gravity_mps2"]
    held = {}

    def step(tick, inputs):
        state, reference = inputs["state"], inputs["reference"]
        if reference is None:
            reference = {"p": state["p"], "v": [0.0, 0.0, 0.0]}
        if tick % every == 0 or not held:
            a = np.clip(np.tanh(w @ observation(state, reference) + b), -1.0, 1.0)
            held["setpoint"] = {
                "q_d": quat_from_euler_zyx(a[0] * tilt, a[1] * tilt, a[2] * np.pi),
                "thrust": max(hover * (1.0 + a[3] * thrust_range), 0.0),
                "omega_d": [0.0, 0.0, 0.0],
            }
        return {"attitude_setpoint": held["setpoint"]}

    return step


def main():
    import skyloop

    policy = np.load(sys.argv[1])
    node = skyloop.Node()
    node.run(make_law(node.config, policy))


if __name__ == "__main__":
    main()
