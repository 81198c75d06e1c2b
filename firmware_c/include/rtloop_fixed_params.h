/* RTLOOP_FIXED_PARAMS: an rtloop_fixed_params initializer from the generated header.
 *
 *   rtloop fixedpoint --format c > rtloop_fixed.h          (or --config my_arm.toml)
 *
 *   #include "rtloop_fixed.h"          // once, in one .c file: it defines the cos table
 *   #include "rtloop_fixed_params.h"
 *   const rtloop_fixed_params my_params = RTLOOP_FIXED_PARAMS;
 */
#ifndef RTLOOP_FIXED_PARAMS_H
#define RTLOOP_FIXED_PARAMS_H

#include "rtloop_law.h"

#ifndef RTLOOP_APD_DM_SHIFT
#error "include the header of `rtloop fixedpoint --format c` before rtloop_fixed_params.h"
#endif
#ifndef RTLOOP_WIRE_VELOCITY_TO_QV
#error "rtloop_fixed.h has no RTLOOP_WIRE_* conversions: regenerate it with `rtloop fixedpoint --format c`"
#endif

#define RTLOOP_TERM_(name) { (int32_t)(name), (uint8_t)(name##_SHIFT) }
#define RTLOOP_UNIT_TERM_(shift) { 1, (uint8_t)(shift) }

#define RTLOOP_FIXED_PARAMS { \
    RTLOOP_COUNTS_PER_REV, RTLOOP_PHASE_MULT, RTLOOP_PHASE_SHIFT, RTLOOP_TRIG_TABLE_BITS, \
    rtloop_cos_table, RTLOOP_FRAC_ACCUMULATOR, \
    { RTLOOP_SETPOINT_0, RTLOOP_SETPOINT_1, RTLOOP_SETPOINT_2 }, \
    { RTLOOP_TORQUE_LIMIT_0, RTLOOP_TORQUE_LIMIT_1, RTLOOP_TORQUE_LIMIT_2 }, \
    { RTLOOP_TERM_(RTLOOP_KP_0), RTLOOP_TERM_(RTLOOP_KP_1), RTLOOP_TERM_(RTLOOP_KP_2) }, \
    { RTLOOP_TERM_(RTLOOP_KD_0), RTLOOP_TERM_(RTLOOP_KD_1), RTLOOP_TERM_(RTLOOP_KD_2) }, \
    { RTLOOP_TERM_(RTLOOP_KI_DT_0), RTLOOP_TERM_(RTLOOP_KI_DT_1), \
      RTLOOP_TERM_(RTLOOP_KI_DT_2) }, \
    { RTLOOP_TERM_(RTLOOP_GRAVITY_KNOWN_B1), RTLOOP_TERM_(RTLOOP_GRAVITY_KNOWN_B2) }, \
    { RTLOOP_TERM_(RTLOOP_GRAVITY_NOMINAL_B1), RTLOOP_TERM_(RTLOOP_GRAVITY_NOMINAL_B2) }, \
    { RTLOOP_TERM_(RTLOOP_GRAVITY_PAYLOAD_B1), RTLOOP_TERM_(RTLOOP_GRAVITY_PAYLOAD_B2) }, \
    { (int32_t)RTLOOP_R_RAD, (uint8_t)RTLOOP_APD_R_SHIFT }, \
    { (int32_t)RTLOOP_GAMMA_V, (uint8_t)RTLOOP_APD_GV_SHIFT }, \
    { (int32_t)RTLOOP_BETA_DT, (uint8_t)RTLOOP_APD_DM_SHIFT }, \
    RTLOOP_APD_M_SHIFT, RTLOOP_APD_EM_SHIFT, RTLOOP_APD_SQ_SHIFT, RTLOOP_APD_W_SHIFT, \
    RTLOOP_APD_Y_SHIFT, \
    RTLOOP_APD_ONE_Q30, RTLOOP_APD_SCALE_NUMERATOR, RTLOOP_APD_PAYLOAD_CLAMP, \
    RTLOOP_PAYLOAD0, RTLOOP_PID_INTEGRAL_CLAMP, \
    RTLOOP_TERM_(RTLOOP_WIRE_POSITION_TO_COUNTS), RTLOOP_TERM_(RTLOOP_WIRE_COUNTS_TO_POSITION), \
    RTLOOP_TERM_(RTLOOP_WIRE_VELOCITY_TO_QV), RTLOOP_TERM_(RTLOOP_WIRE_QV_TO_VELOCITY), \
    RTLOOP_TERM_(RTLOOP_WIRE_TORQUE_TO_UNITS), RTLOOP_TERM_(RTLOOP_WIRE_UNITS_TO_TORQUE) }

#endif
