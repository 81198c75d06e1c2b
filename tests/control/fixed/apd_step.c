/* The adaptive PD step of control/fixed/controllers.py (FixedAPD.step), ported to C99 on the
 * header of `rtloop fixedpoint --format c --table`. Reads "q0 q1 q2 v0 v1 v2 payload" lines,
 * prints "u0 u1 u2 payload saturations". */
#include <stdint.h>
#include <stdio.h>
#include "rtloop_fixed.h"

#if RTLOOP_PHASE_SHIFT != 0
#error "this port assumes a power-of-two counts_per_rev"
#endif

#define HALF(s) ((s) > 0 ? (1LL << ((s) - 1)) : 0LL)
#define RS(x, s) (((int64_t)(x) + HALF(s)) >> (s))   /* round half up, arithmetic shift */

static int32_t sat32(int64_t x, int *n) {
    if (x > INT32_MAX) { ++*n; return INT32_MAX; }
    if (x < INT32_MIN) { ++*n; return INT32_MIN; }
    return (int32_t)x;
}

static int32_t cos_counts(int32_t q) {
    int64_t r = q % RTLOOP_COUNTS_PER_REV;
    if (r < 0) r += RTLOOP_COUNTS_PER_REV;
    uint32_t ph = (uint32_t)(r * RTLOOP_PHASE_MULT);
    const int lo = 32 - RTLOOP_TRIG_TABLE_BITS;
    uint32_t i = ph >> lo;
    int32_t a = rtloop_cos_table[i];
    int64_t d = (int64_t)(rtloop_cos_table[i + 1] - a) * (int64_t)(ph & ((1u << lo) - 1u));
    return a + (int32_t)RS(d, lo);
}

static void apd_step(const int32_t q[3], const int32_t v[3], int64_t *payload, int32_t u[3],
                     int *n) {
    const int32_t q0[3] = {RTLOOP_SETPOINT_0, RTLOOP_SETPOINT_1, RTLOOP_SETPOINT_2};
    const int32_t kp[3] = {RTLOOP_KP_0, RTLOOP_KP_1, RTLOOP_KP_2};
    const int32_t kd[3] = {RTLOOP_KD_0, RTLOOP_KD_1, RTLOOP_KD_2};
    const int kps[3] = {RTLOOP_KP_0_SHIFT, RTLOOP_KP_1_SHIFT, RTLOOP_KP_2_SHIFT};
    const int kds[3] = {RTLOOP_KD_0_SHIFT, RTLOOP_KD_1_SHIFT, RTLOOP_KD_2_SHIFT};
    int32_t e[3], x[3];
    int64_t acc[3];
    for (int i = 0; i < 3; ++i) {
        e[i] = sat32((int64_t)q[i] - q0[i], n);
        acc[i] = -RS((int64_t)kp[i] * e[i], kps[i]) - RS((int64_t)kd[i] * v[i], kds[i]);
    }
    int32_t c2 = cos_counts(q[1]);
    int32_t c23 = cos_counts(sat32((int64_t)q[1] + q[2], n));
    int64_t t2 = RS((int64_t)RTLOOP_GRAVITY_KNOWN_B2 * c23, RTLOOP_GRAVITY_KNOWN_B2_SHIFT);
    acc[1] += RS((int64_t)RTLOOP_GRAVITY_KNOWN_B1 * c2, RTLOOP_GRAVITY_KNOWN_B1_SHIFT) + t2;
    acc[2] += t2;
    int64_t p2 = RS((int64_t)RTLOOP_GRAVITY_PAYLOAD_B2 * c23, RTLOOP_GRAVITY_PAYLOAD_B2_SHIFT);
    int32_t eb[3] = {0, 0, 0};
    eb[1] = sat32(RS((int64_t)RTLOOP_GRAVITY_PAYLOAD_B1 * c2, RTLOOP_GRAVITY_PAYLOAD_B1_SHIFT)
                  + p2, n);
    eb[2] = sat32(p2, n);
    int32_t m = sat32(RS(*payload, RTLOOP_APD_M_SHIFT), n);
    acc[1] += RS((int64_t)eb[1] * m, RTLOOP_APD_EM_SHIFT);
    acc[2] += RS((int64_t)eb[2] * m, RTLOOP_APD_EM_SHIFT);
    const int32_t lim[3] = {RTLOOP_TORQUE_LIMIT_0, RTLOOP_TORQUE_LIMIT_1, RTLOOP_TORQUE_LIMIT_2};
    for (int i = 0; i < 3; ++i) {
        int32_t x = sat32(RS(acc[i], RTLOOP_FRAC_ACCUMULATOR), n);
        u[i] = x > lim[i] ? lim[i] : x < -lim[i] ? -lim[i] : x;   /* the torque limiter */
    }
    /* adaptation (20): x = r q~ (Q27), d = 1 + 2 x^T x (Q30), scale = 2/d (Q29) */
    int64_t d = RTLOOP_APD_ONE_Q30;
    for (int i = 0; i < 3; ++i) {
        x[i] = sat32(RS((int64_t)RTLOOP_R_RAD * e[i], RTLOOP_APD_R_SHIFT), n);
        d += 2 * RS((int64_t)x[i] * x[i], RTLOOP_APD_SQ_SHIFT);
    }
    int64_t scale = (RTLOOP_APD_SCALE_NUMERATOR + (d >> 1)) / d;
    int64_t y = 0;
    for (int i = 0; i < 3; ++i) {
        int32_t s = sat32(RS(scale * x[i], RTLOOP_APD_W_SHIFT)
                          + RS((int64_t)RTLOOP_GAMMA_V * v[i], RTLOOP_APD_GV_SHIFT), n);
        y += RS((int64_t)eb[i] * s, RTLOOP_APD_Y_SHIFT);
    }
    int64_t dm = RS((int64_t)RTLOOP_BETA_DT * sat32(y, n), RTLOOP_APD_DM_SHIFT);
    int64_t next = *payload - dm;
    if (next > RTLOOP_APD_PAYLOAD_CLAMP) { ++*n; next = RTLOOP_APD_PAYLOAD_CLAMP; }
    if (next < -RTLOOP_APD_PAYLOAD_CLAMP) { ++*n; next = -RTLOOP_APD_PAYLOAD_CLAMP; }
    *payload = next;
}

int main(void) {
    long long in[7];
    while (scanf("%lld %lld %lld %lld %lld %lld %lld", &in[0], &in[1], &in[2], &in[3], &in[4],
                 &in[5], &in[6]) == 7) {
        int32_t q[3] = {(int32_t)in[0], (int32_t)in[1], (int32_t)in[2]};
        int32_t v[3] = {(int32_t)in[3], (int32_t)in[4], (int32_t)in[5]};
        int64_t payload = in[6];
        int32_t u[3];
        int n = 0;
        apd_step(q, v, &payload, u, &n);
        printf("%d %d %d %lld %d\n", u[0], u[1], u[2], (long long)payload, n);
    }
    return 0;
}
