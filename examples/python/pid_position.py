"""The built-in PID controller's position node, in pure Python.

A port of `PositionNode::step` (services/control/src/node.rs) flying `PidPosition`
(services/control/src/baselines/pid.rs): position P -> velocity PID with acceleration
feed-forward, then the desired attitude and thrust of `desired_attitude`
(services/control/src/reference_attitude.rs). It gives the same floats as the Rust node, bit
for bit: every expression keeps the Rust operation order, including nalgebra's (a 3-vector's
norm sums x² + y² then z², a quaternion's sums (i² + k²) + (j² + w²) in its [i, j, k, w]
storage order, a vector divided by a scalar divides each component).

Samples are dicts with the Rust structs' serde field names. Only the exact state is flown
(`sensors.preset = "off"`); the navigation filter that flies the measurement is not ported.

Run as a script, it is a graph's position node through the `skyloop` package, whose `Node`
hands it the run's configuration and calls its step every tick; `make_law` alone needs no
package (a replay of a run's log calls it directly).
"""

import logging
import math

# Bits of `Header::flags` (shared-types/src/samples.rs).
VALID = 1 << 0
DISARMED = 1 << 6
NON_FINITE = 1 << 7

# Below this norm of u_p (m/s²) the thrust direction is undefined: level, zero thrust.
MIN_ACCEL = 1e-9
# Below this norm of z_bd × ψ_bd the heading is undefined (90° tilt towards ψ).
MIN_CROSS = 1e-6

log = logging.getLogger("pid_position")


def _round(x):
    """Rust's `f64::round` for x >= 0: halves away from zero (Python's `round` goes to even)."""
    r = math.floor(x)
    return r + 1.0 if x - r >= 0.5 else r


def ticks_per_update(scenario, rate_hz):
    """`Scenario::ticks_per_update`: physics steps between two updates of a node."""
    return int(max(_round(1.0 / (rate_hz * scenario["dt_s"])), 1.0))


def _norm3(v):
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]


def _unit_quaternion(w, i, j, k):
    """`UnitQuaternion::from_quaternion`, as [w, x, y, z]."""
    n = math.sqrt((i * i + k * k) + (j * j + w * w))
    return [w / n, i / n, j / n, k / n]


