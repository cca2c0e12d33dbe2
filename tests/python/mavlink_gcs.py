"""A scripted ground station, pymavlink's: what QGroundControl does on connecting, then a
window of telemetry, then commands, some of which must be refused. Prints one JSON object
with everything it saw; tests/mavlink.rs judges it against the run's log.

usage: mavlink_gcs.py PORT             (listens on udp 127.0.0.1:PORT, where the endpoint sends)
       mavlink_gcs.py PORT --signed KEY (the endpoint signs with KEY, 64 hex digits: a command
                                         unsigned, then the same command signed)
       mavlink_gcs.py PORT --fuzz       (bad frames, then a flood of go-tos)
"""

import json
import os
import struct
import sys
import time

# MAVLink 2, as QGroundControl speaks once it has seen a MAVLink 2 heartbeat.
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

PORT = int(sys.argv[1])
TELEMETRY_WINDOW_S = 2.0
# PX4's custom modes: main mode in byte 2, sub-mode in byte 3 (px4_custom_mode.h).
AUTO, LOITER, LAND = 4, 3, 6
AUTO_LAND = (AUTO << 16) | (LAND << 24)

m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{PORT}", source_system=255, source_component=190)
mav = m.mav
seen = {"statustext": [], "acks": {}, "positions": [], "counts": {}}
last_beat = 0.0


def beat():
    """A ground station's 1 Hz heartbeat: the endpoint takes the station as alive."""
    global last_beat
    if time.monotonic() - last_beat >= 1.0:
        mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        last_beat = time.monotonic()


def pump(until, want=None, each=None):
    """Reads messages until `until` (monotonic s), handing each to `each`; returns the first of
    type `want` if given."""
    while time.monotonic() < until:
        beat()
        msg = m.recv_match(blocking=True, timeout=0.05)
        if msg is None:
            continue
        kind = msg.get_type()
        seen["counts"][kind] = seen["counts"].get(kind, 0) + 1
        if each is not None:
            each(msg)
        if kind == "STATUSTEXT":
            seen["statustext"].append(msg.text)
        elif kind == "COMMAND_ACK":
            seen["acks"][str(msg.command)] = msg.result
        if want is not None and kind == want:
            return msg
    return None


