"""MAVSDK (the native binding, mavsdk 4.x) as a ground station flying the MAVLink endpoint the way
a drone script flies a PX4 multicopter: parameters, an unsupported mode, arm, takeoff(), hold(),
goto_location() (and one outside the geofence), a mission uploaded with mission_raw, downloaded
back and flown, return_to_launch(), then a second takeoff and land(). Each step waits, bounded by
a timeout, for what it should lead to; what was seen is printed as one JSON object, which
tests/mavlink.rs judges (and against the run's log).

usage: mavsdk_gcs.py PORT    (listens on udp 127.0.0.1:PORT, where the endpoint sends)
"""

import json
import math
import sys
import threading
import time

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.action import Action, ActionError
from mavsdk.plugins.follow_me import FollowMe, FollowMeError
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw, MissionRawError
from mavsdk.plugins.param import Param, ParamError
from mavsdk.plugins.telemetry import Telemetry

PORT = int(sys.argv[1])
EARTH_RADIUS_M = 6_371_000.0  # the endpoint's sphere (telemetry.rs)
TAKEOFF_ALT_M = 2.5
REACHED_M = 0.3  # NAV_ACC_RAD's default in the launch

sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
assert sdk.add_any_connection(f"udpin://127.0.0.1:{PORT}") == ConnectionResult.SUCCESS
system = sdk.first_autopilot(timeout_s=30.0)
assert system is not None, "no autopilot discovered"
telemetry, action, mission, param, follow_me = (
    Telemetry(system), Action(system), MissionRaw(system), Param(system), FollowMe(system))
seen = {"modes": [], "texts": [], "progress": [], "steps": {}}
lock = threading.Lock()


def on_text(t, _=None):
    with lock:
        seen["texts"].append(t.text)


def on_mode(m, _=None):
    with lock:
        name = m.name if hasattr(m, "name") else str(m)
        if not seen["modes"] or seen["modes"][-1] != name:
            seen["modes"].append(name)


def on_progress(p, _=None):
    with lock:
        seen["progress"].append([p.current, p.total])


telemetry.subscribe_status_text(on_text)
telemetry.subscribe_flight_mode(on_mode)
mission.subscribe_mission_progress(on_progress)


def error(e):
    """What a MAVSDK error says: its result's name."""
    r = getattr(e, "result", None)
    return r.name if hasattr(r, "name") else str(e)


def mode():
    return telemetry.flight_mode().name


def ned():
    p = telemetry.position_velocity_ned().position
    return [p.north_m, p.east_m, p.down_m]


