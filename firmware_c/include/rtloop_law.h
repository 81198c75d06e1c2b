/* rtloop fixed-point control laws: PD (14)/(5)/(6), PID and the adaptive PD (19)-(20).
 *
 * Bit-exact ports of control/fixed/controllers.py (FixedPD, FixedPID, FixedAPD): the same
 * int32 in give the same int32 out, the same next state and the same saturation count.
 * Portable C99, integers only (int32_t words, int64_t accumulators), no dynamic memory.
 *
 * Units, the controller's side (what `rtloop fixedpoint` calls the formats):
 *   q  joint positions, encoder counts (int32; RTLOOP_COUNTS_PER_REV per revolution)
 *   v  joint velocities, counts/s in Q.V (int32; V = RTLOOP_FRAC_VELOCITY)
 *   u  joint torques, torque units (int32; RTLOOP_TORQUE_UNIT_NM N m each)
 * The wire's units differ (0.1 N m torques, 0.001 rad/s velocities): convert with the
 * functions of rtloop_units.h, never by hand.
 *
 * Rounding (the only rule, everywhere): round half up, (x + 2^(s-1)) >> s on int64_t.
 * It needs >> of a negative value to be the arithmetic shift: implementation-defined in
 * C99, arithmetic on GCC, Clang, IAR and Arm Compiler (checked below at compile time).
 *
 * Overflow: every 64-bit expression is bounded by Python when it derives the constants
 * (a configuration whose bound fails is rejected there), so the C does not re-check it;
 * every narrowing to int32 and every state accumulator saturates and is counted in the
 * state's `saturations` (zero in the operating envelope).
 *
 * Parameters: one rtloop_fixed_params, built from the header `rtloop fixedpoint --format c`
 * writes, with RTLOOP_FIXED_PARAMS(table) of rtloop_fixed_params.h.
 */
#ifndef RTLOOP_LAW_H
#define RTLOOP_LAW_H

#include <stdint.h>

#if (-1 >> 1) != -1
#error "rtloop needs >> of a negative value to be the arithmetic shift"
#endif

#define RTLOOP_JOINTS 3

/* (raw * x + 2^(shift-1)) >> shift: a constant times an integer, rounded into a format. */
typedef struct {
    int32_t raw;
    uint8_t shift;
} rtloop_term;

typedef struct {
    /* counts -> 32-bit binary angle -> cos (control/fixed/trig.py) */
    int32_t counts_per_rev;
    int32_t phase_mult;
    uint8_t phase_shift;
    uint8_t cos_table_bits;        /* the table has 2^bits + 1 entries */
    const int32_t *cos_table;      /* cos in Q.C */
    uint8_t accumulator_frac;      /* T: the torque accumulator is torque units Q.T */
    int32_t setpoint[RTLOOP_JOINTS];       /* q0, counts */
    int32_t torque_limit[RTLOOP_JOINTS];   /* torque units */
    rtloop_term kp[RTLOOP_JOINTS], kd[RTLOOP_JOINTS], ki_dt[RTLOOP_JOINTS];
    rtloop_term gravity_known[2], gravity_nominal[2], gravity_payload[2];
    rtloop_term apd_r, apd_gv, apd_dm;
    uint8_t apd_m_shift, apd_em_shift, apd_sq_shift, apd_w_shift, apd_y_shift;
    int64_t apd_one, apd_scale_numerator, apd_payload_clamp, apd_payload0;
    int64_t pid_integral_clamp;
    /* wire <-> controller units (export.wire_conversions) */
    rtloop_term position_to_counts, counts_to_position;
    rtloop_term velocity_to_qv, qv_to_velocity;
    rtloop_term torque_to_units, units_to_torque;
} rtloop_fixed_params;

/* Which way a torque was clamped: -1 at -limit, 0 inside, +1 at +limit. */
typedef int8_t rtloop_limit_flag;

typedef struct {
    const rtloop_fixed_params *p;
    rtloop_term gravity[2];        /* g(q) = b1 cos q2 + b2 cos(q2 + q3) on joints 2, 3 */
    int64_t gravity_q0[RTLOOP_JOINTS];
    int at_setpoint;               /* eq. (6): gravity evaluated once, at q0 */
} rtloop_pd;

typedef struct { int32_t saturations; } rtloop_pd_state;

typedef struct {
    const rtloop_fixed_params *p;
    rtloop_term gravity[2];
    int has_gravity;
} rtloop_pid;

typedef struct {
    int64_t integral[RTLOOP_JOINTS];   /* z_i, torque units Q.T */
    int32_t saturations;
} rtloop_pid_state;

typedef struct {
    int64_t payload;                   /* m^, kg in the integrator format Q.(P+X) */
    int32_t saturations;
} rtloop_apd_state;

/* u = g(q) - Kp q~ - Kd qd, eqs. (5)/(14); at_setpoint != 0: g(q0), eq. (6).
 * gravity: two terms (p->gravity_nominal for "pd", your own for "pd_exact"). */
void rtloop_pd_init(rtloop_pd *law, const rtloop_fixed_params *p, const rtloop_term gravity[2],
                    int at_setpoint);
void rtloop_pd_reset(rtloop_pd_state *s);
void rtloop_pd_step(const rtloop_pd *law, rtloop_pd_state *s, const int32_t q[RTLOOP_JOINTS],
                    const int32_t v[RTLOOP_JOINTS], int32_t u[RTLOOP_JOINTS],
                    rtloop_limit_flag limited[RTLOOP_JOINTS]);

/* u = [g(q)] - Kp q~ - Kd qd - z, z+ = z + Ki dt q~ unless it deepens a limit (anti-windup);
 * gravity NULL: no feed-forward ("pid"), else two terms ("pid_g"). */
void rtloop_pid_init(rtloop_pid *law, const rtloop_fixed_params *p, const rtloop_term *gravity);
void rtloop_pid_reset(rtloop_pid_state *s);
void rtloop_pid_step(const rtloop_pid *law, rtloop_pid_state *s, const int32_t q[RTLOOP_JOINTS],
                     const int32_t v[RTLOOP_JOINTS], int32_t u[RTLOOP_JOINTS],
                     rtloop_limit_flag limited[RTLOOP_JOINTS]);

/* u = e_A(q) + e_B(q) m^ - Kp q~ - Kd qd                                          (19)
 * m^+ = m^ - beta dt e_B(q)^T [gamma qd + 2 q~ / (1 + 2 q~^T q~)]                  (20)
 * rtloop_apd_reset starts from the nominal payload (p->apd_payload0). */
void rtloop_apd_reset(const rtloop_fixed_params *p, rtloop_apd_state *s);
void rtloop_apd_step(const rtloop_fixed_params *p, rtloop_apd_state *s,
                     const int32_t q[RTLOOP_JOINTS], const int32_t v[RTLOOP_JOINTS],
                     int32_t u[RTLOOP_JOINTS], rtloop_limit_flag limited[RTLOOP_JOINTS]);

/* cos of a joint angle in counts, Q.C: the table lookup the laws use (trig.py). */
int32_t rtloop_cos_counts(const rtloop_fixed_params *p, int32_t q_counts);

/* (t.raw * x + 2^(t.shift-1)) >> t.shift in int64_t: the one product of the library. */
int64_t rtloop_term_apply(rtloop_term t, int64_t x);

#endif
