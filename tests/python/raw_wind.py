"""A node in the wind role written against iceoryx2's own Python bindings alone, without the
skyloop package, from docs/nodes.md's contract (tests/nodes.rs flies it in lockstep): still air,
one wind sample per state, answering each state as it comes."""

import ctypes
import os
import signal
import sys
import time
import tomllib

import iceoryx2 as iox2

VALID, END = 1 << 0, 1 << 5
WIND_SOURCE = 2  # header.source of the wind role
BATCH = 16  # <topic>/batch is notified after every sample whose seq is a multiple of this


class Header(ctypes.Structure):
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
    _fields_ = [
        ("header", Header),
        ("p", ctypes.c_double * 3),
        ("v", ctypes.c_double * 3),
        ("q", ctypes.c_double * 4),
        ("omega", ctypes.c_double * 3),
    ]

    @staticmethod
    def type_name() -> str:
        return "skyloop::VehicleState@v1"


class Wind(ctypes.Structure):
    _fields_ = [
        ("header", Header),
        ("velocity", ctypes.c_double * 3),
        ("gust", ctypes.c_double * 3),
    ]

    @staticmethod
    def type_name() -> str:
        return "skyloop::Wind@v1"


def opened(build, timeout_s=10.0):
    """Opens a service a node of the graph creates, waiting for it to exist."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return build()
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.01)


def main() -> int:
    vehicle, prefix = os.environ["SKYLOOP_VEHICLE"], os.environ["SKYLOOP_PREFIX"]
    with open(os.environ["SKYLOOP_LAUNCH"], "rb") as f:
        dt_s = tomllib.load(f)["config"]["scenario"]["dt_s"]
    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(prefix)
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(os.environ["SKYLOOP_NODE"]))
        .config(config)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )

    def service(topic):
        return iox2.ServiceName.new(f"skyloop/{vehicle}/{topic}")

    states = opened(
        lambda: node.service_builder(service("state")).publish_subscribe(VehicleState).open()
    ).subscriber_builder().buffer_size(64).create()
    woken = opened(
        lambda: node.service_builder(service("state/event")).event().open()
    ).listener_builder().create()
    wind = opened(
        lambda: node.service_builder(service("wind")).publish_subscribe(Wind).open()
    ).publisher_builder().create()
    every, batch = (
        opened(lambda t=t: node.service_builder(service(t)).event().open())
        .notifier_builder()
        .create()
        for t in ("wind/event", "wind/batch")
    )

    stop = False

    def on_term(_sig, _frame):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_term)
    while not stop:
        woken.timed_wait(iox2.Duration.from_millis(100))
        while (sample := states.receive()) is not None:
            k = sample.payload().contents.header.seq
            if sample.payload().contents.header.flags & END:
                return 0
            # Still air: zero velocity and gust, the tick's header.
            wind.send_copy(Wind(header=Header(k, round(k * dt_s * 1e9), 0, WIND_SOURCE, VALID)))
            every.notify()
            if k % BATCH == 0:
                batch.notify()
    return 0


if __name__ == "__main__":
    sys.exit(main())
