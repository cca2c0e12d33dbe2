"""A position node that joins the graph and never answers: its step blocks (tests/nodes.rs)."""

import time

import skyloop


def never(tick, inputs):
    time.sleep(3600)


skyloop.Node().run(never)
