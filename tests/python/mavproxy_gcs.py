"""MAVProxy (1.8.x, from PyPI) as the ground station of the MAVLink endpoint, driven through its
standard input as a user types: it connects (and fetches the parameters, over MAVLink-FTP first,
which the endpoint NAKs), then `param set`, `wp load` and `wp list`, `arm throttle`, `takeoff`,
POSCTL (which must be refused) and RTL, each by `long`. Every step waits, bounded by a timeout, for the
line MAVProxy prints when it happens. Prints one JSON object: which steps came and MAVProxy's
whole output, for tests/mavlink.rs to judge.

usage: mavproxy_gcs.py PORT HOME_LAT HOME_LON WORKDIR
       (the endpoint sends to udp 127.0.0.1:PORT; MAVProxy keeps its logs in WORKDIR)
"""

import json
import math
import os
import queue
import re
import subprocess
import sys
import threading
import time

PORT, HOME_LAT, HOME_LON, WORK = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
EARTH_RADIUS_M = 6_371_000.0  # the endpoint's sphere (telemetry.rs)

proc = subprocess.Popen(
    [sys.executable, "-u", "-m", "MAVProxy.mavproxy", f"--master=udpin:127.0.0.1:{PORT}",
     f"--state-basedir={WORK}", f"--logfile={os.path.join(WORK, 'mav.tlog')}"],
    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=WORK, text=True, bufsize=1)
lines = queue.Queue()
output = []
t0 = time.monotonic()


def read():
    for line in proc.stdout:
        lines.put(line.rstrip("\n"))


threading.Thread(target=read, daemon=True).start()
seen = {"steps": {}, "at": {}}
# Where the output after the last command typed begins.
mark = 0


def wait(what, pattern, timeout_s):
    """Whether a line that matches `pattern` came after the last command typed: among those
    read already (what MAVProxy prints comes in no fixed order), else reading on for at most
    `timeout_s`."""
    if any(re.search(pattern, line) for line in output[mark:]):
        seen["steps"][what] = True
        seen["at"][what] = time.monotonic() - t0
        return True
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.1)
        except queue.Empty:
            continue
        output.append(line)
        if re.search(pattern, line):
            seen["steps"][what] = True
            seen["at"][what] = time.monotonic() - t0
            return True
    seen["steps"][what] = False
    return False


def send(command):
    global mark
    output.append(f">>> {command}")
    mark = len(output)
    proc.stdin.write(command + "\n")
    proc.stdin.flush()


def latlon(north, east):
    lat = HOME_LAT + math.degrees(north / EARTH_RADIUS_M)
    lon = HOME_LON + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT))))
    return lat, lon


try:
    wait("connected", r"Detected vehicle", 30.0)
    # The parameters come by the parameter protocol once the FTP request is NAKed.
    wait("params", r"Received \d+ parameters", 30.0)
    wait("mode_loiter", r"Mode LOITER", 10.0)
    send("param set MIS_TAKEOFF_ALT 3")
    time.sleep(0.5)
    send("param show MIS_TAKEOFF_ALT")
    wait("param_set", r"MIS_TAKEOFF_ALT\s+3(\.0*)?\b", 10.0)
    # A mission file in QGroundControl's text format: two waypoints above home.
    path = os.path.join(WORK, "mission.txt")
    with open(path, "w") as f:
        f.write("QGC WPL 110\n")
        for i, (n, e, up) in enumerate([(2.0, 1.0, 3.0), (3.0, -1.0, 3.0)]):
            lat, lon = latlon(n, e)
            f.write(f"{i}\t{int(i == 0)}\t3\t16\t0\t0\t0\t0\t{lat:.8f}\t{lon:.8f}\t{up}\t1\n")
    send(f"wp load {path}")
    wait("wp_sent", r"Sent all 2 waypoints", 15.0)
    send("wp list")
    wait("wp_list", r"Requesting 2 waypoints", 10.0)
    wait("wp_listed", r"^16 3 .* cur=0 auto=1", 10.0)
    send("arm throttle")
    wait("armed", r"\bARMED\b", 10.0)
    send("takeoff 3")
    wait("takeoff_ack", r"Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED", 10.0)
    wait("mode_takeoff", r"Mode TAKEOFF", 10.0)
    wait("mode_loiter_again", r"Mode LOITER", 30.0)
    # MAVProxy 1.8.75's `mode NAME` cannot switch a PX4 vehicle (it hands pymavlink the PX4
    # map's tuple where a number goes and fails with "required argument is not a float"), so
    # PX4 modes go as its users send them there: DO_SET_MODE through `long` (POSCTL is main
    # mode 3) and RTL as its command.
    send("long DO_SET_MODE 1 3 0")
    wait("posctl_refused", r"Got COMMAND_ACK: DO_SET_MODE: UNSUPPORTED", 10.0)
    time.sleep(0.5)
    send("long NAV_RETURN_TO_LAUNCH")
    wait("mode_rtl", r"Mode RTL", 10.0)
    wait("disarmed", r"\bDISARMED\b", 60.0)
    time.sleep(1.0)
finally:
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    while not lines.empty():
        output.append(lines.get())
seen["output"] = output
print(json.dumps(seen))
