"""``skyloop.fly``: a trained policy as the graph's position node.

The policy sees the observation the training ground gave it and its action becomes the attitude
setpoint the env flew (``skyloop._skyloop.Interface``, the env's own code), held for the
action period of the run's ``[train]`` section. So, with the configuration it was trained in, a
policy flies the lockstep graph bit for bit as it flew the env, and the same node flies a
vehicle over a HIL link.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ._skyloop import Interface, Node


def fly(policy: Callable[[np.ndarray], np.ndarray], node: Node | None = None) -> None:
    """Runs ``node`` (the one the launcher started, by default) until the flight ends, acting
    with ``policy``: a float32 observation in, an action in [-1, 1] out."""
    node = node or Node()
    face = Interface(node)
    held = {"period": None, "action": None}

    def step(tick, inputs):
        state, reference = inputs["state"], inputs["reference"]
        measured = inputs.get("measurement")
        # The env acts on the first tick of each action period. A real-time node may not see
        # that tick (states come at the link's rate), so it acts on the first it sees.
        period = tick // face.ticks_per_action
        if period != held["period"]:
            obs = face.observe(state, reference, measured)
            held["period"] = period
            held["action"] = np.asarray(policy(obs), dtype=np.float32)
        setpoint = face.setpoint(tick, state, reference, held["action"], measured)
        return {"attitude_setpoint": setpoint}

    node.run(step)