def command(cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    mav.command_long_send(m.target_system, m.target_component, cmd, 0, *p)
    ack = None
    deadline = time.monotonic() + 3.0
    while ack is None and time.monotonic() < deadline:
        a = pump(deadline, "COMMAND_ACK")
        if a is not None and a.command == cmd:
            ack = a.result
    return ack


hb = m.wait_heartbeat(timeout=30)
assert hb is not None, "no heartbeat from the endpoint"

if sys.argv[2:3] == ["--fuzz"]:
    import math

    def frame(msg):
        return msg.pack(mav)

    land = mav.command_long_encode(1, 1, mavutil.mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
    good = frame(land)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    # A MAVLink 2 frame of message id 0x7FFFFF, which no dialect has.
    unknown = bytes([0xFD, 4, 0, 0, 0, 255, 190, 0xFF, 0xFF, 0x7F, 1, 2, 3, 4, 0x12, 0x34])
    not_ours = frame(mav.command_long_encode(77, 1, mavutil.mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0))
    garbage = bytes(range(256)) * 4
    sent = {"bad_crc": bytes(bad_crc), "truncated": good[: len(good) // 2], "unknown_id": unknown,
            "not_ours": not_ours, "garbage": garbage}
    for data in sent.values():
        m.write(data)  # as it is, one datagram each, to where the endpoint's frames come from
    # NaN in a go-to: decoded, then refused by the checker.
    mav.set_position_target_local_ned_send(0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, 0b1111_1111_1000,
                                           math.nan, 1.0, -2.5, 0, 0, 0, 0, 0, 0, 0, 0)
    pump(time.monotonic() + 1.0)
    # A flood of valid go-tos, as fast as the socket takes them.
    t0 = time.monotonic()
    flood = 0
    while time.monotonic() - t0 < 1.0:
        mav.set_position_target_local_ned_send(0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                                               0b1111_1111_1000, -1.0, 1.0, -2.5, 0, 0, 0, 0, 0, 0, 0, 0)
        flood += 1
        if flood % 50 == 0:
            pump(time.monotonic())
    seen["flood"] = flood
    seen["flood_s"] = time.monotonic() - t0
    pump(time.monotonic() + 1.0)
    print(json.dumps(seen))
    sys.exit(0)

if sys.argv[2:3] == ["--signed"]:
    key = bytes.fromhex(sys.argv[3])
    seen["unsigned_ack"] = command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1.0, AUTO, LOITER)
    # From here on pymavlink signs what it sends and takes only frames signed with the key.
    m.setup_signing(key, sign_outgoing=True)
    hb = pump(time.monotonic() + 3.0, "HEARTBEAT")
    seen["heartbeat_signed"] = hb is not None and hb.get_signed()
    seen["signed_ack"] = command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1.0, AUTO, LOITER)
    print(json.dumps(seen))
    sys.exit(0)
seen["heartbeat"] = {"type": hb.type, "autopilot": hb.autopilot, "base_mode": hb.base_mode,
                     "system": m.target_system, "component": m.target_component}

# What a ground station asks first.
version_ack = command(mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, mavutil.mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
seen["version_ack"] = version_ack
seen["version"] = seen["counts"].get("AUTOPILOT_VERSION", 0)
mav.param_request_list_send(m.target_system, m.target_component)
params = {}
deadline = time.monotonic() + 3.0
while time.monotonic() < deadline:
    p = pump(deadline, "PARAM_VALUE")
    if p is None:
        break
    value = p.param_value
    if p.param_type == mavutil.mavlink.MAV_PARAM_TYPE_INT32:
        # PX4's bytewise encoding: the integer's bytes in the float.
        value = struct.unpack("<i", struct.pack("<f", value))[0]
    params[p.param_id] = (value, p.param_count, p.param_type)
    if len(params) == p.param_count:
        break
seen["params"] = params
mav.mission_request_list_send(m.target_system, m.target_component)
mc = pump(time.monotonic() + 3.0, "MISSION_COUNT")
seen["mission_count"] = None if mc is None else mc.count

# A window of telemetry, counted.
before = dict(seen["counts"])
t0 = time.monotonic()


def keep_position(msg):
    if msg.get_type() == "LOCAL_POSITION_NED":
        seen["positions"].append([msg.x, msg.y, msg.z])


pump(t0 + TELEMETRY_WINDOW_S, each=keep_position)
seen["window"] = {k: seen["counts"][k] - before.get(k, 0) for k in seen["counts"]}
seen["window_s"] = time.monotonic() - t0

# Commands: refused ones first, then the two that must pass.
mav.set_position_target_local_ned_send(0, m.target_system, m.target_component,
                                       mavutil.mavlink.MAV_FRAME_LOCAL_NED, 0b0000_1111_1111_1000,
                                       1000.0, 0.0, -2.0, 0, 0, 0, 0, 0, 0, 0, 0)
pump(time.monotonic() + 1.0)
seen["terminate_ack"] = command(mavutil.mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1.0)
seen["disarm_ack"] = command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
# An unknown custom mode (ArduCopter's GUIDED is 4 with no sub-mode): refused, not guessed at.
time.sleep(0.6)  # refusals of one kind are said at most twice a second
seen["guided_ack"] = command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1.0, AUTO, 0)
seen["hold_ack"] = command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1.0, AUTO, LOITER)
time.sleep(0.2)
seen["land_ack"] = command(mavutil.mavlink.MAV_CMD_NAV_LAND)
# The heartbeat reports the mode flown: PX4's AUTO.LAND within a beat or two.
deadline = time.monotonic() + 2.5
seen["custom_mode_after"] = None
while time.monotonic() < deadline and seen["custom_mode_after"] != AUTO_LAND:
    hb = pump(deadline, "HEARTBEAT")
    if hb is not None:
        seen["custom_mode_after"] = hb.custom_mode
print(json.dumps(seen))
