"""An external skyloop node in Python, on iceoryx2's own bindings: reads every vehicle state of
a run and appends its bytes to `python-states.bin` in the run folder.

Declare it in a launch file, and the plant waits for it before tick 0:

    [[nodes]]
    id = "read-state"
    exec = "python3"
    args = ["examples/python/read_state.py"]
    inputs = ["state"]

The launcher hands it the run in its environment (SKYLOOP_VEHICLE, SKYLOOP_PREFIX,
SKYLOOP_LAUNCH) and stops it with SIGTERM when the run ends. docs/nodes.md has the
layouts, service settings and rules this follows.
"""

import ctypes
import os
import pathlib
import signal
import sys

import iceoryx2 as iox2


class Header(ctypes.Structure):
    """`skyloop::Header@v1`: 32 bytes, 8-aligned."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_sim_ns", ctypes.c_uint64),
        ("t_pub_ns", ctypes.c_uint64),
        ("source", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "skyloop::Header@v1"


class VehicleState(ctypes.Structure):
    """`skyloop::VehicleState@v1`: 136 bytes, 8-aligned."""

    _fields_ = [
        ("header", Header),
        ("p", ctypes.c_double * 3),
        ("v", ctypes.c_double * 3),
        ("q", ctypes.c_double * 4),
        ("omega", ctypes.c_double * 3),
    ]

    @staticmethod
    def type_name() -> str:
        # Must equal the Rust type's name exactly, or the service refuses to open.
        return "skyloop::VehicleState@v1"


END = 1 << 5  # flags::END: the last state of the run


def main() -> int:
    vehicle = os.environ["SKYLOOP_VEHICLE"]
    prefix = os.environ["SKYLOOP_PREFIX"]
    run_dir = pathlib.Path(os.environ["SKYLOOP_LAUNCH"]).parent

    # The run's files all carry its prefix; a node outside it sees another graph, or none.
    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(prefix)
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("read-state-py"))
        .config(config)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )
    # Open, never create: the graph's nodes create the services with their limits (the plant
    # waits for this subscriber, so the services exist by the time the launcher starts it).
    service = (
        node.service_builder(iox2.ServiceName.new(f"skyloop/{vehicle}/state"))
        .publish_subscribe(VehicleState)
        .open()
    )
    # The graph's services let a subscriber ask for up to 64 samples.
    subscriber = service.subscriber_builder().buffer_size(64).create()
    # The event service that announces every state, `<topic>/event`.
    listener = (
        node.service_builder(iox2.ServiceName.new(f"skyloop/{vehicle}/state/event"))
        .event()
        .open()
        .listener_builder()
        .create()
    )

    stop = False

    def on_term(_sig, _frame):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_term)
    # Results go to the run folder, never to stdout (the launcher closes it).
    with open(run_dir / "python-states.bin", "wb") as out:
        while not stop:
            listener.timed_wait(iox2.Duration.from_millis(100))
            while True:
                sample = subscriber.receive()
                if sample is None:
                    break
                state = sample.payload().contents
                out.write(bytes(state))
                if state.header.flags & END:
                    return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
