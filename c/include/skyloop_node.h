#ifndef SKYLOOP_NODE_H
#define SKYLOOP_NODE_H

/* Generated from the Rust sources by cbindgen (c/tests/header.rs): do not edit. */

#include <stdint.h>

/*
 The bits of `header.flags` a node reads or sets (skyloop_types::flags), written out for the
 header; checked against the Rust ones below.
 */
#define SKYLOOP_FLAG_VALID 1

#define SKYLOOP_FLAG_FAILSAFE (1 << 1)

#define SKYLOOP_FLAG_END (1 << 5)

#define SKYLOOP_FLAG_DISARMED (1 << 6)

#define SKYLOOP_FLAG_NON_FINITE (1 << 7)

/*
 The node the launcher started this process as (opaque).
 */
typedef struct SkyloopNode SkyloopNode;

/*
 One tick, during a step (opaque): its inputs, and the outputs the step fills.
 */
typedef struct SkyloopTick SkyloopTick;

/*
 A step: fills the tick's outputs from its inputs; 0 for success, anything else fails the
 run (with the last error set by the step through `skyloop_fail`, if any).
 */
typedef int (*SkyloopStep)(void *user, struct SkyloopTick *tick);

/*
 Leading header of every sample.
 */
typedef struct SkyloopHeader {
  /*
   Lockstep tick (simulation) or publish counter (real time).
   */
  uint64_t seq;
  /*
   Simulated time of the data, ns.
   */
  uint64_t t_sim_ns;
  /*
   `CLOCK_MONOTONIC` at publication, ns (latency stamps).
   */
  uint64_t t_pub_ns;
  /*
   Which node published it (see [`source`]).
   */
  uint32_t source;
  /*
   Validity and failsafe bits (see [`flags`]).
   */
  uint32_t flags;
} SkyloopHeader;

/*
 Rigid-body state of the vehicle (world frame z up, body frame z along thrust).
 */
typedef struct SkyloopVehicleState {
  struct SkyloopHeader header;
  /*
   Position in the world frame, m.
   */
  double p[3];
  /*
   Velocity in the world frame, m/s.
   */
  double v[3];
  /*
   Attitude, Hamilton `[w, x, y, z]`, rotating body to world.
   */
  double q[4];
  /*
   Angular velocity in the body frame, rad/s.
   */
  double omega[3];
} SkyloopVehicleState;

/*
 What the sensor stage gives the controllers (`[sensors]`; not published when it is off):
 the state as measured, each part as old as its sensor's delay, and the IMU's accelerometer.
 */
typedef struct SkyloopMeasurement {
  struct SkyloopHeader header;
  /*
   Position fix (mocap or GNSS), world frame, m: held between fixes.
   */
  double p[3];
  /*
   Velocity of the fix, world frame, m/s.
   */
  double v[3];
  /*
   Attitude (mocap, or the AHRS), Hamilton `[w, x, y, z]`, body to world.
   */
  double q[4];
  /*
   Gyroscope: body rate with its bias and noise, body frame, rad/s.
   */
  double omega[3];
  /*
   Accelerometer: specific force (acceleration less gravity), body frame, m/s².
   */
  double specific_force[3];
  /*
   The tick the position fix was true at (its time of validity, as GNSS receivers stamp
   it): an estimator fuses it there, `seq − fix_tick` ticks late.
   */
  uint64_t fix_tick;
} SkyloopMeasurement;

/*
 Wind at the vehicle: air velocity in the world frame.
 */
typedef struct SkyloopWind {
  struct SkyloopHeader header;
  /*
   Total air velocity (mean plus turbulence), world frame, m/s.
   */
  double velocity[3];
  /*
   The turbulent part alone, world frame, m/s.
   */
  double gust[3];
} SkyloopWind;

/*
 Position reference with feed-forward.
 */
typedef struct SkyloopReference {
  struct SkyloopHeader header;
  double p[3];
  double v[3];
  double a[3];
  /*
   Desired heading, rad.
   */
  double yaw;
} SkyloopReference;

/*
 Output of the position controller, input of the attitude controller.
 */
typedef struct SkyloopAttitudeSetpoint {
  struct SkyloopHeader header;
  /*
   Desired attitude, Hamilton `[w, x, y, z]`.
   */
  double q_d[4];
  /*
   Collective thrust, N.
   */
  double thrust;
  /*
   Desired body rate, rad/s (zero by Remark 4.5 for the paper's law).
   */
  double omega_d[3];
} SkyloopAttitudeSetpoint;

/*
 What the plant (or the vehicle) applies.
 */
typedef struct SkyloopActuatorCommand {
  struct SkyloopHeader header;
  /*
   Collective thrust along body z, N.
   */
  double thrust;
  /*
   Body torque, N·m.
   */
  double torque[3];
  /*
   Per-rotor thrusts, N, when [`flags::HAS_ROTORS`] is set.
   */
  double rotor_thrust[4];
} SkyloopActuatorCommand;

/*
 Internals of the controllers, for monitoring and the paper's figures.
 */
typedef struct SkyloopControllerStatus {
  struct SkyloopHeader header;
  /*
   Translational disturbance estimate Δ̂_T (or the baseline's integral/adaptive term), m/s².
   */
  double delta_t_hat[3];
  /*
   Rotational disturbance estimate Δ̂_R, N·m.
   */
  double delta_r_hat[3];
  /*
   Position sliding surface s.
   */
  double sliding_surface[3];
  /*
   Position tracking error e_1T = p - p_d, m.
   */
  double position_error[3];
  /*
   Attitude error q̃_v.
   */
  double attitude_error[3];
} SkyloopControllerStatus;