def wait(what, cond, timeout_s):
    """Waits for `cond()`, at most `timeout_s`; records whether it came."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            seen["steps"][what] = True
            return True
        time.sleep(0.05)
    seen["steps"][what] = False
    return False


def latlon(north, east):
    """The map position `north`, `east` metres from home, as the endpoint computes it."""
    home = telemetry.home()
    lat = home.latitude_deg + math.degrees(north / EARTH_RADIUS_M)
    lon = home.longitude_deg + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(home.latitude_deg))))
    return lat, lon, home.absolute_altitude_m


def distance(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def landed_and_disarmed():
    return not telemetry.in_air() and not telemetry.armed()


# Connected: home known, the mode PX4's hold (waiting on the ground).
wait("home", lambda: telemetry.home().absolute_altitude_m != 0.0 or telemetry.home().latitude_deg != 0.0, 10.0)
time.sleep(1.5)  # a heartbeat or two
seen["mode_connected"] = mode()
seen["in_air_connected"] = telemetry.in_air()

# Parameters: read, set, read back; takeoff altitude is PX4's MIS_TAKEOFF_ALT.
seen["takeoff_alt"] = action.get_takeoff_altitude()
action.set_takeoff_altitude(TAKEOFF_ALT_M)
param.set_param_float("NAV_ACC_RAD", 0.25)
seen["acceptance_radius"] = param.get_param_float("NAV_ACC_RAD")
param.set_param_float("NAV_ACC_RAD", REACHED_M)
try:
    param.set_param_float("MIS_TAKEOFF_ALT", 500.0)
    seen["param_out_of_bounds"] = "accepted"
except ParamError as e:
    seen["param_out_of_bounds"] = error(e)
seen["takeoff_alt_after"] = param.get_param_float("MIS_TAKEOFF_ALT")
seen["sys_id"] = param.get_param_int("MAV_SYS_ID")

# An unsupported mode: PX4's AUTO.FOLLOW_TARGET.
try:
    follow_me.start()
    seen["follow_me"] = "accepted"
except FollowMeError as e:
    seen["follow_me"] = error(e)

# Arm, take off: AUTO.TAKEOFF, then AUTO.LOITER 2.5 m above home.
action.arm()
wait("armed", telemetry.armed, 5.0)
action.takeoff()
wait("takeoff_mode", lambda: "TAKEOFF" in seen["modes"], 5.0)
wait("took_off", lambda: telemetry.position().relative_altitude_m > TAKEOFF_ALT_M - REACHED_M and mode() == "HOLD", 30.0)
time.sleep(1.0)
seen["takeoff_altitude"] = telemetry.position().relative_altitude_m
seen["in_air"] = telemetry.in_air()

# Hold: PX4's AUTO.LOITER; five seconds where it is.
action.hold()
time.sleep(0.5)
seen["mode_hold"] = mode()
start = ned()
drift = 0.0
t0 = time.monotonic()
while time.monotonic() - t0 < 5.0:
    drift = max(drift, distance(ned(), start))
    time.sleep(0.05)
seen["hold_drift"] = drift
seen["mode_after_hold"] = mode()

# Go to a point on the map (DO_REPOSITION), 3 m above home.
goal = [2.0, 1.0, -3.0]
lat, lon, home_amsl = latlon(goal[0], goal[1])
action.goto_location(lat, lon, home_amsl + 3.0, 0.0)
wait("goto_reached", lambda: distance(ned(), goal) < REACHED_M, 30.0)
seen["goto_error"] = distance(ned(), goal)
seen["mode_goto"] = mode()

# A go-to outside the geofence: refused, with the checker's reason said.
far_lat, far_lon, _ = latlon(1000.0, 0.0)
try:
    action.goto_location(far_lat, far_lon, home_amsl + 3.0, 0.0)
    seen["far_goto"] = "accepted"
except ActionError as e:
    seen["far_goto"] = error(e)

# A mission: three waypoints above home, uploaded, downloaded back, flown.
points = [[3.0, 2.0, 3.0], [4.0, -1.0, 3.0], [1.0, -1.0, 2.5]]
items = []
for i, (n, e, up) in enumerate(points):
    la, lo, _ = latlon(n, e)
    items.append(MissionItem(seq=i, frame=6, command=16, current=1 if i == 0 else 0, autocontinue=1,
                             param1=0.0, param2=0.0, param3=0.0, param4=0.0,
                             x=int(round(la * 1e7)), y=int(round(lo * 1e7)), z=up, mission_type=0))
fields = ["seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
          "x", "y", "z", "mission_type"]
seen["mission_uploaded"] = [[getattr(it, f) for f in fields] for it in items]
try:
    mission.upload_mission(items)
    seen["upload"] = "SUCCESS"
except MissionRawError as e:
    seen["upload"] = error(e)
try:
    back = mission.download_mission()
    seen["mission_downloaded"] = [[getattr(it, f) for f in fields] for it in back]
except MissionRawError as e:
    seen["mission_downloaded"] = error(e)
mission.start_mission()
wait("mission_mode", lambda: mode() == "MISSION", 5.0)
wait("mission_finished", lambda: distance(ned(), [points[-1][0], points[-1][1], -points[-1][2]]) < REACHED_M
     and mode() == "HOLD", 60.0)
seen["mode_after_mission"] = mode()

# Return to launch: home, down, disarmed.
action.return_to_launch()
wait("rtl_mode", lambda: "RETURN_TO_LAUNCH" in seen["modes"], 5.0)
wait("rtl_landed", landed_and_disarmed, 60.0)
seen["rtl_end"] = ned()

# Again: arm, take off, land where it is.
action.arm()
wait("armed_again", telemetry.armed, 5.0)
action.takeoff()
wait("took_off_again", lambda: telemetry.position().relative_altitude_m > TAKEOFF_ALT_M - REACHED_M and mode() == "HOLD", 30.0)
action.land()
wait("land_mode", lambda: mode() == "LAND", 5.0)
wait("landed", landed_and_disarmed, 60.0)
seen["mode_landed"] = mode()
time.sleep(1.0)
with lock:
    print(json.dumps(seen))
sys.stdout.flush()
