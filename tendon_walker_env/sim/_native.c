/*
 * Compiled per-tick core of the nominal controller (controller.NominalController) and of
 * the one stepping loop (simulation.Simulation.step, which the env, the rollouts and the
 * benchmarks all call).
 *
 * This file is a line-by-line port of the Python reference: every expression keeps the
 * operation order of controller.py, gait.py and sensors.py, so that both give the same
 * numbers bit for bit (tests/test_native.py runs them side by side).  Change one, change
 * the other.  Every constant of the reference arrives here as a parameter (its value is
 * written once, in Python); the only literals left are the minimum-jerk polynomial's
 * coefficients and divide-by-zero guards.
 *
 * No MuJoCo header is included: the caller passes opaque mjModel / mjData pointers, the
 * addresses of the MjData arrays read or written here, and the addresses of the seven
 * MuJoCo functions called here (mj_step, mj_inverse, mj_jac, mj_subtreeVel, mj_kinematics,
 * mj_comPos, mj_jacSubtreeCom) and of its global timer callback mjcb_time, from the
 * libmujoco the Python bindings loaded.  So this file does not depend on the layout of
 * MuJoCo's structs and builds without MuJoCo.
 *
 * Memory layout: the caller owns every buffer.  Parameters (set once) and state (set at
 * reset, advanced here) are flat double arrays whose fields are listed by the X-macros
 * below, as is the result of tw_env_step; tw_layout() returns their names, sizes and kinds
 * so that the Python side builds every name table from this one definition.  Integers and
 * booleans are stored as doubles.
 *
 * One context (one controller, one MjData) must not be used from two threads at once
 * (MuJoCo's mj_step on one MjData is not either); distinct contexts may run on distinct
 * threads together (see timers_off).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <pthread.h>

#define TW_LEG 6    /* leg joints: hip, knee, ankle of the left, then the right leg */
#define TW_MEAS 9   /* measured coordinates: root x, z, pitch, then the leg joints */
#define TW_SWITCH 4 /* foot switches: heel, toe of the left, then the right foot */
#define TW_NOISE 10 /* noise draws per tick: the encoders', then the gyro's (with latency
                       * jitter one more after them, the latency's: noise_per_tick) */
#define TW_MAX_JITTER 3 /* SensorConfig.latency_jitter_ticks at most */
#define TW_MAX_NU 16
#define TW_MAX_NV 64
#define TW_MAX_STRINGS 16
#define TW_JOINT_KINDS 3  /* model.LEG_JOINTS: hip, knee, ankle (HIP, KNEE, ANKLE below) */
#define TW_STRING_KINDS 3 /* model.STRINGS: achilles, knee_spring, hip_spring */
#define TW_PROFILE_DRAWS 32 /* gait.PROFILE_DRAWS: the random and levels profiles' draws */
#define PROFILE_SINGLE 0    /* gait.PROFILE_MODES indices */
#define PROFILE_RANDOM 2
#define PROFILE_LEVELS 3
#define TW_WARNINGS 3 /* the MuJoCo warnings that mean a diverged simulation */
#define HIP 0
#define KNEE 1
#define ANKLE 2

/* Parameters: X(name, size). */
#define TW_PARAMS(X)                                                                       \
    X(ideal, 1)                                                                            \
    X(depth, 1)                                                                            \
    X(latency_ticks, 1)                                                                    \
    X(jitter_ticks, 1)                                                                     \
    X(jitter_thresholds, 2 * TW_MAX_JITTER)                                                \
    X(noise_per_tick, 1)                                                                   \
    X(pos_adr, TW_MEAS)                                                                    \
    X(dof_adr, TW_MEAS)                                                                    \
    X(touch_adr, TW_SWITCH)                                                                \
    X(gyro_pitch_adr, 1)                                                                   \
    X(contact_threshold_n, 1)                                                              \
    X(encoder_step, TW_MEAS)                                                               \
    X(noise_std, TW_MEAS)                                                                  \
    X(gyro_noise_std_radps, 1)                                                             \
    X(filter_alpha, 1)                                                                     \
    X(qpos_adr, TW_MEAS)                                                                   \
    X(predict, 1)                                                                          \
    X(predict_substeps, 1)                                                                 \
    X(predict_depth, 1)                                                                    \
    X(control_period_s, 1)                                                                 \
    X(swing_time_s, 1)                                                                     \
    X(leg_length_m, 1)                                                                     \
    X(gravity_mps2, 1)                                                                     \
    X(thigh_m, 1)                                                                          \
    X(shank_m, 1)                                                                          \
    X(speed_alpha, 1)                                                                      \
    X(touchdown_min_tau, 1)                                                                \
    X(swing_restart_tau, 1)                                                                \
    X(phase_fraction_max, 1)                                                               \
    X(steady_cycles, 1)                                                                    \
    X(accel_mps2, 1)                                                                       \
    X(profile_mode, 1)                                                                     \
    X(hold_cycles, 1)                                                                      \
    X(profile_draws, 1)                                                                    \
    X(speed_max_mps, 1)                                                                    \
    X(speed_min_mps, 1)                                                                    \
    X(speed_ki_per_s, 1)                                                                   \
    X(speed_integral_max_mps2, 1)                                                          \
    X(step_speed_ki, 1)                                                                    \
    X(step_speed_max_fraction, 1)                                                          \
    X(step_speed_min_fraction, 1)                                                          \
    X(cadence_exponent, 1)                                                                 \
    X(cadence_reference_speed_mps, 1)                                                      \
    X(cadence_factor_range, 2)                                                             \
    X(placement_cd_per_m, 1)                                                               \
    X(placement_cv_per_mps, 1)                                                             \
    X(placement_ca_per_mps2, 1)                                                            \
    X(swing_thigh_tau, 1)                                                                  \
    X(swing_knee_peak_tau, 1)                                                              \
    X(swing_knee_extended_tau, 1)                                                          \
    X(swing_knee_touchdown_rad, 1)                                                         \
    X(swing_knee_flexion_rad, 1)                                                           \
    X(touchdown_leg_fraction, 1)                                                           \
    X(swing_foot_pitch_rad, 1)                                                             \
    X(swing_ankle_max_rad, 1)                                                              \
    X(stance_knee_settle_tau, 1)                                                           \
    X(stance_knee_flexion_rad, 1)                                                          \
    X(push_off_start_tau, 1)                                                               \
    X(trunk_lean_rad, 1)                                                                   \
    X(lean_per_mps, 1)                                                                     \
    X(max_lean_rad, 1)                                                                     \
    X(push_off_rad, 1)                                                                     \
    X(push_per_mps, 1)                                                                     \
    X(max_push_off_rad, 1)                                                                 \
    X(cop_gain_per_s, 1)                                                                   \
    X(pre_push_accel_mps2, 1)                                                              \
    X(pre_push_lead_s, 1)                                                                  \
    X(pre_push_cop, 1)                                                                     \
    X(pre_push_min_tau, 1)                                                                 \
    X(brake_guard, 1)                                                                      \
    X(capture_step, 1)                                                                     \
    X(capture_hip_m, 1)                                                                    \
    X(capture_time_s, 1)                                                                   \
    X(capture_behind_m, 1)                                                                 \
    X(capture_ahead_m, 1)                                                                  \
    X(capture_reach_m, 1)                                                                  \
    X(capture_backward_m, 1)                                                               \
    X(capture_backward_mps, 1)                                                             \
    X(governor_speed_mps, 1)                                                               \
    X(heel_x_m, 1)                                                                         \
    X(inverse_dynamics, 1)                                                                 \
    X(feedforward_substeps, 1)                                                             \
    X(nv, 1)                                                                               \
    X(nu, 1)                                                                               \
    X(measured_qpos, TW_MEAS)                                                              \
    X(measured_dofs, TW_MEAS)                                                              \
    X(leg_dofs, TW_LEG)                                                                    \
    X(root_x_dof, 1)                                                                       \
    X(root_z_dof, 1)                                                                       \
    X(foot_body, 2)                                                                        \
    X(trunk_body, 1)                                                                       \
    X(sole_depth_m, 1)                                                                     \
    X(cop_range_m, 2)                                                                      \
    X(friction, 1)                                                                         \
    X(torque_limit_nm, TW_LEG)                                                             \
    X(kp, 2 * TW_LEG)                                                                      \
    X(kd, 2 * TW_LEG)                                                                      \
    X(trunk_kp, 1)                                                                         \
    X(trunk_kd, 1)                                                                         \
    X(push_actuator, TW_LEG)                                                               \
    X(push_gain, TW_LEG)                                                                   \
    X(pull_actuator, TW_LEG)                                                               \
    X(pull_gain, TW_LEG)                                                                   \
    X(ctrl_low, TW_MAX_NU)                                                                 \
    X(ctrl_high, TW_MAX_NU)                                                                \
    X(timestep_s, 1)                                                                       \
    X(nq, 1)                                                                               \
    X(residual_per_action, TW_MAX_NU)                                                      \
    X(instability_warnings, TW_WARNINGS)                                                   \
    X(warning_stride, 1)                                                                   \
    X(string_count, 1)                                                                     \
    X(string_tendons, TW_MAX_STRINGS)                                                      \
    X(actuator_joint, TW_MAX_NU)   /* model.actuator_joints: HIP, KNEE or ANKLE */         \
    X(string_kind, TW_MAX_STRINGS) /* model.string_kinds: index in TW_STRING_KINDS */

