"""skyloop in Python.

- ``skyloop.Node``: a node of your own in a running graph (docs/nodes.md).
- ``skyloop.VectorEnv``: the training ground, a Gymnasium vector environment on the plant, wind
  and sensors the graph flies (docs/training.md; needs ``gymnasium`` and ``numpy``).
- ``skyloop.fly``: a trained policy as the graph's position node, observing and acting as in
  the training ground (needs ``numpy``).
"""

from ._skyloop import (  # noqa: F401
    DISARMED,
    END,
    FAILSAFE,
    NON_FINITE,
    VALID,
    Batch,
    Interface,
    Node,
    default,
    types,
)


def __getattr__(name):
    # Gymnasium is imported only by those who train: a node needs neither it nor numpy.
    if name == "VectorEnv":
        from .training import VectorEnv

        return VectorEnv
    if name == "fly":
        from .policy import fly

        return fly
    raise AttributeError(f"module 'skyloop' has no attribute {name!r}")
