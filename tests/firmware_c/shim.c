/* Test shim: flat-argument wrappers around the library for ctypes, on the header that
 * `rtloop fixedpoint --format c` writes (so this file also proves the header and the
 * library compile together as firmware_c/README.md documents). */
#include <stddef.h>

#include "rtloop_fixed.h"
#include "rtloop_fixed_params.h"
#include "rtloop_units.h"

const rtloop_fixed_params shim_params = RTLOOP_FIXED_PARAMS;

void shim_pd_step(const int32_t graw[2], const uint8_t gshift[2], int at_setpoint, int32_t *sat,
                  const int32_t q[3], const int32_t v[3], int32_t u[3], int8_t flags[3]) {
    const rtloop_term g[2] = {{graw[0], gshift[0]}, {graw[1], gshift[1]}};
    rtloop_pd law;
    rtloop_pd_state s;
    rtloop_pd_init(&law, &shim_params, g, at_setpoint);
    s.saturations = *sat;
    rtloop_pd_step(&law, &s, q, v, u, flags);
    *sat = s.saturations;
}

void shim_pid_step(int with_gravity, int64_t z[3], int32_t *sat, const int32_t q[3],
                   const int32_t v[3], int32_t u[3], int8_t flags[3]) {
    rtloop_pid law;
    rtloop_pid_state s;
    rtloop_pid_init(&law, &shim_params, with_gravity ? shim_params.gravity_nominal : NULL);
    for (int i = 0; i < 3; ++i) s.integral[i] = z[i];
    s.saturations = *sat;
    rtloop_pid_step(&law, &s, q, v, u, flags);
    for (int i = 0; i < 3; ++i) z[i] = s.integral[i];
    *sat = s.saturations;
}

void shim_apd_step(int64_t *payload, int32_t *sat, const int32_t q[3], const int32_t v[3],
                   int32_t u[3], int8_t flags[3]) {
    rtloop_apd_state s;
    s.payload = *payload;
    s.saturations = *sat;
    rtloop_apd_step(&shim_params, &s, q, v, u, flags);
    *payload = s.payload;
    *sat = s.saturations;
}

int64_t shim_apd_payload0(void) {
    rtloop_apd_state s;
    rtloop_apd_reset(&shim_params, &s);
    return s.payload;
}

int32_t shim_cos_counts(int32_t q) { return rtloop_cos_counts(&shim_params, q); }

/* which: 0 position from wire, 1 to wire, 2 velocity from wire, 3 to wire, 4 torque from
 * wire, 5 to wire */
int32_t shim_units(int which, int32_t x) {
    switch (which) {
    case 0: return rtloop_position_from_wire(&shim_params, x);
    case 1: return rtloop_position_to_wire(&shim_params, x);
    case 2: return rtloop_velocity_from_wire(&shim_params, (int16_t)x);
    case 3: return rtloop_velocity_to_wire(&shim_params, x);
    case 4: return rtloop_torque_from_wire(&shim_params, (int16_t)x);
    default: return rtloop_torque_to_wire(&shim_params, x);
    }
}