/* State: X(name, size, kind).  The kind says how NativeController exposes the field, as
 * NominalController does: F a float, I an int, B a bool, A an array of the field's size,
 * U an array of one value per actuator (the first nu entries), P not at all (internal). */
#define TW_STATE(X)                                                                        \
    X(sensor_q, TW_MEAS, P)                                                                \
    X(sensor_qd, TW_MEAS, P)                                                               \
    X(sensor_q_estimate, TW_MEAS, P)                                                       \
    X(sensor_qd_estimate, TW_MEAS, P)                                                      \
    X(sensor_contact, TW_SWITCH, P)                                                        \
    X(sensor_head, 1, P)                                                                   \
    X(sensor_predictor_head, 1, P)                                                         \
    X(time_s, 1, F)                                                                        \
    X(step_time_s, 1, F)                                                                   \
    X(step_duration_s, 1, F)                                                               \
    X(swing_clock_s, 1, F)                                                                 \
    X(stance_side, 1, I)                                                                   \
    X(step_count, 1, I)                                                                    \
    X(cycle_count, 1, I)                                                                   \
    X(step_completed, 1, B)                                                                \
    X(cycle_completed, 1, B)                                                               \
    X(swing_restarts, 1, I)                                                                \
    X(swing_lifted, 1, P)                                                                  \
    X(ticks_since_feedforward, 1, P)                                                       \
    X(ramp_start_s, 1, P)                                                                  \
    X(ramp_start_speed_mps, 1, P)                                                          \
    X(ramp_end_speed_mps, 1, P)                                                            \
    X(ramp_accel_mps2, 1, P)                                                               \
    X(hold_speed_mps, 1, P)                                                                \
    X(segment, 1, P)                                                                       \
    X(hold_cycles_done, 1, P)                                                              \
    X(accel_draws, TW_PROFILE_DRAWS, P)                                                    \
    X(level_draws, TW_PROFILE_DRAWS, P)                                                    \
    X(phase, 1, F)                                                                         \
    X(target_speed_mps, 1, F)                                                              \
    X(target_accel_mps2, 1, F)                                                             \
    X(accel_demand_mps2, 1, F)                                                             \
    X(speed_integral_mps2, 1, F)                                                           \
    X(step_speed_offset_mps, 1, F)                                                         \
    X(step_speed_mps, 1, F)                                                                \
    X(step_start_x_m, 1, P)                                                                \
    X(cop_offset_m, 1, F)                                                                  \
    X(pre_push, 1, B)                                                                      \
    X(capture_point_m, 1, F)                                                               \
    X(capture_foot_m, 1, F)                                                                \
    X(capture_active, 1, B)                                                                \
    X(trunk_pitch_rad, 1, F)                                                               \
    X(trunk_pitch_rate_radps, 1, F)                                                        \
    X(forward_speed_mps, 1, F)                                                             \
    X(mean_speed_mps, 1, F)                                                                \
    X(reach_m, 2, P)                                                                       \
    X(com_speed_mps, 1, P)                                                                 \
    X(touchdown_speed_mps, 1, P)                                                           \
    X(touchdown_thigh_rad, 1, P)                                                           \
    X(trunk_lean_ref_rad, 1, F)                                                            \
    X(push_off_ref_rad, 1, F)                                                              \
    X(gait_duration_fraction, 1, F)                                                        \
    X(gait_placement_rad, 1, F)                                                            \
    X(gait_lean_rad, 1, F)                                                                 \
    X(swing_start_rad, 1, P)                                                               \
    X(swing_knee_start_rad, 1, P)                                                          \
    X(stance_knee_start_rad, 1, P)                                                         \
    X(q_meas, TW_LEG, A)                                                                   \
    X(qd_meas, TW_LEG, A)                                                                  \
    X(q_ref, TW_LEG, A)                                                                    \
    X(qd_ref, TW_LEG, A)                                                                   \
    X(qdd_ref, TW_LEG, A)                                                                  \
    X(tracking_error_rad, TW_LEG, A)                                                       \
    X(tau_feedback_nm, TW_LEG, A)                                                          \
    X(tau_feedforward_nm, TW_LEG, A)                                                       \
    X(tau_command_nm, TW_LEG, A)                                                           \
    X(command, TW_MAX_NU, U)

/* Context: X(name), every one a pointer.  Buffers of the caller, MuJoCo's objects and
 * arrays, and MuJoCo's functions. */
#define TW_CONTEXT(X)                                                                      \
    X(params)                                                                              \
    X(state)                                                                               \
    X(pos_history)     /* depth x TW_MEAS */                                               \
    X(gyro_history)    /* depth */                                                         \
    X(contact_history) /* depth x TW_SWITCH */                                             \
    X(command_history) /* predict_depth x nu: the predictor's applied commands */          \
    X(noise)           /* ticks x noise_per_tick standard normal draws */                  \
    X(model)                                                                               \
    X(data)                                                                                \
    X(sensordata)                                                                          \
    X(qpos)                                                                                \
    X(qvel)                                                                                \
    X(ctrl)                                                                                \
    X(actuator_force)                                                                      \
    X(actuator_velocity)                                                                   \
    X(subtree_com)                                                                         \
    X(subtree_linvel)                                                                      \
    X(warning_number)  /* &data.warning[0].number (ints, warning_stride apart) */          \
    X(residual)        /* nu: the last step's residual [actuator units] */                 \
    X(ten_length)                                                                          \
    X(tendon_stiffness)                                                                    \
    X(tendon_lengthspring) /* ntendon x 2 */                                               \
    X(id_model)                                                                            \
    X(id_data)                                                                             \
    X(id_qpos)                                                                             \
    X(id_qvel)                                                                             \
    X(id_qacc)                                                                             \
    X(id_qfrc_inverse)                                                                     \
    X(id_xpos)                                                                             \
    X(id_xmat)                                                                             \
    X(id_subtree_com)                                                                      \
    X(pr_model) /* the predictor's model and data (null without delay compensation) */     \
    X(pr_data)                                                                             \
    X(pr_qpos)                                                                             \
    X(pr_qvel)                                                                             \
    X(pr_ctrl)                                                                             \
    X(pr_qacc_warmstart)                                                                   \
    X(pr_warning_number) /* &pr_data.warning[0].number */                                  \
    X(mj_step)                                                                             \
    X(mj_inverse)                                                                          \
    X(mj_jac)                                                                              \
    X(mj_subtreeVel)                                                                       \
    X(mj_kinematics)                                                                       \
    X(mj_comPos)                                                                           \
    X(mj_jacSubtreeCom)                                                                    \
    X(mjcb_time) /* &mjcb_time, MuJoCo's global timer callback (see timers_off) */

