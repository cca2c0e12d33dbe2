/*
 * The PID attitude node; see pid_attitude_law.h. Every expression keeps the operand order and
 * the rounding steps of the Rust (and of nalgebra 0.35 underneath it), so that the output is
 * bit-identical, not merely close: a replay of a logged run can then check the port exactly.
 */

/* The Rust rounds every product before adding it. A fused multiply-add (clang contracts by
 * default, GCC in GNU mode, on targets that have FMA) would change the low bits. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

#include "pid_attitude_law.h"

#include <math.h>
#include <string.h>

/* What the controller believes about the vehicle (`Model`). */
typedef struct {
    double mass;
    double inertia[3];
    double gravity;
} Model;

/* Rust's `f as u64`: truncation, saturating at both ends, NaN to 0 (a plain C cast is
 * undefined out of range). */
static uint64_t saturating_u64(double x) {
    if (!(x > 0.0)) {
        return 0;
    }
    if (x >= 18446744073709551616.0) {
        return UINT64_MAX;
    }
    return (uint64_t)x;
}

static uint64_t saturating_sub(uint64_t a, uint64_t b) {
    return a > b ? a - b : 0;
}

/* `convert::quat`: a sample's [w, x, y, z] renormalised. nalgebra stores [x, y, z, w] and sums
 * the squares of a 4-vector pairwise, (x² + z²) + (y² + w²). */
static void quat_normalize(const double in[4], double out[4]) {
    double xz = in[1] * in[1] + in[3] * in[3];
    double yw = in[2] * in[2] + in[0] * in[0];
    double n = sqrt(xz + yw);
    for (int i = 0; i < 4; i++) {
        out[i] = in[i] / n;
    }
}

