/* Unit conversions between the wire (the DBC's scales) and the controller (rtloop_law.h).
 *
 *   quantity  wire (rtloop_wire.h)                 controller (rtloop_law.h)
 *   position  encoder counts, int24                controller counts, int32
 *             (RTLOOP_WIRE_COUNTS_PER_REV per rev)  (RTLOOP_COUNTS_PER_REV per rev)
 *   velocity  0.001 rad/s per LSB, int16           counts/s in Q.V, int32
 *   torque    0.1 N m per LSB, int16               torque units (RTLOOP_TORQUE_UNIT_NM), int32
 *
 * Each is one product with a constant that Python derives (control/fixed/export.py,
 * wire_conversions) and `rtloop fixedpoint --format c` writes as RTLOOP_WIRE_*:
 * (raw * x + 2^(s-1)) >> s, round half up, then saturated to the target word. With the
 * defaults (2^20 counts/rev both sides, V = 8, 1 mN m units): position is the identity,
 * 1 wire velocity LSB = 42722.83 Q.8 LSB, 1 wire torque LSB = 100 torque units, and a
 * torque of u units goes on the wire as round(u / 100) (halves up).
 */
#ifndef RTLOOP_UNITS_H
#define RTLOOP_UNITS_H

#include <stdint.h>

#include "rtloop_law.h"

int32_t rtloop_position_from_wire(const rtloop_fixed_params *p, int32_t wire_counts);
int32_t rtloop_position_to_wire(const rtloop_fixed_params *p, int32_t counts);  /* int24 range */
int32_t rtloop_velocity_from_wire(const rtloop_fixed_params *p, int16_t wire_lsb);
int16_t rtloop_velocity_to_wire(const rtloop_fixed_params *p, int32_t v_qv);
int32_t rtloop_torque_from_wire(const rtloop_fixed_params *p, int16_t wire_lsb);
int16_t rtloop_torque_to_wire(const rtloop_fixed_params *p, int32_t u_units);

#endif