/* Result of tw_env_step: X(name), one double each, in this order (simulation.StepResult
 * holds the same names in the same order; the Python side checks it at load).  Sums run
 * over every physics step of the env step and every actuator; positions are of the floating
 * base's root coordinates; COM values are the trunk subtree's (the whole walker) after
 * mj_subtreeVel.  com_z_m to x_velocity_mps are 0 when the step diverged.  An actuator's
 * positive power adds to its joint's <joint>_positive_work_j, its negative power (negated)
 * to <joint>_negative_work_j (both sides together; a non-finite power is skipped).  A
 * string's energy is sampled after every physics step (and once before the first); its
 * increments between samples add to <string>_stored_j, its decreases to
 * <string>_returned_j (both sides of the walker together; a non-finite change is
 * skipped). */
#define TW_RESULT(X)                                                                       \
    X(positive_work_j)   /* sum of max(force x velocity, 0) x timestep [J] */              \
    X(absolute_work_j)   /* sum of |force x velocity| x timestep [J] */                    \
    X(net_work_j)        /* sum of force x velocity x timestep [J] */                      \
    X(cycle_completed)   /* 1 if a walking cycle completed during the step */              \
    X(diverged)          /* 1 on an instability warning or a non-finite qpos / qvel */     \
    X(x_before_m)        /* root x before the step [m] */                                  \
    X(x_after_m)         /* root x after [m] */                                            \
    X(root_z_m)          /* root z after [m] */                                            \
    X(root_pitch_rad)    /* root pitch after [rad] */                                      \
    X(com_z_m)           /* COM height [m] */                                              \
    X(com_vx_mps)        /* COM forward velocity [m/s] */                                  \
    X(com_vz_mps)        /* COM vertical velocity [m/s] */                                 \
    X(string_energy_j)   /* elastic energy of the strings (model.string_energy_j) [J] */   \
    X(com_x_m)           /* COM forward position [m] */                                    \
    X(x_velocity_mps)    /* root x velocity [m/s] */                                       \
    X(hip_positive_work_j)    /* positive_work_j of the hip actuators alone [J] */         \
    X(knee_positive_work_j)   /* of the knee actuators [J] */                              \
    X(ankle_positive_work_j)  /* of the ankle actuators [J] */                             \
    X(hip_negative_work_j)    /* sum of max(-force x velocity, 0) x timestep, hip [J] */   \
    X(knee_negative_work_j)   /* of the knee actuators: absorbed work, >= 0 [J] */         \
    X(ankle_negative_work_j)  /* of the ankle actuators [J] */                             \
    X(achilles_stored_j)      /* the achilles strings' energy increments [J] */            \
    X(achilles_returned_j)    /* their decreases, a positive number [J] */                 \
    X(knee_spring_stored_j)   /* the knee springs' increments [J] */                       \
    X(knee_spring_returned_j) /* their decreases [J] */                                    \
    X(hip_spring_stored_j)    /* the hip springs' increments [J] */                        \
    X(hip_spring_returned_j)  /* their decreases [J] */

enum {
#define X(name, size) P_##name, P_##name##_last = P_##name + (size)-1,
    TW_PARAMS(X)
#undef X
        P_COUNT
};
enum {
#define X(name, size, kind) S_##name, S_##name##_last = S_##name + (size)-1,
    TW_STATE(X)
#undef X
        S_COUNT
};
enum {
#define X(name) R_##name,
    TW_RESULT(X)
#undef X
        R_COUNT
};

typedef struct {
#define X(name) void *name;
    TW_CONTEXT(X)
#undef X
} tw_context;

typedef void (*mj_step_fn)(const void *m, void *d);
typedef void (*mj_jac_fn)(const void *m, const void *d, double *jacp, double *jacr,
                          const double point[3], int body);

typedef void (*mj_jac_subtree_fn)(const void *m, void *d, double *jacp, int body);

#define STR_(x) #x
#define STR(x) STR_(x)

/* "params:name:size,...;state:name:size:kind,...;context:name,...;result:name,..." */
static const char LAYOUT[] = "params:"
#define X(name, size) #name ":" STR(size) ","
    TW_PARAMS(X)
#undef X
        ";state:"
#define X(name, size, kind) #name ":" STR(size) ":" #kind ","
            TW_STATE(X)
#undef X
                ";context:"
#define X(name) #name ","
                    TW_CONTEXT(X)
#undef X
                        ";result:"
#define X(name) #name ","
                            TW_RESULT(X)
#undef X
    ;

/* Python's min(a, b) / max(a, b): the first argument unless the second is strictly
 * smaller / larger (so NaN and -0.0 behave as in the reference). */
static inline double py_min(double a, double b) { return b < a ? b : a; }
static inline double py_max(double a, double b) { return b > a ? b : a; }
/* min(max(x, low), high) as written in the reference. */
static inline double py_clamp(double x, double low, double high) {
    return py_min(py_max(x, low), high);
}
/* ``low if x < low else high if x > high else x`` as written in the reference. */
static inline double clip(double x, double low, double high) {
    return x < low ? low : x > high ? high : x;
}

/* libm's pow, called as CPython's ``x ** 2`` calls it: through a pointer the compiler
 * cannot see through, so that it does not fold pow(x, 2.0) into x * x (they differ in
 * about one case in a thousand). */
static double (*volatile libm_pow)(double, double) = pow;

/* gait.blend: minimum-jerk move from start to end; returns angle, rate, acceleration. */
static void blend(double start, double end, double tau, double duration_s, double out[3]) {
    double s, ds, dds;
    if (tau <= 0.0) {
        s = 0.0, ds = 0.0, dds = 0.0;
    } else if (tau >= 1.0) {
        s = 1.0, ds = 0.0, dds = 0.0;
    } else {
        double t2 = tau * tau;
        s = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2);
        ds = 30.0 * t2 * libm_pow(1.0 - tau, 2.0);
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau);
    }
    double delta = end - start;
    out[0] = start + delta * s;
    out[1] = delta * ds / duration_s;
    out[2] = delta * dds / libm_pow(duration_s, 2.0);
}

/* Sum of the instability warnings' counters of the MjData whose warning[0].number is at
 * `number` (simulation.INSTABILITY_WARNINGS). */
static double warning_count(const tw_context *c, const int *number) {
    const double *p = c->params;
    double count = 0.0;
    for (int i = 0; i < TW_WARNINGS; i++)
        count += number[(int)p[P_instability_warnings + i] * (int)p[P_warning_stride]];
    return count;
}

/* predictor.DelayPredictor.predict: record the applied command in the ring's next row, then
 * carry the delayed estimate (sensor_q / sensor_qd) forward to the present on the
 * predictor's model; a prediction that diverged is not used. */