/*
 A ground-station command that passed every check of the gateway, for the mission node.
 Only the gateway publishes it; nothing unchecked ever reaches shared memory.
 */
typedef struct SkyloopGuidanceCommand {
  struct SkyloopHeader header;
  /*
   What to do (see [`command_kind`]).
   */
  uint32_t kind;
  /*
   [`command_kind::TRAJECTORY`]: the trajectory's code.
   */
  uint32_t trajectory;
  /*
   [`command_kind::GOTO`] and [`command_kind::TAKEOFF`]: target position, world frame, m.
   */
  double p[3];
  /*
   [`command_kind::GOTO`] and [`command_kind::TAKEOFF`]: target heading, rad.
   */
  double yaw;
  /*
   [`command_kind::ARM`]: 1 arms, 0 disarms.
   */
  uint32_t armed;
  /*
   Zero: keeps `station_seq` 8-byte aligned. Named as ROS 2 requires of a field (a lower-case
   letter first), since the log's schemas are read off these names.
   */
  uint32_t reserved;
  /*
   The ground station's sequence number of the command.
   */
  uint64_t station_seq;
} SkyloopGuidanceCommand;

/*
 The HIL bridge's view of the vehicle link, once a second and at every change of `state`.
 */
typedef struct SkyloopLinkStatus {
  struct SkyloopHeader header;
  /*
   See [`link_state`].
   */
  uint32_t state;
  /*
   The vehicle's current boot id; a change is a restart.
   */
  uint32_t boot;
  /*
   Vehicle restarts seen.
   */
  uint64_t restarts;
  /*
   States received, lost (missing numbers), duplicated, late (out of order), corrupt (refused).
   */
  uint64_t received;
  uint64_t lost;
  uint64_t duplicated;
  uint64_t late;
  uint64_t corrupt;
  /*
   Commands sent to the vehicle (held ones included).
   */
  uint64_t sent;
  /*
   One-way latency (half the round trip) p50 and p99 since the start, µs.
   */
  double latency_p50_us;
  double latency_p99_us;
  /*
   Arrival jitter p50 and p99 since the start, µs.
   */
  double jitter_p50_us;
  double jitter_p99_us;
} SkyloopLinkStatus;

/*
 Liveness of a node.
 */
typedef struct SkyloopHeartbeat {
  struct SkyloopHeader header;
  /*
   Process id of the node.
   */
  uint32_t pid;
  /*
   Node state (0 starting, 1 running, 2 failsafe, 3 stopping).
   */
  uint32_t state;
  /*
   Ticks handled since start.
   */
  uint64_t ticks;
} SkyloopHeartbeat;





/*
 The last error of this thread, as text (never NULL; empty if none).
 */
const char *skyloop_last_error(void);

/*
 Sets the last error, for a step that fails (then return non-zero).

 # Safety
 `message` is NULL or a NUL-terminated string.
 */
void skyloop_fail(const char *message);

/*
 Joins the run the launcher started this process into (from its environment). NULL on
 failure, with the reason in `skyloop_last_error()`.
 */
struct SkyloopNode *skyloop_node_open(void);

/*
 Frees a node.

 # Safety
 `node` is NULL or came from `skyloop_node_open` and is not used after.
 */
void skyloop_node_close(struct SkyloopNode *node);

/*
 A number of the run's resolved configuration by its dotted key (`controllers.pid.rate_p.0`
 for an array's element, `scenario.dt_s`; booleans read as 0 or 1). Returns 0 and writes
 `out`, or -1 with the last error set.

 # Safety
 `node` came from `skyloop_node_open`; `key` is a NUL-terminated string; `out` is writable.
 */
int skyloop_config_f64(const struct SkyloopNode *node, const char *key, double *out);

/*
 Runs the node until the flight ends, calling `step` once a tick. 0 when the flight ended,
 -1 on failure (the reason in `skyloop_last_error()`).

 # Safety
 `node` came from `skyloop_node_open`; `step` is a function that may be called with `user`.
 */
int skyloop_node_run(struct SkyloopNode *node, SkyloopStep step, void *user);

/*
 The tick a step answers.

 # Safety
 `tick` is the step's.
 */
uint64_t skyloop_tick(const struct SkyloopTick *tick);

/*
 The tick's sample of input `topic` (cast it to its type, e.g. `const SkyloopVehicleState *`),
 or NULL when there is none yet, when the graph does not publish it, or when the node does
 not read `topic`. A recorded input gives its newest sample.

 # Safety
 `tick` is the step's; `topic` is a NUL-terminated string.
 */
const void *skyloop_input(const struct SkyloopTick *tick, const char *topic);

/*
 The tick's sample of output `topic` to fill in (cast it to its type), zeroed on first use;
 NULL if the node has no such output. The runtime stamps its header's tick, time and source,
 and VALID unless the step sets `header.flags`; an output the step never asks for goes out
 invalid.

 # Safety
 `tick` is the step's; `topic` is a NUL-terminated string.
 */
void *skyloop_output(struct SkyloopTick *tick, const char *topic);

#endif  /* SKYLOOP_NODE_H */
