"""A trained policy (train_hover.py's .npz) as a graph's position node.

``skyloop.fly`` hands the policy the training ground's observation and flies its action as the
env did (an attitude and thrust setpoint, held for the action period of the run's ``[train]``
section); skyloop's attitude node, or the vehicle over a HIL link, flies the setpoint. Run the
graph with the configuration the policy was trained in (launch/policy.toml,
launch/hil-policy.toml):

    [[nodes]]
    role = "position"
    exec = "python3"
    args = ["examples/python/policy_position.py", "policy.npz"]
"""

import sys

import numpy as np

import skyloop
from train_hover import act


def main():
    policy = np.load(sys.argv[1])
    theta = (policy["W"], policy["b"])
    # One row, as the env's evaluation acts, so that the policy's arithmetic is the env's.
    skyloop.fly(lambda obs: act(theta, obs[None])[0])


if __name__ == "__main__":
    main()