static void predict(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    int nu = (int)p[P_nu], nq = (int)p[P_nq], nv = (int)p[P_nv];
    int depth = (int)p[P_predict_depth];
    int head = (int)s[S_sensor_predictor_head] + 1;
    if (head == depth) head = 0;
    s[S_sensor_predictor_head] = head;
    double *commands = c->command_history;
    const double *ctrl = c->ctrl;
    for (int a = 0; a < nu; a++) commands[head * nu + a] = ctrl[a];
    double *qpos = c->pr_qpos, *qvel = c->pr_qvel, *pr_ctrl = c->pr_ctrl;
    double *q = s + S_sensor_q, *qd = s + S_sensor_qd;
    for (int i = 0; i < TW_MEAS; i++) {
        qpos[(int)p[P_qpos_adr + i]] = q[i];
        qvel[(int)p[P_dof_adr + i]] = qd[i];
    }
    double *warmstart = c->pr_qacc_warmstart;
    for (int i = 0; i < nv; i++) warmstart[i] = 0.0;
    double before = warning_count(c, c->pr_warning_number);
    int row = head + 1;
    if (row == depth) row = 0;
    int steps = 1, substeps = (int)p[P_predict_substeps]; /* first: the reading's own tick */
    mj_step_fn step = (mj_step_fn)c->mj_step;
    for (int k = 0; k < depth; k++) {
        for (int a = 0; a < nu; a++) pr_ctrl[a] = commands[row * nu + a];
        for (int j = 0; j < steps; j++) step(c->pr_model, c->pr_data);
        steps = substeps;
        row += 1;
        if (row == depth) row = 0;
    }
    if (warning_count(c, c->pr_warning_number) != before) return;
    for (int i = 0; i < nq; i++)
        if (!isfinite(qpos[i])) return;
    for (int i = 0; i < nv; i++)
        if (!isfinite(qvel[i])) return;
    for (int i = 0; i < TW_MEAS; i++) {
        q[i] = qpos[(int)p[P_qpos_adr + i]];
        qd[i] = qvel[(int)p[P_dof_adr + i]];
    }
}

/* sensors.MeasurementSystem.measure */
static void measure(const tw_context *c, const double *noise) {
    const double *p = c->params;
    double *s = c->state;
    const double *sensordata = c->sensordata;
    double *q = s + S_sensor_q, *qd = s + S_sensor_qd, *contact = s + S_sensor_contact;
    double threshold = p[P_contact_threshold_n];
    if (p[P_ideal] != 0.0) {
        const double *qvel = c->qvel;
        for (int i = 0; i < TW_MEAS; i++) {
            q[i] = sensordata[(int)p[P_pos_adr + i]];
            qd[i] = qvel[(int)p[P_dof_adr + i]];
        }
        for (int i = 0; i < TW_SWITCH; i++)
            contact[i] = sensordata[(int)p[P_touch_adr + i]] > threshold;
        return;
    }
    int depth = (int)p[P_depth];
    int head = (int)s[S_sensor_head] + 1;
    if (head == depth) head = 0;
    s[S_sensor_head] = head;
    /* Sample into row `head`: round((true + noise) / step) * step. */
    double *reading = (double *)c->pos_history + head * TW_MEAS;
    for (int i = 0; i < TW_MEAS; i++) {
        double r = p[P_noise_std + i] * noise[i];
        r = sensordata[(int)p[P_pos_adr + i]] + r;
        r = r / p[P_encoder_step + i];
        r = rint(r);
        reading[i] = r * p[P_encoder_step + i];
    }
    double *switches = (double *)c->contact_history + head * TW_SWITCH;
    for (int i = 0; i < TW_SWITCH; i++)
        switches[i] = sensordata[(int)p[P_touch_adr + i]] > threshold;
    double *gyro = c->gyro_history;
    gyro[head] =
        sensordata[(int)p[P_gyro_pitch_adr]] + p[P_gyro_noise_std_radps] * noise[TW_NOISE - 1];
    int age = (int)p[P_latency_ticks];
    int jitter = (int)p[P_jitter_ticks];
    if (jitter != 0) { /* this tick's latency: its last draw, binned */
        double draw = noise[(int)p[P_noise_per_tick] - 1];
        age -= jitter;
        for (int k = 0; k < 2 * jitter; k++)
            if (draw > p[P_jitter_thresholds + k]) age += 1;
        if (age < 0) age = 0;
    }
    int oldest = head - age; /* the reading taken age ticks ago */
    if (oldest < 0) oldest += depth;
    const double *delayed = (const double *)c->pos_history + oldest * TW_MEAS;
    double period = p[P_control_period_s], alpha = p[P_filter_alpha];
    double *q_est = s + S_sensor_q_estimate, *qd_est = s + S_sensor_qd_estimate;
    for (int i = 0; i < TW_MEAS; i++) {
        double rate = delayed[i] - q_est[i];
        rate = rate / period;
        rate = rate - qd_est[i];
        rate = rate * alpha;
        qd_est[i] = qd_est[i] + rate;
        q_est[i] = delayed[i];
    }
    qd_est[2] = gyro[oldest];
    for (int i = 0; i < TW_MEAS; i++) q[i] = q_est[i], qd[i] = qd_est[i];
    const double *delayed_switches = (const double *)c->contact_history + oldest * TW_SWITCH;
    for (int i = 0; i < TW_SWITCH; i++) contact[i] = delayed_switches[i];
    if (p[P_predict] != 0.0) predict(c);
}

/* NominalController._read_measurement */
static void read_measurement(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    for (int i = 0; i < TW_LEG; i++) {
        s[S_q_meas + i] = s[S_sensor_q + 3 + i];
        s[S_qd_meas + i] = s[S_sensor_qd + 3 + i];
    }
    s[S_trunk_pitch_rad] = s[S_sensor_q + 2];
    s[S_trunk_pitch_rate_radps] = s[S_sensor_qd + 2];
    s[S_forward_speed_mps] = s[S_sensor_qd + 0];
    s[S_mean_speed_mps] += p[P_speed_alpha] * (s[S_forward_speed_mps] - s[S_mean_speed_mps]);
}

/* NominalController._leg_reach_m */
static void leg_reach(const tw_context *c, const double *q, double reach[2]) {
    const double *p = c->params;
    double pitch = ((const double *)c->state)[S_trunk_pitch_rad], thigh_m = p[P_thigh_m], shank_m = p[P_shank_m];
    double left = pitch - q[HIP];
    double right = pitch - q[3 + HIP];
    double left_shank = left + q[KNEE];
    double right_shank = right + q[3 + KNEE];
    reach[0] = thigh_m * sin(left) + shank_m * sin(left_shank);
    reach[1] = thigh_m * sin(right) + shank_m * sin(right_shank);
}

/* NominalController._integrate_step_speed */
static void integrate_step_speed(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    double x_m = s[S_sensor_q + 0];
    s[S_step_speed_mps] = (x_m - s[S_step_start_x_m]) / py_max(s[S_step_time_s], 1e-9);
    s[S_step_start_x_m] = x_m;
    double grown = s[S_speed_integral_mps2] +
                   p[P_speed_ki_per_s] * (s[S_target_speed_mps] - s[S_step_speed_mps]);
    double bound = p[P_speed_integral_max_mps2];
    s[S_speed_integral_mps2] = py_clamp(grown, -bound, bound);
    double error = s[S_target_speed_mps] - s[S_step_speed_mps];
    grown = s[S_step_speed_offset_mps] + p[P_step_speed_ki] * error;
    bound = p[P_step_speed_max_fraction] * s[S_target_speed_mps];
    double low = -(p[P_step_speed_min_fraction] * s[S_target_speed_mps]);
    s[S_step_speed_offset_mps] = py_clamp(grown, low, bound);
}

/* gait.SpeedProfile._start_ramp */
static void start_ramp(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    long long k = (long long)s[S_segment] % (long long)p[P_profile_draws];
    double direction, end;
    if (p[P_profile_mode] == PROFILE_LEVELS) {
        end = s[S_level_draws + k];
        direction = end > s[S_hold_speed_mps] ? 1.0 : -1.0;
    } else {
        if (s[S_segment] == 0.0) {
            direction = p[P_accel_mps2] >= 0.0 ? 1.0 : -1.0;
        } else {
            direction = s[S_ramp_accel_mps2] > 0.0 ? -1.0 : 1.0;
        }
        end = direction > 0.0 ? p[P_speed_max_mps] : p[P_speed_min_mps];
    }
    double magnitude;
    if (p[P_profile_mode] == PROFILE_RANDOM || p[P_profile_mode] == PROFILE_LEVELS) {
        magnitude = s[S_accel_draws + k];
    } else {
        magnitude = fabs(p[P_accel_mps2]);
    }
    s[S_ramp_end_speed_mps] = end;
    s[S_ramp_accel_mps2] = direction * magnitude;
    s[S_ramp_start_speed_mps] = s[S_hold_speed_mps];
    s[S_ramp_start_s] = s[S_time_s];
    s[S_segment] += 1.0;
}

