/* The integer steps of control/fixed/controllers.py, statement for statement (see
 * rtloop_law.h). Comments name the Python they mirror where the order matters. */
#include "rtloop_law.h"

#include <stddef.h>

/* round half up: (x + 2^(s-1)) >> s; s = 0 is exact */
static int64_t rshift_(int64_t x, uint8_t s) {
    return s ? (x + ((int64_t)1 << (s - 1u))) >> s : x;
}

static int64_t term_(rtloop_term t, int64_t x) {
    return rshift_((int64_t)t.raw * x, t.shift);
}

int64_t rtloop_term_apply(rtloop_term t, int64_t x) { return term_(t, x); }

/* saturate to int32, counting (qformat.sat32) */
static int32_t sat32_(int64_t x, int32_t *n) {
    if (x > INT32_MAX) { ++*n; return INT32_MAX; }
    if (x < INT32_MIN) { ++*n; return INT32_MIN; }
    return (int32_t)x;
}

static int32_t add_count_(int32_t total, int32_t n) {   /* controllers._count */
    int64_t sum = (int64_t)total + n;
    return sum > INT32_MAX ? INT32_MAX : (int32_t)sum;
}

/* PhaseConverter.phase then CosTable.cos */
static uint32_t phase_(const rtloop_fixed_params *p, int32_t q) {
    int64_t r = (int64_t)q % p->counts_per_rev;
    if (r < 0) r += p->counts_per_rev;
    return (uint32_t)((uint64_t)rshift_(r * p->phase_mult, p->phase_shift) & 0xFFFFFFFFu);
}

static int32_t cos_phase_(const rtloop_fixed_params *p, uint32_t phase) {
    const uint8_t lo = (uint8_t)(32u - p->cos_table_bits);
    const uint32_t i = phase >> lo;
    const int64_t a = p->cos_table[i];
    const int64_t l = (int64_t)(phase & ((1u << lo) - 1u));
    return (int32_t)(a + rshift_((p->cos_table[i + 1u] - a) * l, lo));
}

int32_t rtloop_cos_counts(const rtloop_fixed_params *p, int32_t q_counts) {
    return cos_phase_(p, phase_(p, q_counts));
}

/* _Law._cosines: (cos q2, cos(q2 + q3)) */
static void cosines_(const rtloop_fixed_params *p, const int32_t q[RTLOOP_JOINTS], int32_t *c2,
                     int32_t *c23, int32_t *n) {
    const int32_t q23 = sat32_((int64_t)q[1] + q[2], n);
    *c2 = cos_phase_(p, phase_(p, q[1]));
    *c23 = cos_phase_(p, phase_(p, q23));
}

/* _Law._pd: e = sat32(q - q0), acc = -kp e - kd v */
static void pd_terms_(const rtloop_fixed_params *p, const int32_t q[RTLOOP_JOINTS],
                      const int32_t v[RTLOOP_JOINTS], int32_t e[RTLOOP_JOINTS],
                      int64_t acc[RTLOOP_JOINTS], int32_t *n) {
    for (int i = 0; i < RTLOOP_JOINTS; ++i) {
        e[i] = sat32_((int64_t)q[i] - p->setpoint[i], n);
        acc[i] = -term_(p->kp[i], e[i]) - term_(p->kd[i], v[i]);
    }
}

/* _Law._add_gravity */
static void add_gravity_(const rtloop_term g[2], int64_t acc[RTLOOP_JOINTS], int32_t c2,
                         int32_t c23) {
    const int64_t t2 = term_(g[1], c23);
    acc[1] += term_(g[0], c2) + t2;
    acc[2] += t2;
}

/* _Law._limit */
static void limit_(const rtloop_fixed_params *p, const int64_t acc[RTLOOP_JOINTS],
                   int32_t u[RTLOOP_JOINTS], rtloop_limit_flag flags[RTLOOP_JOINTS], int32_t *n) {
    for (int i = 0; i < RTLOOP_JOINTS; ++i) {
        const int32_t x = sat32_(rshift_(acc[i], p->accumulator_frac), n);
        const int32_t lim = p->torque_limit[i];
        if (x > lim) { u[i] = lim; flags[i] = 1; }
        else if (x < -lim) { u[i] = -lim; flags[i] = -1; }
        else { u[i] = x; flags[i] = 0; }
    }
}

void rtloop_pd_init(rtloop_pd *law, const rtloop_fixed_params *p, const rtloop_term gravity[2],
                    int at_setpoint) {
    law->p = p;
    law->gravity[0] = gravity[0];
    law->gravity[1] = gravity[1];
    law->at_setpoint = at_setpoint != 0;
    for (int i = 0; i < RTLOOP_JOINTS; ++i) law->gravity_q0[i] = 0;
    if (law->at_setpoint) {
        int32_t c2, c23, unused = 0;
        cosines_(p, p->setpoint, &c2, &c23, &unused);
        add_gravity_(law->gravity, law->gravity_q0, c2, c23);
    }
}

void rtloop_pd_reset(rtloop_pd_state *s) { s->saturations = 0; }

