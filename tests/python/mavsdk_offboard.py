"""MAVSDK (the native binding, mavsdk 4.x) flying the vehicle emulator as its PX4 autopilot, the way
an offboard script flies a PX4 board: connect, try to arm too early (refused), stream an attitude
setpoint, start offboard, arm, hover, and watch the telemetry. Prints one JSON object with what it
saw; tests/mavlink.rs judges it against the states the emulator recorded.

usage: mavsdk_offboard.py PORT YAW_DEG THRUST HOVER_S
       (listens on udp 127.0.0.1:PORT, where the emulator sends)
"""

import json
import sys
import threading
import time

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.action import Action, ActionError
from mavsdk.plugins.offboard import Attitude, Offboard
from mavsdk.plugins.telemetry import FlightMode, Telemetry

PORT, YAW_DEG, THRUST, HOVER_S = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])

sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER))
result = sdk.add_any_connection(f"udpin://127.0.0.1:{PORT}")
assert result == ConnectionResult.SUCCESS, result
system = sdk.first_autopilot(timeout_s=30.0)
assert system is not None, "no autopilot discovered"
telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
seen = {"positions": [], "armed": [], "modes": []}
lock = threading.Lock()


def on_position(pv, _user_data=None):
    with lock:
        seen["positions"].append([pv.position.north_m, pv.position.east_m, pv.position.down_m])


telemetry.subscribe_position_velocity_ned(on_position)

# Not ready: arming outside offboard is refused, with the autopilot's reason.
try:
    action.arm()
    seen["early_arm"] = "accepted"
except ActionError as e:
    seen["early_arm"] = str(e._result.result if hasattr(e, "_result") else e)

offboard.set_attitude(Attitude(0.0, 0.0, YAW_DEG, THRUST))
time.sleep(0.5)  # a stream of MAVSDK's setpoints (it resends the last one at 20 Hz)
offboard.start()
action.arm()
# The arming is acknowledged now; telemetry reads it from the next heartbeat (1 Hz, as PX4's).
deadline = time.monotonic() + 3.0
while not telemetry.armed() and time.monotonic() < deadline:
    time.sleep(0.05)
t0 = time.monotonic()
while time.monotonic() - t0 < HOVER_S:
    seen["armed"].append(telemetry.armed())
    seen["modes"].append(FlightMode(telemetry.flight_mode()).name)
    time.sleep(0.1)
seen["offboard_active"] = offboard.is_active()
with lock:
    seen["positions_count"] = len(seen["positions"])
print(json.dumps(seen))
sys.stdout.flush()