/* gait.SpeedProfile._end_ramp */
static void end_ramp(const tw_context *c, double end_mps) {
    const double *p = c->params;
    double *s = c->state;
    if (p[P_profile_mode] != PROFILE_SINGLE) {
        s[S_ramp_start_s] = NAN;
        s[S_hold_speed_mps] = end_mps;
        s[S_hold_cycles_done] = 0.0;
    }
}

/* gait.SpeedProfile.cycle_completed */
static void profile_cycle_completed(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    if (s[S_segment] == 0.0) {
        if (s[S_cycle_count] >= p[P_steady_cycles]) start_ramp(c);
    } else if (isnan(s[S_ramp_start_s])) {
        s[S_hold_cycles_done] += 1.0;
        if (s[S_hold_cycles_done] >= p[P_hold_cycles]) start_ramp(c);
    }
}

/* gait.NominalGait.step_duration_s: the cadence law. */
static double step_duration(const tw_context *c, double speed_mps) {
    const double *p = c->params;
    double ratio = py_max(speed_mps, 1e-9) / p[P_cadence_reference_speed_mps];
    double factor = libm_pow(ratio, -p[P_cadence_exponent]);
    return p[P_swing_time_s] * py_min(py_max(factor, p[P_cadence_factor_range]),
                                      p[P_cadence_factor_range + 1]);
}

/* NominalController._measure_capture_point, on the internal model at the measured state. */
static void measure_capture_point(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    double *qpos = c->id_qpos, *qvel = c->id_qvel;
    for (int i = 0; i < TW_MEAS; i++) {
        qpos[(int)p[P_measured_qpos + i]] = s[S_sensor_q + i];
        qvel[(int)p[P_measured_dofs + i]] = s[S_sensor_qd + i];
    }
    ((mj_step_fn)c->mj_kinematics)(c->id_model, c->id_data);
    ((mj_step_fn)c->mj_comPos)(c->id_model, c->id_data);
    int nv = (int)p[P_nv], trunk = (int)p[P_trunk_body];
    double jacp[3 * TW_MAX_NV];
    ((mj_jac_subtree_fn)c->mj_jacSubtreeCom)(c->id_model, c->id_data, jacp, trunk);
    double speed_mps = 0.0;
    for (int i = 0; i < nv; i++) speed_mps += jacp[i] * qvel[i];
    s[S_com_speed_mps] = speed_mps;
    double offset_m = ((const double *)c->id_subtree_com)[3 * trunk] - s[S_sensor_q + 0];
    s[S_capture_point_m] = offset_m + speed_mps * p[P_capture_time_s];
}

/* NominalController._steps_back */
static int steps_back(const tw_context *c, const double reach[2]) {
    const double *p = c->params;
    const double *s = c->state;
    int stance = (int)s[S_stance_side];
    double capture_m = s[S_capture_point_m];
    if (s[S_com_speed_mps] >= -p[P_capture_backward_mps] ||
        reach[stance] + capture_m >= -p[P_capture_backward_m])
        return 0;
    double foot_m = -reach[1 - stance]; /* the swing foot ahead of the hip */
    return capture_m - p[P_capture_behind_m] <= foot_m &&
           foot_m <= capture_m + p[P_capture_ahead_m];
}

/* NominalController._advance_phase */
static void advance_phase(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    double period = p[P_control_period_s];
    s[S_time_s] += period;
    s[S_step_time_s] += period;
    s[S_swing_clock_s] += period;
    s[S_step_completed] = 0.0;
    s[S_cycle_completed] = 0.0;
    int stance = (int)s[S_stance_side], swing = 1 - stance;
    const double *contact = s + S_sensor_contact;
    int touching = contact[2 * swing] != 0.0 || contact[2 * swing + 1] != 0.0;
    s[S_swing_lifted] = s[S_swing_lifted] != 0.0 || !touching;
    double *reach = s + S_reach_m;
    leg_reach(c, s + S_q_meas, reach);
    int ahead = -reach[swing] + reach[stance] > 0.0;
    if (p[P_capture_step] != 0.0) {
        measure_capture_point(c);
        if (!ahead) /* a step backward, when the body falls back past the stance foot */
            ahead = steps_back(c, reach);
    }
    double pitch = s[S_trunk_pitch_rad];
    if (touching && s[S_swing_lifted] != 0.0 && ahead &&
        s[S_step_time_s] >= p[P_touchdown_min_tau] * s[S_step_duration_s]) {
        s[S_swing_lifted] = 0.0;
        s[S_swing_start_rad] = s[S_q_meas + 3 * stance + HIP] - pitch;
        s[S_swing_knee_start_rad] = s[S_q_meas + 3 * stance + KNEE];
        s[S_stance_knee_start_rad] = s[S_q_meas + 3 * swing + KNEE];
        s[S_stance_side] = swing;
        integrate_step_speed(c);
        s[S_step_duration_s] =
            step_duration(c, s[S_target_speed_mps] + s[S_step_speed_offset_mps]) *
            (1.0 + s[S_gait_duration_fraction]);
        s[S_touchdown_speed_mps] = NAN;
        s[S_step_time_s] = 0.0;
        s[S_swing_clock_s] = 0.0;
        s[S_step_count] += 1.0;
        s[S_step_completed] = 1.0;
        if ((long long)s[S_step_count] % 2 == 0) {
            s[S_cycle_count] += 1.0;
            s[S_cycle_completed] = 1.0;
            profile_cycle_completed(c);
        }
    } else if (s[S_swing_clock_s] >= p[P_swing_restart_tau] * s[S_step_duration_s] &&
               (touching || !ahead)) {
        s[S_swing_lifted] = 0.0;
        s[S_swing_start_rad] = s[S_q_meas + 3 * swing + HIP] - pitch;
        s[S_swing_knee_start_rad] = s[S_q_meas + 3 * swing + KNEE];
        s[S_swing_clock_s] = 0.0;
        s[S_swing_restarts] += 1.0;
    }
    double half = py_min(s[S_step_time_s] / s[S_step_duration_s], p[P_phase_fraction_max]);
    s[S_phase] = 0.5 * ((double)((long long)s[S_step_count] % 2) + half);
}

/* gait.SpeedProfile.target */
static void speed_target(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    if (isnan(s[S_ramp_start_s]) || s[S_ramp_accel_mps2] == 0.0) {
        s[S_target_speed_mps] = s[S_hold_speed_mps], s[S_target_accel_mps2] = 0.0;
        return;
    }
    double accel = s[S_ramp_accel_mps2], end = s[S_ramp_end_speed_mps];
    double speed = s[S_ramp_start_speed_mps] + accel * py_max(s[S_time_s] - s[S_ramp_start_s], 0.0);
    if ((accel > 0.0 && speed >= end) || (accel < 0.0 && speed <= end)) {
        end_ramp(c, end);
        s[S_target_speed_mps] = end, s[S_target_accel_mps2] = 0.0;
    } else {
        s[S_target_speed_mps] = speed, s[S_target_accel_mps2] = accel;
    }
}

/* NominalController._capture_placement */
static double capture_placement(const tw_context *c, double placement) {
    const double *p = c->params;
    double *s = c->state;
    double hip_m = p[P_capture_hip_m];
    double capture_m = s[S_capture_point_m];
    double foot_m = hip_m * tan(placement);
    double window_m = py_min(py_max(foot_m, capture_m - p[P_capture_behind_m]),
                             capture_m + p[P_capture_ahead_m]);
    double reach_m = p[P_capture_reach_m];
    window_m = py_min(py_max(window_m, -reach_m), reach_m);
    s[S_capture_foot_m] = window_m;
    s[S_capture_active] = window_m != foot_m;
    if (window_m != foot_m) return atan2(window_m, hip_m);
    return placement;
}