def _from_euler_angles(roll, pitch, yaw):
    """`UnitQuaternion::from_euler_angles` (unnormalised, as nalgebra leaves it)."""
    sr, cr = math.sin(roll * 0.5), math.cos(roll * 0.5)
    sp, cp = math.sin(pitch * 0.5), math.cos(pitch * 0.5)
    sy, cy = math.sin(yaw * 0.5), math.cos(yaw * 0.5)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def _from_rotation_shepperd(r):
    """`quat::from_rotation_shepperd` of the row-major 3x3 `r`: the largest of tr R, R11, R22,
    R33 picks the branch, so that no square root is taken of a small number."""
    d0, d1, d2 = r[0][0], r[1][1], r[2][2]
    tr = d0 + d1 + d2
    if tr >= d0 and tr >= d1 and tr >= d2:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s)
    elif d0 >= d1 and d0 >= d2:
        s = 2.0 * math.sqrt(1.0 + d0 - d1 - d2)
        q = ((r[2][1] - r[1][2]) / s, 0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s)
    elif d1 >= d2:
        s = 2.0 * math.sqrt(1.0 - d0 + d1 - d2)
        q = ((r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 - d0 - d1 + d2)
        q = ((r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s)
    return _unit_quaternion(*q)


def desired_attitude(u_p, yaw, mass):
    """(q_d, U_T) for the commanded acceleration u_p (eqs 28–31): body z along u_p, body y
    perpendicular to the heading ψ, U_T = m̂ ‖u_p‖."""
    norm = _norm3(u_p)
    if norm < MIN_ACCEL:
        return _from_euler_angles(0.0, 0.0, yaw), 0.0
    z = [u_p[0] / norm, u_p[1] / norm, u_p[2] / norm]
    psi = [math.cos(yaw), math.sin(yaw), 0.0]
    y = _cross(z, psi)
    if _norm3(y) < MIN_CROSS:
        # z is horizontal along ψ: take the lateral axis of the heading instead.
        y = [-math.sin(yaw), math.cos(yaw), 0.0]
        d = _dot3(z, y)
        y = [y[0] - z[0] * d, y[1] - z[1] * d, y[2] - z[2] * d]
    n = _norm3(y)
    y = [y[0] / n, y[1] / n, y[2] / n]
    x = _cross(y, z)
    # The body axes are the columns of R_d.
    r_d = [[x[i], y[i], z[i]] for i in range(3)]
    return _from_rotation_shepperd(r_d), mass * norm


class PidPosition:
    """`PidPosition`: v_cmd = v_d − k_p,pos e, e_v = v − v_cmd,
    u_p = g e3 + a_d − k_P e_v − k_I ∫e_v − k_D ė_v."""

    def __init__(self, gains):
        self.position_p = gains["position_p"]
        self.velocity_p = gains["velocity_p"]
        self.velocity_i = gains["velocity_i"]
        self.velocity_d = gains["velocity_d"]
        self.integral = [0.0, 0.0, 0.0]
        # The previous e_v: the backward difference is zero until there is one.
        self.last_e_v = None

    def step(self, p, v, reference, mass, gravity, dt):
        """Returns (q_d, thrust, integral term) for position p and velocity v."""
        r_p, r_v, r_a = reference["p"], reference["v"], reference["a"]
        e = [p[i] - r_p[i] for i in range(3)]
        v_cmd = [r_v[i] - self.position_p[i] * e[i] for i in range(3)]
        e_v = [v[i] - v_cmd[i] for i in range(3)]
        if self.last_e_v is not None and dt > 0.0:
            e_v_dot = [(e_v[i] - self.last_e_v[i]) / dt for i in range(3)]
        else:
            e_v_dot = [0.0, 0.0, 0.0]
        self.last_e_v = e_v
        # At rest under a constant disturbance Δ the integral term alone holds u_p = g e3 − Δ,
        # so it is the law's disturbance estimate.
        integral_term = [self.velocity_i[i] * self.integral[i] for i in range(3)]
        # g e3 as nalgebra forms it, e3 times g.
        e3 = (0.0, 0.0, 1.0)
        u_p = [
            e3[i] * gravity
            + r_a[i]
            - self.velocity_p[i] * e_v[i]
            - integral_term[i]
            - self.velocity_d[i] * e_v_dot[i]
            for i in range(3)
        ]
        self.integral = [self.integral[i] + e_v[i] * dt for i in range(3)]
        q_d, thrust = desired_attitude(u_p, reference["yaw"], mass)
        return q_d, thrust, integral_term


def _status(delta_t_hat, position_error):
    """The position node's ControllerStatus: the attitude fields stay zero (the attitude node
    publishes its own), and PID has no sliding surface."""
    return {
        "delta_t_hat": list(delta_t_hat),
        "delta_r_hat": [0.0, 0.0, 0.0],
        "sliding_surface": [0.0, 0.0, 0.0],
        "position_error": list(position_error),
        "attitude_error": [0.0, 0.0, 0.0],
    }


def _stamped(sample, flags):
    """A fresh copy of `sample` with header flags `flags`, so that a caller may keep or
    change what it is given without touching the node's held output."""
    out = {k: list(v) if isinstance(v, (list, tuple)) else v for k, v in sample.items()}
    out["header"] = {"flags": flags}
    return out


class PositionNode:
    """`PositionNode` with the PID law, on the exact state: decimated to the position rate,
    holding its output in between, standing still while disarmed."""

    def __init__(self, config):
        if config["sensors"]["preset"] != "off":
            raise ValueError(
                f"pid_position flies the exact state only: `sensors.preset` = "
                f"{config['sensors']['preset']!r} needs the navigation filter, which is not "
                f"ported; run with sensors off"
            )
        scenario = config["scenario"]
        self.law = PidPosition(config["controllers"]["pid"])
        self.dt = scenario["dt_s"]
        self.every = ticks_per_update(scenario, scenario["position_rate_hz"])
        self.vehicle = config["vehicle"]
        self.model_error = scenario["model_error"]
        # Until the first update (a node armed off a tick that is not an update), the output
        # is the Rust default: all zeros.
        self.last_setpoint = {"q_d": [0.0] * 4, "thrust": 0.0, "omega_d": [0.0] * 3}
        self.last_status = _status([0.0] * 3, [0.0] * 3)
        self.non_finite_seen = False

    def believed_mass(self, t):
        """`believed_model`'s mass: the truth until the scenario's model error sets in. (The
        position law does not use the inertia.)"""
        factor = self.model_error["mass_factor"] if t >= self.model_error["at_s"] else 1.0
        return self.vehicle["mass_kg"] * factor

    def step(self, tick, inputs):
        state = inputs["state"]
        # Before any reference arrives (real time), hold where the vehicle is; the stand-in
        # carries the state's header, so its flags decide "disarmed" then.
        reference = inputs["reference"]
        if reference is None:
            reference = {
                "header": state["header"],
                "p": state["p"],
                "v": [0.0, 0.0, 0.0],
                "a": [0.0, 0.0, 0.0],
                "yaw": 0.0,
            }
        if reference["header"]["flags"] & DISARMED:
            # No thrust, and the law stands still (no integral winds up on the ground). The
            # attitude is the state's as sampled, not renormalised; the status repeats the last
            # update's. The built-in returns before its finiteness check here, so this does too.
            flags = VALID | DISARMED
            setpoint = {"q_d": state["q"], "thrust": 0.0, "omega_d": [0.0, 0.0, 0.0]}
            return {
                "attitude_setpoint": _stamped(setpoint, flags),
                "controller_status": _stamped(self.last_status, flags),
            }
        if tick % self.every == 0:
            q_d, thrust, delta_hat = self.law.step(
                state["p"],
                state["v"],
                reference,
                self.believed_mass(tick * self.dt),
                self.vehicle["gravity_mps2"],
                self.dt * self.every,
            )
            self.last_setpoint = {"q_d": q_d, "thrust": thrust, "omega_d": [0.0, 0.0, 0.0]}
            # As the controller sees it.
            error = [state["p"][i] - reference["p"][i] for i in range(3)]
            self.last_status = _status(delta_hat, error)
        sp = self.last_setpoint
        flags = VALID
        values = [*sp["q_d"], *sp["omega_d"], sp["thrust"]]
        if not all(math.isfinite(x) for x in values):
            # A law that overflowed must not pass for a vehicle with its motors off.
            flags |= NON_FINITE
            if not self.non_finite_seen:
                self.non_finite_seen = True
                log.error(
                    "position, tick %d: the controller's output is not finite (NaN or "
                    "infinity); flagged on every such sample",
                    tick,
                )
        return {
            "attitude_setpoint": _stamped(sp, flags),
            "controller_status": _stamped(self.last_status, flags),
        }


def make_law(config):
    """The position node's step for the run configuration `config` (the serde form of
    `skyloop_types::Config`): `step(tick, {"state", "reference", "measurement"})` returns
    `{"attitude_setpoint", "controller_status"}`, each with the header flags the built-in sets."""
    return PositionNode(config).step


def main():
    import skyloop

    node = skyloop.Node()
    node.run(make_law(node.config))


if __name__ == "__main__":
    main()
