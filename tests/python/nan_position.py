"""A position node whose thrust is NaN at every tick (tests/nodes.rs): the runtime flags it."""

import skyloop


def nan(tick, inputs):
    return {
        "attitude_setpoint": {"q_d": [1.0, 0.0, 0.0, 0.0], "thrust": float("nan")},
        "controller_status": {},
    }


skyloop.Node().run(nan)