/* NominalController._references (with gait.NominalGait's segments). */
static void references(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    double swing_time = s[S_step_duration_s]; /* this step's duration */
    double tau = s[S_step_time_s] / swing_time;
    double swing_tau = s[S_swing_clock_s] / swing_time;
    int stance = (int)s[S_stance_side];
    int st = 3 * stance, sw = 3 * (1 - stance);
    double pitch = s[S_trunk_pitch_rad], pitch_rate = s[S_trunk_pitch_rate_radps];
    const double *q = s + S_q_meas, *qd = s + S_qd_meas;
    double *q_ref = s + S_q_ref, *qd_ref = s + S_qd_ref, *qdd_ref = s + S_qdd_ref;
    double out[3];
    for (int i = 0; i < TW_LEG; i++) q_ref[i] = qd_ref[i] = qdd_ref[i] = 0.0;

    double step_speed = s[S_target_speed_mps] + s[S_step_speed_offset_mps];
    if (step_speed != s[S_touchdown_speed_mps]) {
        s[S_touchdown_speed_mps] = step_speed;
        double half_step_m = 0.5 * step_speed * swing_time;
        s[S_touchdown_thigh_rad] = atan2(half_step_m, p[P_touchdown_leg_fraction] * p[P_leg_length_m]);
    }
    double placement =
        s[S_touchdown_thigh_rad] + p[P_placement_cd_per_m] * s[S_reach_m + stance] +
        p[P_placement_cv_per_mps] * (s[S_forward_speed_mps] - s[S_target_speed_mps]) -
        p[P_placement_ca_per_mps2] * s[S_target_accel_mps2] + s[S_gait_placement_rad];
    if (p[P_capture_step] != 0.0) placement = capture_placement(c, placement);
    double thigh_tau = p[P_swing_thigh_tau];
    blend(s[S_swing_start_rad], placement, swing_tau / thigh_tau, thigh_tau * swing_time, out);
    q_ref[sw + HIP] = out[0] + pitch;
    qd_ref[sw + HIP] = out[1] + pitch_rate;
    qdd_ref[sw + HIP] = out[2];
    double peak_tau = p[P_swing_knee_peak_tau];
    if (swing_tau < peak_tau) {
        blend(s[S_swing_knee_start_rad], p[P_swing_knee_flexion_rad], swing_tau / peak_tau,
              peak_tau * swing_time, out);
    } else {
        double span = p[P_swing_knee_extended_tau] - peak_tau;
        double local = (swing_tau - peak_tau) / span;
        blend(p[P_swing_knee_flexion_rad], p[P_swing_knee_touchdown_rad], local,
              span * swing_time, out);
    }
    q_ref[sw + KNEE] = out[0], qd_ref[sw + KNEE] = out[1], qdd_ref[sw + KNEE] = out[2];
    double shank = pitch - q[sw + HIP] + q[sw + KNEE];
    double shank_rate = pitch_rate - qd[sw + HIP] + qd[sw + KNEE];
    double angle = shank - p[P_swing_foot_pitch_rad];
    if (angle > p[P_swing_ankle_max_rad]) {
        q_ref[sw + ANKLE] = p[P_swing_ankle_max_rad], qd_ref[sw + ANKLE] = 0.0;
    } else {
        q_ref[sw + ANKLE] = angle, qd_ref[sw + ANKLE] = shank_rate;
    }
    qdd_ref[sw + ANKLE] = 0.0;

    double speed_error = s[S_target_speed_mps] - s[S_mean_speed_mps];
    double lean = p[P_trunk_lean_rad] + p[P_lean_per_mps] * speed_error + s[S_gait_lean_rad];
    lean = py_clamp(lean, -p[P_max_lean_rad], p[P_max_lean_rad]);
    s[S_trunk_lean_ref_rad] = lean;
    double demand = s[S_target_accel_mps2] + p[P_cop_gain_per_s] * speed_error +
                    s[S_speed_integral_mps2];
    if (p[P_brake_guard] != 0.0 && s[S_forward_speed_mps] < s[S_target_speed_mps])
        demand = py_max(demand, s[S_target_accel_mps2]); /* no feedback braking when slow */
    s[S_accel_demand_mps2] = demand;
    double push = p[P_push_off_rad] + p[P_push_per_mps] * speed_error;
    s[S_push_off_ref_rad] = py_clamp(push, 0.0, p[P_max_push_off_rad]);
    q_ref[st + HIP] = (q[st + HIP] - pitch) + lean;
    qd_ref[st + HIP] = qd[st + HIP] - pitch_rate;
    double settle = p[P_stance_knee_settle_tau];
    blend(s[S_stance_knee_start_rad], p[P_stance_knee_flexion_rad], tau / settle,
          settle * swing_time, out);
    q_ref[st + KNEE] = out[0], qd_ref[st + KNEE] = out[1], qdd_ref[st + KNEE] = out[2];
    shank = pitch - q[st + HIP] + q[st + KNEE];
    shank_rate = pitch_rate - qd[st + HIP] + qd[st + KNEE];
    double span = 1.0 - p[P_push_off_start_tau];
    double local = (tau - p[P_push_off_start_tau]) / span;
    blend(0.0, s[S_push_off_ref_rad], local, span * swing_time, out);
    q_ref[st + ANKLE] = shank - out[0];
    qd_ref[st + ANKLE] = shank_rate - out[1];
    qdd_ref[st + ANKLE] = -out[2];
}

/* NominalController._pre_push_active: on the internal model, whose qpos and qvel are the
 * measured state. */
static int pre_push_active(const tw_context *c) {
    const double *p = c->params;
    const double *s = c->state;
    if (s[S_swing_lifted] == 0.0 ||
        s[S_swing_clock_s] < p[P_pre_push_min_tau] * s[S_step_duration_s])
        return 0;
    ((mj_step_fn)c->mj_kinematics)(c->id_model, c->id_data);
    ((mj_step_fn)c->mj_comPos)(c->id_model, c->id_data);
    int body = (int)p[P_foot_body + 1 - (int)s[S_stance_side]];
    const double *pos = (const double *)c->id_xpos + 3 * body;
    const double *rot = (const double *)c->id_xmat + 9 * body;
    double heel = p[P_heel_x_m], sole = p[P_sole_depth_m];
    double point[3] = {
        pos[0] + sole * rot[2] + heel * rot[0],
        pos[1] + sole * rot[5] + heel * rot[3],
        pos[2] + sole * rot[8] + heel * rot[6],
    };
    int nv = (int)p[P_nv];
    double jacp[3 * TW_MAX_NV];
    ((mj_jac_fn)c->mj_jac)(c->id_model, c->id_data, jacp, NULL, point, body);
    const double *jac_z = jacp + 2 * nv, *qvel = c->id_qvel;
    double vertical_mps = 0.0;
    for (int i = 0; i < nv; i++) vertical_mps += jac_z[i] * qvel[i];
    if (vertical_mps >= -1e-6) return 0;
    return point[2] / -vertical_mps < p[P_pre_push_lead_s];
}