/* Hamilton product a ⊗ b, in nalgebra's term order. */
static void quat_mul(const double a[4], const double b[4], double out[4]) {
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

static void cross(const double a[3], const double b[3], double out[3]) {
    double x = a[1] * b[2] - a[2] * b[1];
    double y = a[2] * b[0] - a[0] * b[2];
    double z = a[0] * b[1] - a[1] * b[0];
    out[0] = x;
    out[1] = y;
    out[2] = z;
}

/* A unit quaternion applied to a vector, as nalgebra does it: t = 2 q_v × v,
 * q0 t + q_v × t + v. */
static void quat_rotate(const double q[4], const double v[3], double out[3]) {
    const double *qv = &q[1];
    double t[3], c[3];
    cross(qv, v, t);
    for (int i = 0; i < 3; i++) {
        t[i] = t[i] * 2.0;
    }
    cross(qv, t, c);
    for (int i = 0; i < 3; i++) {
        out[i] = t[i] * q[0] + c[i] + v[i];
    }
}

/* `node::believed_model`: the truth until the model error sets in at t, the wrong mass and
 * inertia after. */
static Model believed_model(const PidAttitudeParams *p, double t) {
    double mf = 1.0, jf = 1.0;
    if (t >= p->model_error_at_s) {
        mf = p->model_error_mass_factor;
        jf = p->model_error_inertia_factor;
    }
    Model m = {.mass = p->mass_kg * mf, .gravity = p->gravity_mps2};
    for (int i = 0; i < 3; i++) {
        m.inertia[i] = p->inertia_kgm2[i] * jf;
    }
    return m;
}

/* `Clock::header`: a valid sample of tick `tick` from the attitude node. */
static SkyloopHeader tick_header(uint64_t tick, double dt_s) {
    SkyloopHeader h = {
        .seq = tick,
        .t_sim_ns = saturating_u64(round((double)tick * dt_s * 1e9)),
        .source = PID_SOURCE_ATTITUDE,
        .flags = SKYLOOP_FLAG_VALID,
    };
    return h;
}

/* `failsafe::failsafe_setpoint`: level at the heading of `state`, and a vertical-speed loop
 * on the believed mass towards a gentle descent. */
static SkyloopAttitudeSetpoint failsafe_setpoint(const SkyloopVehicleState *state, const Model *model,
                                             const PidAttitudeParams *p) {
    double q[4];
    quat_normalize(state->q, q);
    /* The ZYX yaw as nalgebra's `euler_angles` gets it from the rotation matrix; at the gimbal
     * lock (|R20| = 1) it gives 0. */
    double w = q[0], i = q[1], j = q[2], k = q[3];
    double ww = w * w, ii = i * i, jj = j * j, kk = k * k;
    double ij = i * j * 2.0, wk = w * k * 2.0, wj = w * j * 2.0, ik = i * k * 2.0;
    double r00 = ww + ii - jj - kk;
    double r10 = wk + ij;
    double r20 = ik - wj;
    double yaw = 0.0;
    if (fabs(r20) < 1.0) {
        double c = cos(-asin(r20));
        yaw = atan2(r10 / c, r00 / c);
    }
    double accel = model->gravity +
                   p->failsafe_vertical_speed_gain * (-p->failsafe_descent_rate_mps - state->v[2]);
    SkyloopAttitudeSetpoint sp = {.header = state->header};
    sp.header.flags |= SKYLOOP_FLAG_FAILSAFE;
    /* from_euler_angles(0, 0, yaw), whose roll and pitch terms vanish exactly. */
    sp.q_d[0] = cos(yaw * 0.5);
    sp.q_d[3] = sin(yaw * 0.5);
    sp.thrust = model->mass * fmax(accel, 0.0);
    return sp;
}

/* `PidAttitude::step`: θ = 2 q̃_v, ω_cmd = q̃⁻¹ ω_d − k_att θ, e_ω = ω − ω_cmd,
 * Γ = Ĵ(−k_P e_ω − k_I ∫e_ω − k_D ė_ω) [+ ω × Ĵω]. */
static void law_update(PidAttitudeLaw *law, const double q[4], const double omega[3],
                       const double q_d[4], const double omega_d[3], const Model *model, double dt,
                       double torque[3], double delta_hat[3], double error[3]) {
    const PidAttitudeParams *g = &law->params;
    const double *j = model->inertia;
    double conj_q_d[4] = {q_d[0], -q_d[1], -q_d[2], -q_d[3]};
    double q_err[4];
    quat_mul(conj_q_d, q, q_err);
    /* The hemisphere q̃0 ≥ 0, so that the law never unwinds the long way round. */
    if (q_err[0] < 0.0) {
        for (int i = 0; i < 4; i++) {
            q_err[i] = -q_err[i];
        }
    }
    /* q̃ maps body to desired axes, so its inverse brings ω_d into the body frame. */
    double q_err_inv[4] = {q_err[0], -q_err[1], -q_err[2], -q_err[3]};
    double omega_d_body[3];
    quat_rotate(q_err_inv, omega_d, omega_d_body);

    double e_w[3], e_w_dot[3], integral_term[3], accel[3];
    for (int i = 0; i < 3; i++) {
        double theta = 2.0 * q_err[i + 1];
        double w_cmd = omega_d_body[i] - g->attitude_p[i] * theta;
        e_w[i] = omega[i] - w_cmd;
    }
    /* Backward difference, zero on the first update (no history yet). */
    for (int i = 0; i < 3; i++) {
        e_w_dot[i] = (law->has_previous_rate_error && dt > 0.0)
                         ? (e_w[i] - law->previous_rate_error[i]) / dt
                         : 0.0;
        law->previous_rate_error[i] = e_w[i];
    }
    law->has_previous_rate_error = true;
    for (int i = 0; i < 3; i++) {
        integral_term[i] = g->rate_i[i] * law->integral[i];
        accel[i] = -(g->rate_p[i] * e_w[i]) - integral_term[i] - g->rate_d[i] * e_w_dot[i];
    }
    /* Zeros rather than a skipped sum when off: adding +0 is what turns a −0 torque into +0. */
    double gyro[3] = {0.0, 0.0, 0.0};
    if (g->gyroscopic_compensation) {
        double jw[3] = {j[0] * omega[0], j[1] * omega[1], j[2] * omega[2]};
        cross(omega, jw, gyro);
    }
    for (int i = 0; i < 3; i++) {
        law->integral[i] += e_w[i] * dt;
        torque[i] = j[i] * accel[i] + gyro[i];
        delta_hat[i] = j[i] * integral_term[i];
        error[i] = q_err[i + 1];
    }
}

uint64_t pid_attitude_ticks_per_update(double rate_hz, double dt_s) {
    return saturating_u64(fmax(round(1.0 / (rate_hz * dt_s)), 1.0));
}

int pid_attitude_init(PidAttitudeLaw *law, const PidAttitudeParams *params) {
    if (params->ticks_per_update == 0 || !isfinite(params->dt_s) || !(params->dt_s > 0.0)) {
        return -1;
    }
    memset(law, 0, sizeof *law);
    law->params = *params;
    law->stale_after_ns = saturating_u64(params->failsafe_setpoint_timeout_s * 1e9);
    return 0;
}

void pid_attitude_step(PidAttitudeLaw *law, uint64_t tick, const SkyloopVehicleState *state,
                       const SkyloopAttitudeSetpoint *setpoint, SkyloopActuatorCommand *command_out,
                       SkyloopControllerStatus *status_out) {
    const PidAttitudeParams *p = &law->params;
    double t = (double)tick * p->dt_s;

    /* A setpoint's age is the plant's time since the state it was computed from, so that a
     * paused plant ages nothing. */
    SkyloopAttitudeSetpoint sp;
    if (setpoint != NULL && saturating_sub(state->header.t_sim_ns, setpoint->header.t_sim_ns) <=
                                law->stale_after_ns) {
        sp = *setpoint;
    } else {
        Model model = believed_model(p, t);
        sp = failsafe_setpoint(state, &model, p);
    }

    SkyloopActuatorCommand cmd;
    const double *delta_r_hat, *attitude_error;
    static const double zero3[3] = {0.0, 0.0, 0.0};
    if (sp.header.flags & SKYLOOP_FLAG_DISARMED) {
        /* Disarmed: no thrust, no torque, and the law stands still (nothing winds up on the
         * ground); it resumes from where it was when armed again. */
        memset(&cmd, 0, sizeof cmd);
        cmd.header = tick_header(tick, p->dt_s);
        cmd.header.flags |= SKYLOOP_FLAG_DISARMED;
        delta_r_hat = zero3;
        attitude_error = zero3;
    } else {
        if (tick % p->ticks_per_update == 0) {
            Model model = believed_model(p, t);
            double q[4], q_d[4];
            quat_normalize(state->q, q);
            quat_normalize(sp.q_d, q_d);
            SkyloopActuatorCommand fresh = {.thrust = sp.thrust};
            law_update(law, q, state->omega, q_d, sp.omega_d, &model,
                       p->dt_s * (double)p->ticks_per_update, fresh.torque,
                       law->last_delta_r_hat, law->last_attitude_error);
            law->last_command = fresh;
        } else {
            /* The thrust follows the latest setpoint even between attitude updates. */
            law->last_command.thrust = sp.thrust;
        }
        cmd = law->last_command;
        cmd.header = tick_header(tick, p->dt_s);
        delta_r_hat = law->last_delta_r_hat;
        attitude_error = law->last_attitude_error;
    }
    if (sp.header.flags & SKYLOOP_FLAG_FAILSAFE) {
        cmd.header.flags |= SKYLOOP_FLAG_FAILSAFE;
    }
    /* A law that overflowed must not pass for a vehicle with its motors off. */
    if (!(isfinite(cmd.torque[0]) && isfinite(cmd.torque[1]) && isfinite(cmd.torque[2]) &&
          isfinite(cmd.thrust))) {
        cmd.header.flags |= SKYLOOP_FLAG_NON_FINITE;
    }

    SkyloopControllerStatus status;
    memset(&status, 0, sizeof status);
    status.header = cmd.header;
    memcpy(status.delta_r_hat, delta_r_hat, sizeof status.delta_r_hat);
    memcpy(status.attitude_error, attitude_error, sizeof status.attitude_error);
    *command_out = cmd;
    *status_out = status;
}
