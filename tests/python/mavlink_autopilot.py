"""A scripted autopilot, pymavlink's, on the far end of the HIL bridge's MAVLink vehicle link:
it plays a PX4 board in offboard (or, with --ardupilot, an ArduCopter board in GUIDED_NOGPS) as
a companion computer meets one. It beats as that autopilot's quadrotor, sends
ATTITUDE_QUATERNION + LOCAL_POSITION_NED of a scripted flight at RATE Hz, answers TIMESYNC, and
judges the companion's requests by the autopilot's rules (PX4: OFFBOARD only with a setpoint
stream of 2 Hz or more; both: arming only in the companion's mode). It prints one JSON object
with everything it sent and saw; tests/mavlink.rs judges it against the run's log.

usage: mavlink_autopilot.py PORT DURATION_S RATE_HZ [--ardupilot]
       (sends to udp 127.0.0.1:PORT, where the bridge listens)
"""

import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

PORT, DURATION_S, RATE_HZ = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
ARDUPILOT = "--ardupilot" in sys.argv[4:]
MIN_STREAM_HZ = 2.0
PX4_OFFBOARD = 6
# ArduCopter's custom modes (ardupilotmega.xml, COPTER_MODE_*).
COPTER_STABILIZE, COPTER_GUIDED_NOGPS = 0, 20

m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{PORT}", source_system=1, source_component=1)
mav = m.mav
seen = {"companion": None, "commands": [], "setpoints": [], "sent": [], "timesync_answered": 0}
armed, offboard = False, False
arrivals = []


def flight(t):
    """The scripted flight: NED position and velocity, and the FRD → NED attitude, at t s. A slow
    circle of 0.2 m about (north -1, east 1, down -2) = skyloop's hover point (1, -1, 2) ENU,
    nose north with a 5 degree roll."""
    w = 0.5
    x, y, z = -1.0 + 0.2 * math.cos(w * t), 1.0 + 0.2 * math.sin(w * t), -2.0
    vx, vy, vz = -0.2 * w * math.sin(w * t), 0.2 * w * math.cos(w * t), 0.0
    roll = math.radians(5.0)
    q = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
    return [x, y, z], [vx, vy, vz], q, [0.01, -0.02, 0.03]


def streaming(now):
    if len(arrivals) < 2:
        return False
    period = 1.0 / MIN_STREAM_HZ
    return arrivals[-1] - arrivals[-2] <= period and now - arrivals[-1] <= period


def ack(cmd, result):
    mav.command_ack_send(cmd, result)


def handle(msg, now):
    global armed, offboard
    kind = msg.get_type()
    if kind == "HEARTBEAT" and seen["companion"] is None:
        seen["companion"] = {"type": msg.type, "autopilot": msg.autopilot, "system": msg.get_srcSystem(),
                             "component": msg.get_srcComponent()}
    elif kind == "SET_ATTITUDE_TARGET":
        arrivals.append(now)
        seen["setpoints"].append({"at": now, "time_boot_ms": msg.time_boot_ms, "q": list(msg.q),
                                  "rates": [msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate],
                                  "thrust": msg.thrust, "type_mask": msg.type_mask,
                                  "target": [msg.target_system, msg.target_component]})
    elif kind == "COMMAND_LONG":
        c = msg.command
        if c == mavutil.mavlink.MAV_CMD_DO_SET_MODE and ARDUPILOT and int(msg.param2) == COPTER_GUIDED_NOGPS:
            ok = True  # ArduCopter takes GUIDED_NOGPS without a stream
            offboard = True
        elif c == mavutil.mavlink.MAV_CMD_DO_SET_MODE and not ARDUPILOT and int(msg.param2) == PX4_OFFBOARD:
            ok = streaming(now)
            offboard = offboard or ok
        elif c == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM and msg.param1 == 1.0:
            ok = offboard
            armed = armed or ok
        else:
            ok = False
        result = mavutil.mavlink.MAV_RESULT_ACCEPTED if ok else mavutil.mavlink.MAV_RESULT_DENIED
        ack(c, result)
        seen["commands"].append({"at": now, "command": c, "param1": msg.param1, "param2": msg.param2,
                                 "result": result, "setpoints_before": len(seen["setpoints"])})
    elif kind == "TIMESYNC" and msg.tc1 == 0:
        mav.timesync_send(time.monotonic_ns(), msg.ts1)
        seen["timesync_answered"] += 1


t0 = time.monotonic()
last_beat = -1.0
ticks = int(round(DURATION_S * RATE_HZ))
for k in range(ticks + 1):
    t = k / RATE_HZ
    while True:
        now = time.monotonic() - t0
        msg = m.recv_match(blocking=True, timeout=max(0.0, min(0.002, t - now)))
        if msg is not None:
            handle(msg, time.monotonic() - t0)
        elif time.monotonic() - t0 >= t:
            break
    if t - last_beat >= 1.0:
        base = mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if armed:
            base |= mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if ARDUPILOT:
            autopilot = mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
            mode = COPTER_GUIDED_NOGPS if offboard else COPTER_STABILIZE
        else:
            autopilot = mavutil.mavlink.MAV_AUTOPILOT_PX4
            mode = (PX4_OFFBOARD if offboard else 1) << 16
        mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR, autopilot, base, mode,
                           mavutil.mavlink.MAV_STATE_ACTIVE if armed else mavutil.mavlink.MAV_STATE_STANDBY)
        last_beat = t
    p, v, q, w = flight(t)
    ms = int(round(t * 1000))
    mav.attitude_quaternion_send(ms, q[0], q[1], q[2], q[3], w[0], w[1], w[2])
    mav.local_position_ned_send(ms, p[0], p[1], p[2], v[0], v[1], v[2])
    seen["sent"].append({"time_boot_ms": ms, "p": p, "v": v, "q": q, "w": w})

# The bridge's answers to the last states.
end = time.monotonic() + 0.3
while time.monotonic() < end:
    msg = m.recv_match(blocking=True, timeout=0.05)
    if msg is not None:
        handle(msg, time.monotonic() - t0)
seen["armed"], seen["offboard"] = armed, offboard
print(json.dumps(seen))
