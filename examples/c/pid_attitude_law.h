/*
 * The attitude node of skyloop's built-in cascaded PID controller, as a pure C11 law: what
 * `AttitudeNode::step` (services/control/src/node.rs) does with `PidAttitude`
 * (services/control/src/baselines/pid.rs) on the lockstep path with the sensor stage off.
 * Given the same inputs it gives the same bits as the Rust node: the flight path uses only
 * + − × ÷ and √, which IEEE 754 rounds alike everywhere; the failsafe's trigonometry comes
 * from libm and matches wherever the Rust links the same libm.
 *
 * It steps on the samples of skyloop's generated header (c/include/skyloop_node.h): arrays
 * inline, quaternions Hamilton [w, x, y, z] rotating body to world.
 *
 * No I/O, no allocation; only libm.
 */
#ifndef SKYLOOP_PID_ATTITUDE_LAW_H
#define SKYLOOP_PID_ATTITUDE_LAW_H

#include <stdbool.h>
#include <stdint.h>

#include "skyloop_node.h"

/* `Header::source` of the attitude controller's samples. */
#define PID_SOURCE_ATTITUDE 5u

/* Everything the node is configured with; the config key of each field is given beside it. */
typedef struct {
    /* controllers.pid.{attitude_p, rate_p, rate_i, rate_d, gyroscopic_compensation} */
    double attitude_p[3];
    double rate_p[3];
    double rate_i[3];
    double rate_d[3];
    bool gyroscopic_compensation;
    /* vehicle.{mass_kg, inertia_kgm2, gravity_mps2}: the truth the believed model starts from
     * (mass and gravity only matter to the failsafe). */
    double mass_kg;
    double inertia_kgm2[3];
    double gravity_mps2;
    /* scenario.model_error.{at_s, mass_factor, inertia_factor}: from at_s on the law believes
     * mass_factor * m and inertia_factor * J. */
    double model_error_at_s;
    double model_error_mass_factor;
    double model_error_inertia_factor;
    /* scenario.dt_s: the physics period, s. */
    double dt_s;
    /* Ticks between two law updates (the command is held in between), >= 1:
     * pid_attitude_ticks_per_update(scenario.attitude_rate_hz, scenario.dt_s). */
    uint64_t ticks_per_update;
    /* failsafe.{setpoint_timeout_s, descent_rate_mps, vertical_speed_gain} */
    double failsafe_setpoint_timeout_s;
    double failsafe_descent_rate_mps;
    double failsafe_vertical_speed_gain;
} PidAttitudeParams;

/* The node's state. Initialise it with pid_attitude_init; its fields are the law's own. */
typedef struct {
    PidAttitudeParams params;
    /* failsafe_setpoint_timeout_s in ns, as the Rust truncates it. */
    uint64_t stale_after_ns;
    /* ∫e_ω dt of the rate loop. */
    double integral[3];
    /* e_ω of the previous update, for the backward difference (none before the first). */
    double previous_rate_error[3];
    bool has_previous_rate_error;
    /* The output of the latest update, held between updates. */
    SkyloopActuatorCommand last_command;
    double last_delta_r_hat[3];
    double last_attitude_error[3];
} PidAttitudeLaw;

/* `Scenario::ticks_per_update`: physics steps between two updates at `rate_hz`. */
uint64_t pid_attitude_ticks_per_update(double rate_hz, double dt_s);

/* Resets `law` to fly with `params`. Returns 0, or -1 (and leaves `law` alone) if
 * ticks_per_update is 0 or dt_s is not finite and > 0. */
int pid_attitude_init(PidAttitudeLaw *law, const PidAttitudeParams *params);

/* One tick: the actuator command and the attitude part of the controller status for `state`
 * at tick `tick`. `setpoint` is the newest attitude setpoint, NULL before the first; when it is
 * NULL or older than the failsafe's timeout (by the state's simulated time) the failsafe's
 * level-and-descend setpoint is flown instead and the outputs carry FAILSAFE. */
void pid_attitude_step(PidAttitudeLaw *law, uint64_t tick, const SkyloopVehicleState *state,
                       const SkyloopAttitudeSetpoint *setpoint, SkyloopActuatorCommand *command_out,
                       SkyloopControllerStatus *status_out);

#endif
