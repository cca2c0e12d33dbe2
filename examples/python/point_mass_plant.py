"""A simulator of your own as the plant of a skyloop graph, in Python: a rigid-body quadrotor
(thrust along the body z axis, body torques, Euler's equations), flown by skyloop's own
controllers, mission, wind and logger in lockstep.

    [[nodes]]
    role = "plant"              # in the built-in plant's place: it owns the graph's time
    exec = "python3"
    args = ["examples/python/point_mass_plant.py"]

The node owns time: it gives the state of tick 0, then each step is handed the actuator
command of tick k and returns the state of tick k + 1. It flies the configuration's vehicle
(mass, inertia, gravity) from the scenario's initial pose; it has no rotors, no drag and no
ground contact model beyond a floor at z = 0, and it ignores the wind the graph publishes.
"""

import math

import skyloop


def quat_mul(a, b):
    """Hamilton product of [w, x, y, z] quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]


def rotate(q, v):
    """v rotated by q (body to world)."""
    w, x, y, z = quat_mul(quat_mul(q, [0.0, *v]), [q[0], -q[1], -q[2], -q[3]])
    return [x, y, z]


def from_euler(roll, pitch, yaw):
    """The body-to-world quaternion of ZYX Euler angles, rad."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


class RigidBody:
    def __init__(self, config):
        vehicle, scenario = config["vehicle"], config["scenario"]
        self.mass = vehicle["mass_kg"]
        self.inertia = vehicle["inertia_kgm2"]
        self.gravity = vehicle["gravity_mps2"]
        self.dt = scenario["dt_s"]
        self.p = list(scenario["initial_position_m"])
        self.v = [0.0, 0.0, 0.0]
        self.q = from_euler(*(math.radians(a) for a in scenario["initial_euler_deg"]))
        self.omega = [0.0, 0.0, 0.0]

    def state(self):
        return {"state": {"p": self.p, "v": self.v, "q": self.q, "omega": self.omega}}

    def step(self, tick, inputs):
        command = inputs["actuator"]
        thrust, torque = command["thrust"], command["torque"]
        # Semi-implicit Euler: velocities from the forces at the tick, then positions from them.
        up = rotate(self.q, [0.0, 0.0, thrust / self.mass])
        a = [up[0], up[1], up[2] - self.gravity]
        self.v = [v + ai * self.dt for v, ai in zip(self.v, a)]
        self.p = [p + v * self.dt for p, v in zip(self.p, self.v)]
        if self.p[2] < 0.0:
            self.p[2], self.v = 0.0, [0.0, 0.0, max(self.v[2], 0.0)]
        j, w = self.inertia, self.omega
        jw = [j[0] * w[0], j[1] * w[1], j[2] * w[2]]
        gyro = [w[1] * jw[2] - w[2] * jw[1], w[2] * jw[0] - w[0] * jw[2], w[0] * jw[1] - w[1] * jw[0]]
        self.omega = [wi + (t - g) / ji * self.dt for wi, t, g, ji in zip(w, torque, gyro, j)]
        # The body rate over the tick, as a rotation composed on the body side.
        angle = math.sqrt(sum(x * x for x in self.omega)) * self.dt
        axis = [x / (angle / self.dt) for x in self.omega] if angle > 0 else [0.0, 0.0, 0.0]
        s = math.sin(angle / 2)
        q = quat_mul(self.q, [math.cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s])
        norm = math.sqrt(sum(x * x for x in q))
        self.q = [x / norm for x in q]
        return self.state()


def main():
    node = skyloop.Node()
    body = RigidBody(node.config)
    node.run(body.step, first=body.state())


if __name__ == "__main__":
    main()
