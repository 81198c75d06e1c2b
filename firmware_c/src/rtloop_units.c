/* Wire <-> controller units (rtloop_units.h): one rounded product, then the target word. */
#include "rtloop_units.h"

#include "rtloop_wire.h"

static int64_t clamp64_(int64_t x, int64_t lo, int64_t hi) {
    return x < lo ? lo : x > hi ? hi : x;
}

int32_t rtloop_position_from_wire(const rtloop_fixed_params *p, int32_t wire_counts) {
    return (int32_t)clamp64_(rtloop_term_apply(p->position_to_counts, wire_counts),
                             INT32_MIN, INT32_MAX);
}

int32_t rtloop_position_to_wire(const rtloop_fixed_params *p, int32_t counts) {
    return (int32_t)clamp64_(rtloop_term_apply(p->counts_to_position, counts),
                             RTLOOP_JOINT1_STATE_POSITION_RAW_MIN,
                             RTLOOP_JOINT1_STATE_POSITION_RAW_MAX);
}

int32_t rtloop_velocity_from_wire(const rtloop_fixed_params *p, int16_t wire_lsb) {
    return (int32_t)clamp64_(rtloop_term_apply(p->velocity_to_qv, wire_lsb),
                             INT32_MIN, INT32_MAX);
}

int16_t rtloop_velocity_to_wire(const rtloop_fixed_params *p, int32_t v_qv) {
    return (int16_t)clamp64_(rtloop_term_apply(p->qv_to_velocity, v_qv),
                             RTLOOP_JOINT1_STATE_VELOCITY_RAW_MIN,
                             RTLOOP_JOINT1_STATE_VELOCITY_RAW_MAX);
}

int32_t rtloop_torque_from_wire(const rtloop_fixed_params *p, int16_t wire_lsb) {
    return (int32_t)clamp64_(rtloop_term_apply(p->torque_to_units, wire_lsb),
                             INT32_MIN, INT32_MAX);
}

int16_t rtloop_torque_to_wire(const rtloop_fixed_params *p, int32_t u_units) {
    return (int16_t)clamp64_(rtloop_term_apply(p->units_to_torque, u_units),
                             RTLOOP_TORQUE_CMD_TORQUE1_RAW_MIN, RTLOOP_TORQUE_CMD_TORQUE1_RAW_MAX);
}