/* NominalController._feedforward */
static void feedforward(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    double *ff = s + S_tau_feedforward_nm;
    if (p[P_inverse_dynamics] == 0.0) {
        for (int i = 0; i < TW_LEG; i++) ff[i] = 0.0;
        return;
    }
    double *qpos = c->id_qpos, *qvel = c->id_qvel, *qacc = c->id_qacc;
    for (int i = 0; i < TW_MEAS; i++) {
        qpos[(int)p[P_measured_qpos + i]] = s[S_sensor_q + i];
        qvel[(int)p[P_measured_dofs + i]] = s[S_sensor_qd + i];
    }
    int nv = (int)p[P_nv];
    for (int i = 0; i < nv; i++) qacc[i] = 0.0;
    qacc[(int)p[P_root_x_dof]] = s[S_accel_demand_mps2];
    int push = p[P_pre_push_accel_mps2] > 0.0 && pre_push_active(c);
    s[S_pre_push] = push;
    if (push) qacc[(int)p[P_root_z_dof]] = p[P_pre_push_accel_mps2];
    for (int i = 0; i < TW_LEG; i++) qacc[(int)p[P_leg_dofs + i]] = s[S_qdd_ref + i];
    ((mj_step_fn)c->mj_inverse)(c->id_model, c->id_data);
    const double *frc = c->id_qfrc_inverse;
    int body = (int)p[P_foot_body + (int)s[S_stance_side]];
    const double *pos = (const double *)c->id_xpos + 3 * body;
    const double *rot = (const double *)c->id_xmat + 9 * body;
    const double *com = (const double *)c->id_subtree_com + 3 * (int)p[P_trunk_body];
    double sole = p[P_sole_depth_m];
    double height_m = py_max(com[2] - pos[2] - sole * rot[8], 1e-6);
    double low = p[P_cop_range_m], high = p[P_cop_range_m + 1], cop;
    if (push) { /* the pre-emptive push-off: a fixed point of the support */
        cop = low + p[P_pre_push_cop] * (high - low);
    } else {
        double shift = -s[S_accel_demand_mps2] * height_m / p[P_gravity_mps2];
        cop = py_clamp(shift, low, high);
    }
    s[S_cop_offset_m] = cop;
    double point[3] = {
        pos[0] + sole * rot[2] + cop * rot[0],
        pos[1] + sole * rot[5] + cop * rot[3],
        pos[2] + sole * rot[8] + cop * rot[6],
    };
    double vertical_n = frc[(int)p[P_root_z_dof]];
    double lean = (com[0] - point[0]) / py_max(com[2] - point[2], 1e-6);
    double friction = p[P_friction];
    double horizontal_n = vertical_n * py_clamp(lean, -friction, friction);
    double jacp[3 * TW_MAX_NV];
    ((mj_jac_fn)c->mj_jac)(c->id_model, c->id_data, jacp, NULL, point, body);
    const double *jac_x = jacp, *jac_z = jacp + 2 * nv;
    for (int i = 0; i < TW_LEG; i++) {
        int dof = (int)p[P_leg_dofs + i];
        double limit = p[P_torque_limit_nm + i];
        double tau = frc[dof] - jac_x[dof] * horizontal_n - jac_z[dof] * vertical_n;
        ff[i] = tau < -limit ? -limit : tau > limit ? limit : tau;
    }
}

/* NominalController._regulate */
static void regulate(const tw_context *c) {
    const double *p = c->params;
    double *s = c->state;
    int stance = (int)s[S_stance_side];
    int st = 3 * stance, sw = 3 * (1 - stance);
    const double *kp = p + P_kp + TW_LEG * stance, *kd = p + P_kd + TW_LEG * stance;
    const double *q = s + S_q_meas, *qd = s + S_qd_meas;
    double *error = s + S_tracking_error_rad, *fb = s + S_tau_feedback_nm;
    for (int i = 0; i < TW_LEG; i++) {
        error[i] = s[S_q_ref + i] - q[i];
        double rate_error = s[S_qd_ref + i] - qd[i];
        fb[i] = kp[i] * error[i] + kd[i] * rate_error;
    }
    double trunk = p[P_trunk_kp] * (s[S_trunk_lean_ref_rad] - s[S_trunk_pitch_rad]) -
                   p[P_trunk_kd] * s[S_trunk_pitch_rate_radps];
    fb[st + HIP] = trunk - fb[sw + HIP];
    int nu = (int)p[P_nu];
    double out[TW_MAX_NU];
    for (int a = 0; a < nu; a++) out[a] = 0.0;
    for (int i = 0; i < TW_LEG; i++) {
        double limit = p[P_torque_limit_nm + i];
        double t = s[S_tau_feedforward_nm + i] + fb[i];
        t = t < -limit ? -limit : t > limit ? limit : t;
        s[S_tau_command_nm + i] = t;
        int push = (int)p[P_push_actuator + i], pull = (int)p[P_pull_actuator + i];
        if (t > 0.0) {
            out[push] += t * p[P_push_gain + i];
        } else if (t < 0.0) {
            out[pull] += t * p[P_pull_gain + i];
        } else if (t != t) { /* NaN reaches both actuators of the joint */
            out[push] = out[pull] = t;
        }
    }
    for (int a = 0; a < nu; a++)
        s[S_command + a] = clip(out[a], p[P_ctrl_low + a], p[P_ctrl_high + a]);
}

/* NominalController.update after the noise is drawn: one control tick. */
static void tick(const tw_context *c, const double *noise) {
    const double *p = c->params;
    double *s = c->state;
    measure(c, noise);
    read_measurement(c);
    advance_phase(c);
    speed_target(c);
    if (0.0 < p[P_governor_speed_mps] && p[P_governor_speed_mps] < s[S_target_speed_mps]) {
        s[S_target_speed_mps] = p[P_governor_speed_mps]; /* the speed governor */
        s[S_target_accel_mps2] = 0.0;
    }
    references(c);
    if (s[S_ticks_since_feedforward] >= p[P_feedforward_substeps] - 1.0) {
        feedforward(c);
        s[S_ticks_since_feedforward] = 0.0;
    } else {
        s[S_ticks_since_feedforward] += 1.0;
    }
    regulate(c);
}

/* Exported API (called through ctypes). */

const char *tw_layout(void) { return LAYOUT; }

int tw_sizes(int *out) {
    out[0] = P_COUNT, out[1] = S_COUNT, out[2] = (int)(sizeof(tw_context) / sizeof(void *));
    out[3] = TW_MAX_NU, out[4] = TW_MAX_NV, out[5] = TW_NOISE, out[6] = TW_WARNINGS;
    out[7] = R_COUNT;
    return 0;
}

/* MuJoCo times each stage of its pipeline into mjData.timer through the global callback
 * mjcb_time, which the Python bindings install: two clock reads per stage, 6.5 % of an env
 * step of this walker in a perf profile.  The compiled entry points run MuJoCo with the
 * callback unset and put it back before they return, so their calls add no durations to
 * mjData.timer (its counts still advance; nothing else changes: the timers only record).
 * The callback is a process global and envs step on several threads at once
 * (training.vec_env.WalkerVecEnv; ctypes releases the GIL for these calls): a count of the
 * compiled calls in progress, under a mutex, unsets it at the first and puts it back at the
 * last, so no call runs with it set and it is never lost. */
static pthread_mutex_t timers_lock = PTHREAD_MUTEX_INITIALIZER;
static int timers_users = 0;
static void *timers_saved = NULL;

static void timers_off(const tw_context *c) {
    pthread_mutex_lock(&timers_lock);
    if (timers_users++ == 0) {
        void **callback = (void **)c->mjcb_time;
        timers_saved = *callback;
        *callback = NULL;
    }
    pthread_mutex_unlock(&timers_lock);
}

static void timers_on(const tw_context *c) {
    pthread_mutex_lock(&timers_lock);
    if (--timers_users == 0) *(void **)c->mjcb_time = timers_saved;
    pthread_mutex_unlock(&timers_lock);
}

/* One control tick; the noise of this tick is the first noise_per_tick entries of
 * context.noise. */
void tw_tick(const tw_context *c) {
    timers_off(c);
    tick(c, (const double *)c->noise);
    timers_on(c);
}

static double instability_count(const tw_context *c) {
    return warning_count(c, c->warning_number);
}

