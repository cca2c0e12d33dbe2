/*
 * The PID attitude law (pid_attitude_law.c) as the attitude node of a skyloop graph, in C, on
 * skyloop's C library: the library runs the node contract, this file only configures the law
 * from the run's configuration and steps it once a tick.
 *
 *     [[nodes]]
 *     role = "attitude"
 *     exec = "path/to/attitude-node"
 *
 * Build: cc -std=c11 -O2 -Ic/include attitude_node.c pid_attitude_law.c \
 *            target/release/libskyloop_node.a -lm -lpthread -ldl
 */
#include <stdio.h>

#include "pid_attitude_law.h"
#include "skyloop_node.h"

/* Reads `n` numbers of array `key` (key.0, key.1, ...); 0, or -1 with the last error set. */
static int config_array(const SkyloopNode *node, const char *key, double *out, int n) {
    char element[128];
    for (int i = 0; i < n; i++) {
        snprintf(element, sizeof element, "%s.%d", key, i);
        if (skyloop_config_f64(node, element, &out[i]) != 0) {
            return -1;
        }
    }
    return 0;
}

static int configure(const SkyloopNode *node, PidAttitudeLaw *law) {
    PidAttitudeParams p = {0};
    double gyroscopic = 0.0, rate_hz = 0.0;
    int failed = config_array(node, "controllers.pid.attitude_p", p.attitude_p, 3) ||
                 config_array(node, "controllers.pid.rate_p", p.rate_p, 3) ||
                 config_array(node, "controllers.pid.rate_i", p.rate_i, 3) ||
                 config_array(node, "controllers.pid.rate_d", p.rate_d, 3) ||
                 skyloop_config_f64(node, "controllers.pid.gyroscopic_compensation", &gyroscopic) ||
                 skyloop_config_f64(node, "vehicle.mass_kg", &p.mass_kg) ||
                 config_array(node, "vehicle.inertia_kgm2", p.inertia_kgm2, 3) ||
                 skyloop_config_f64(node, "vehicle.gravity_mps2", &p.gravity_mps2) ||
                 skyloop_config_f64(node, "scenario.model_error.at_s", &p.model_error_at_s) ||
                 skyloop_config_f64(node, "scenario.model_error.mass_factor", &p.model_error_mass_factor) ||
                 skyloop_config_f64(node, "scenario.model_error.inertia_factor", &p.model_error_inertia_factor) ||
                 skyloop_config_f64(node, "scenario.dt_s", &p.dt_s) ||
                 skyloop_config_f64(node, "scenario.attitude_rate_hz", &rate_hz) ||
                 skyloop_config_f64(node, "failsafe.setpoint_timeout_s", &p.failsafe_setpoint_timeout_s) ||
                 skyloop_config_f64(node, "failsafe.descent_rate_mps", &p.failsafe_descent_rate_mps) ||
                 skyloop_config_f64(node, "failsafe.vertical_speed_gain", &p.failsafe_vertical_speed_gain);
    if (failed) {
        return -1;
    }
    p.gyroscopic_compensation = gyroscopic != 0.0;
    p.ticks_per_update = pid_attitude_ticks_per_update(rate_hz, p.dt_s);
    return pid_attitude_init(law, &p);
}

static int step(void *user, SkyloopTick *tick) {
    PidAttitudeLaw *law = user;
    const SkyloopVehicleState *state = skyloop_input(tick, "state");
    if (state == NULL) {
        skyloop_fail("no state at the tick");
        return -1;
    }
    pid_attitude_step(law, skyloop_tick(tick), state, skyloop_input(tick, "attitude_setpoint"),
                      skyloop_output(tick, "actuator"), skyloop_output(tick, "attitude_status"));
    return 0;
}

int main(void) {
    SkyloopNode *node = skyloop_node_open();
    if (node == NULL) {
        fprintf(stderr, "attitude-node: %s\n", skyloop_last_error());
        return 1;
    }
    PidAttitudeLaw law;
    int rc = configure(node, &law) == 0 ? skyloop_node_run(node, step, &law) : -1;
    if (rc != 0) {
        fprintf(stderr, "attitude-node: %s\n", skyloop_last_error());
    }
    skyloop_node_close(node);
    return rc == 0 ? 0 : 1;
}