void rtloop_pd_step(const rtloop_pd *law, rtloop_pd_state *s, const int32_t q[RTLOOP_JOINTS],
                    const int32_t v[RTLOOP_JOINTS], int32_t u[RTLOOP_JOINTS],
                    rtloop_limit_flag limited[RTLOOP_JOINTS]) {
    int32_t n = 0, e[RTLOOP_JOINTS], c2, c23;
    int64_t acc[RTLOOP_JOINTS];
    pd_terms_(law->p, q, v, e, acc, &n);
    if (law->at_setpoint) {
        for (int i = 0; i < RTLOOP_JOINTS; ++i) acc[i] += law->gravity_q0[i];
    } else {
        cosines_(law->p, q, &c2, &c23, &n);
        add_gravity_(law->gravity, acc, c2, c23);
    }
    limit_(law->p, acc, u, limited, &n);
    s->saturations = add_count_(s->saturations, n);
}

void rtloop_pid_init(rtloop_pid *law, const rtloop_fixed_params *p, const rtloop_term *gravity) {
    law->p = p;
    law->has_gravity = gravity != NULL;
    law->gravity[0] = gravity ? gravity[0] : p->gravity_nominal[0];
    law->gravity[1] = gravity ? gravity[1] : p->gravity_nominal[1];
}

void rtloop_pid_reset(rtloop_pid_state *s) {
    for (int i = 0; i < RTLOOP_JOINTS; ++i) s->integral[i] = 0;
    s->saturations = 0;
}

void rtloop_pid_step(const rtloop_pid *law, rtloop_pid_state *s, const int32_t q[RTLOOP_JOINTS],
                     const int32_t v[RTLOOP_JOINTS], int32_t u[RTLOOP_JOINTS],
                     rtloop_limit_flag limited[RTLOOP_JOINTS]) {
    const rtloop_fixed_params *p = law->p;
    const int64_t z_max = p->pid_integral_clamp;
    int32_t n = 0, e[RTLOOP_JOINTS], c2, c23;
    int64_t acc[RTLOOP_JOINTS];
    pd_terms_(p, q, v, e, acc, &n);
    for (int i = 0; i < RTLOOP_JOINTS; ++i) acc[i] -= s->integral[i];
    if (law->has_gravity) {
        cosines_(p, q, &c2, &c23, &n);
        add_gravity_(law->gravity, acc, c2, c23);
    }
    limit_(p, acc, u, limited, &n);
    for (int i = 0; i < RTLOOP_JOINTS; ++i) {   /* no integration that deepens a limit */
        if ((limited[i] == -1 && e[i] > 0) || (limited[i] == 1 && e[i] < 0)) continue;
        int64_t z = s->integral[i] + term_(p->ki_dt[i], e[i]);
        if (z > z_max || z < -z_max) { ++n; z = z > 0 ? z_max : -z_max; }
        s->integral[i] = z;
    }
    s->saturations = add_count_(s->saturations, n);
}

void rtloop_apd_reset(const rtloop_fixed_params *p, rtloop_apd_state *s) {
    s->payload = p->apd_payload0;
    s->saturations = 0;
}

/* FixedAPD.increment: beta dt e_B^T s, s = gamma qd + 2 q~ / (1 + 2 q~^T q~) */
static int64_t apd_increment_(const rtloop_fixed_params *p, const int32_t e[RTLOOP_JOINTS],
                              const int32_t v[RTLOOP_JOINTS], const int32_t eb[RTLOOP_JOINTS],
                              int32_t *n) {
    int32_t x[RTLOOP_JOINTS];
    int64_t d = 0, y = 0;
    for (int i = 0; i < RTLOOP_JOINTS; ++i) {
        x[i] = sat32_(term_(p->apd_r, e[i]), n);
        d += rshift_((int64_t)x[i] * x[i], p->apd_sq_shift);
    }
    d = p->apd_one + 2 * d;
    const int64_t scale = (p->apd_scale_numerator + (d >> 1)) / d;  /* both > 0: / is floor */
    for (int i = 0; i < RTLOOP_JOINTS; ++i) {
        const int32_t s = sat32_(rshift_(scale * x[i], p->apd_w_shift)
                                 + term_(p->apd_gv, v[i]), n);
        y += rshift_((int64_t)eb[i] * s, p->apd_y_shift);
    }
    return term_(p->apd_dm, sat32_(y, n));
}

void rtloop_apd_step(const rtloop_fixed_params *p, rtloop_apd_state *s,
                     const int32_t q[RTLOOP_JOINTS], const int32_t v[RTLOOP_JOINTS],
                     int32_t u[RTLOOP_JOINTS], rtloop_limit_flag limited[RTLOOP_JOINTS]) {
    int32_t n = 0, e[RTLOOP_JOINTS], eb[RTLOOP_JOINTS], c2, c23;
    int64_t acc[RTLOOP_JOINTS];
    pd_terms_(p, q, v, e, acc, &n);
    cosines_(p, q, &c2, &c23, &n);
    add_gravity_(p->gravity_known, acc, c2, c23);
    const int64_t t2 = term_(p->gravity_payload[1], c23);
    eb[0] = 0;
    eb[1] = sat32_(term_(p->gravity_payload[0], c2) + t2, &n);
    eb[2] = sat32_(t2, &n);
    const int32_t m = sat32_(rshift_(s->payload, p->apd_m_shift), &n);
    acc[1] += rshift_((int64_t)eb[1] * m, p->apd_em_shift);
    acc[2] += rshift_((int64_t)eb[2] * m, p->apd_em_shift);
    limit_(p, acc, u, limited, &n);
    int64_t next = s->payload - apd_increment_(p, e, v, eb, &n);
    const int64_t clamp = p->apd_payload_clamp;
    if (next > clamp || next < -clamp) { ++n; next = next > 0 ? clamp : -clamp; }
    s->payload = next;
    s->saturations = add_count_(s->saturations, n);
}