/* The residual of an action: residual = clip(action, -1, 1) * residual_per_action.
 * Returns 0, or 1 + the index of the first non-finite element (then nothing is written). */
int tw_set_action(const tw_context *c, const double *action) {
    const double *p = c->params;
    int nu = (int)p[P_nu];
    for (int a = 0; a < nu; a++)
        if (!isfinite(action[a])) return 1 + a;
    double *residual = c->residual;
    for (int a = 0; a < nu; a++) {
        double u = action[a] < -1.0 ? -1.0 : action[a];
        residual[a] = (u > 1.0 ? 1.0 : u) * p[P_residual_per_action + a];
    }
    return 0;
}

/* The elastic energy of string i alone, as model.string_energy_j computes it for one
 * tendon: 0.5 x stiffness x stretch^2 beyond the slack length [J]. */
static double string_energy(const tw_context *c, int i) {
    const double *p = c->params;
    const double *length = c->ten_length, *stiffness = c->tendon_stiffness;
    const double *spring = c->tendon_lengthspring;
    int t = (int)p[P_string_tendons + i];
    double stretch = length[t] - spring[2 * t + 1];
    return stretch > 0.0 ? 0.5 * (stiffness[t] * stretch * stretch) : 0.0;
}

static const int joint_results[TW_JOINT_KINDS] = {
    R_hip_positive_work_j, R_knee_positive_work_j, R_ankle_positive_work_j};
static const int joint_negative_results[TW_JOINT_KINDS] = {
    R_hip_negative_work_j, R_knee_negative_work_j, R_ankle_negative_work_j};
static const int stored_results[TW_STRING_KINDS] = {
    R_achilles_stored_j, R_knee_spring_stored_j, R_hip_spring_stored_j};
static const int returned_results[TW_STRING_KINDS] = {
    R_achilles_returned_j, R_knee_spring_returned_j, R_hip_spring_returned_j};

/* One env step of simulation.Simulation.step, with the residual of tw_set_action:
 * `ticks` control ticks, each followed by `substeps` mj_step calls with
 * ctrl = clip(command + residual, ctrlrange) (tick k uses noise row k); then the divergence
 * check and, if the state is sound, mj_subtreeVel.  Writes the R_COUNT values TW_RESULT
 * names into `out`. */
static void env_step(const tw_context *c, int ticks, int substeps, double *out) {
    const double *p = c->params;
    double *s = c->state;
    int nu = (int)p[P_nu];
    const double *residual = c->residual;
    double *ctrl = c->ctrl, *qpos = c->qpos;
    const double *force = c->actuator_force, *velocity = c->actuator_velocity, *qvel = c->qvel;
    int root_x = (int)p[P_measured_qpos], root_z = (int)p[P_measured_qpos + 1];
    int root_pitch = (int)p[P_measured_qpos + 2];
    double timestep = p[P_timestep_s], positive = 0.0, absolute = 0.0, net = 0.0;
    double warnings_before = instability_count(c);
    out[R_x_before_m] = qpos[root_x];
    int cycle_done = 0;
    /* The energy flow: positive and negative work per joint kind, string energy per
     * string kind. */
    int joint[TW_MAX_NU], kind[TW_MAX_STRINGS], strings = (int)p[P_string_count];
    double joint_positive[TW_JOINT_KINDS] = {0.0}, joint_negative[TW_JOINT_KINDS] = {0.0};
    double string_before[TW_MAX_STRINGS];
    double stored[TW_STRING_KINDS] = {0.0}, returned[TW_STRING_KINDS] = {0.0};
    for (int a = 0; a < nu; a++) joint[a] = (int)p[P_actuator_joint + a];
    for (int i = 0; i < strings; i++) {
        kind[i] = (int)p[P_string_kind + i];
        string_before[i] = string_energy(c, i);
    }
    mj_step_fn step = (mj_step_fn)c->mj_step;
    for (int k = 0; k < ticks; k++) {
        tick(c, (const double *)c->noise + k * (int)p[P_noise_per_tick]);
        for (int a = 0; a < nu; a++) {
            double u = s[S_command + a] + residual[a];
            u = u < p[P_ctrl_low + a] ? p[P_ctrl_low + a] : u;
            ctrl[a] = u > p[P_ctrl_high + a] ? p[P_ctrl_high + a] : u;
        }
        for (int j = 0; j < substeps; j++) {
            step(c->model, c->data);
            for (int a = 0; a < nu; a++) {
                double power = force[a] * velocity[a];
                if (!isfinite(power)) continue; /* a diverged step counts finite powers */
                if (power > 0.0) {
                    positive += power;
                    joint_positive[joint[a]] += power;
                } else if (power < 0.0) {
                    joint_negative[joint[a]] -= power;
                }
                absolute += fabs(power);
                net += power;
            }
            for (int i = 0; i < strings; i++) {
                double energy = string_energy(c, i);
                double change = energy - string_before[i];
                string_before[i] = energy;
                if (!isfinite(change)) continue;
                if (change > 0.0) {
                    stored[kind[i]] += change;
                } else if (change < 0.0) {
                    returned[kind[i]] -= change;
                }
            }
        }
        cycle_done |= s[S_cycle_completed] != 0.0;
    }
    int diverged = instability_count(c) > warnings_before;
    for (int i = 0, nq = (int)p[P_nq]; i < nq; i++) diverged |= !isfinite(qpos[i]);
    for (int i = 0, nv = (int)p[P_nv]; i < nv; i++) diverged |= !isfinite(qvel[i]);
    out[R_positive_work_j] = positive * timestep;
    out[R_absolute_work_j] = absolute * timestep;
    out[R_net_work_j] = net * timestep;
    out[R_cycle_completed] = cycle_done;
    out[R_diverged] = diverged;
    out[R_x_after_m] = qpos[root_x], out[R_root_z_m] = qpos[root_z];
    out[R_root_pitch_rad] = qpos[root_pitch];
    for (int j = 0; j < TW_JOINT_KINDS; j++) {
        out[joint_results[j]] = joint_positive[j] * timestep;
        out[joint_negative_results[j]] = joint_negative[j] * timestep;
    }
    for (int k = 0; k < TW_STRING_KINDS; k++) {
        out[stored_results[k]] = stored[k];
        out[returned_results[k]] = returned[k];
    }
    for (int i = R_com_z_m; i <= R_x_velocity_mps; i++) out[i] = 0.0;
    if (!diverged) {
        ((mj_step_fn)c->mj_subtreeVel)(c->model, c->data);
        int trunk = (int)p[P_trunk_body];
        const double *com = (const double *)c->subtree_com + 3 * trunk;
        const double *com_velocity = (const double *)c->subtree_linvel + 3 * trunk;
        out[R_com_z_m] = com[2];
        out[R_com_vx_mps] = com_velocity[0];
        out[R_com_vz_mps] = com_velocity[2];
        const double *length = c->ten_length, *stiffness = c->tendon_stiffness;
        const double *spring = c->tendon_lengthspring;
        double energy = 0.0;
        for (int i = 0, n = (int)p[P_string_count]; i < n; i++) {
            int t = (int)p[P_string_tendons + i];
            double stretch = length[t] - spring[2 * t + 1]; /* only beyond the slack length */
            if (stretch > 0.0) energy += stiffness[t] * stretch * stretch;
        }
        out[R_string_energy_j] = 0.5 * energy;
        out[R_com_x_m] = com[0];
        out[R_x_velocity_mps] = qvel[(int)p[P_measured_dofs]];
    }
}

void tw_env_step(const tw_context *c, int ticks, int substeps, double *out) {
    timers_off(c);
    env_step(c, ticks, substeps, out);
    timers_on(c);
}

/* A module object, so that the library can be found with importlib like any extension. */
static struct PyModuleDef native_module = {
    PyModuleDef_HEAD_INIT, "_native",
    "Compiled controller tick and env inner loop; used through tendon_walker_env.native.", -1,
    NULL, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&native_module); }
