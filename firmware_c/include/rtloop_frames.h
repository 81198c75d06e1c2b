/* The wire of a drive: generic frame packing, AUTOSAR E2E profile 2, and the typed frames.
 *
 * Mirrors hal/wire/codec.py, e2e.py and arm.py over the tables of the generated
 * rtloop_wire.h (from rtloop.dbc). Raw values only: scaling to the controller's units is
 * rtloop_units.h. Strict encoding (a raw value outside the DBC's bounds is an error, as in
 * Python), lenient decoding (any bytes of the right length decode; the E2E check is
 * separate, with rtloop_e2e_check, as the Python receiver does).
 *
 * Every function returns an rtloop_wire_status: >= 0 success (the encoders return the
 * frame's length), < 0 one of the errors below. No dynamic memory, no floating point.
 */
#ifndef RTLOOP_FRAMES_H
#define RTLOOP_FRAMES_H

#include <stdint.h>

#include "rtloop_wire.h"

typedef int rtloop_wire_status;
#define RTLOOP_WIRE_OK 0
#define RTLOOP_WIRE_E_FRAME (-1)    /* no such frame index / joint */
#define RTLOOP_WIRE_E_LENGTH (-2)   /* payload length differs from the DBC's */
#define RTLOOP_WIRE_E_RANGE (-3)    /* a raw value outside its signal's DBC bounds */

/* Generic, over rtloop_wire_frames[frame]: raw[] is one value per signal in DBC order
 * (raw[0], the CRC slot, is ignored by pack: the CRC is computed). */
rtloop_wire_status rtloop_wire_pack(unsigned frame, const int32_t raw[], uint8_t *out);
rtloop_wire_status rtloop_wire_unpack(unsigned frame, const uint8_t *data, unsigned length,
                                      int32_t raw[]);
/* The frame index of an 11-bit ID, or RTLOOP_WIRE_E_FRAME. */
int rtloop_wire_frame_of_id(uint32_t can_id);

/* E2E profile 2: CRC-8H2F (poly 0x2F, init 0xFF, xor-out 0xFF) over data[1..length-1]
 * then data_id; byte 0 (the CRC slot) is ignored. */
uint8_t rtloop_e2e_crc(const uint8_t *data, unsigned length, uint8_t data_id);
/* 1 if the frame has its DBC length and a valid CRC for its counter, else 0. */
int rtloop_e2e_crc_ok(unsigned frame, const uint8_t *data, unsigned length);
uint8_t rtloop_e2e_next_counter(uint8_t counter);

/* The receiver's verdict for one cycle (hal.wire.e2e.E2EStatus, same order). */
typedef enum {
    RTLOOP_E2E_INITIAL = 0,         /* first valid frame: sequence not yet checkable */
    RTLOOP_E2E_OK = 1,              /* valid, counter advanced by exactly 1 */
    RTLOOP_E2E_OK_SOME_LOST = 2,    /* valid, advanced by 2..max_delta_counter */
    RTLOOP_E2E_REPEATED = 3,        /* valid, same counter: stale data */
    RTLOOP_E2E_WRONG_SEQUENCE = 4,  /* valid, jumped too far: resynchronised */
    RTLOOP_E2E_ERROR = 5,           /* wrong length or CRC */
    RTLOOP_E2E_NO_NEW_DATA = 6      /* nothing this cycle (data == NULL) */
} rtloop_e2e_status;

typedef struct {
    uint8_t frame;                  /* index in rtloop_wire_frames */
    uint8_t max_delta_counter;      /* 1..14 */
    int8_t last_counter;            /* -1: none yet */
    uint32_t counts[7];             /* per rtloop_e2e_status */
    uint32_t lost_frames;
} rtloop_e2e_receiver;

rtloop_wire_status rtloop_e2e_init(rtloop_e2e_receiver *rx, unsigned frame,
                                   uint8_t max_delta_counter);
void rtloop_e2e_reset(rtloop_e2e_receiver *rx);   /* next valid frame is INITIAL */
rtloop_e2e_status rtloop_e2e_check(rtloop_e2e_receiver *rx, const uint8_t *data,
                                   unsigned length);
/* 1 for INITIAL, OK, OK_SOME_LOST: the frame carries new data. */
int rtloop_e2e_fresh(rtloop_e2e_status status);

/* Typed frames of the arm drive (raw wire units: 0.1 N m, counts, 0.001 rad/s). */
typedef struct {
    int16_t torque[3];              /* TORQUE_CMD.Torque1..3, 0.1 N m per LSB */
    uint8_t counter;
} rtloop_torque_cmd;

#define RTLOOP_JOINT_TORQUE_ENABLED 1u
#define RTLOOP_JOINT_TORQUE_LIMITED 2u
#define RTLOOP_JOINT_FAULT 4u

typedef struct {
    int32_t position;               /* encoder counts (int24) */
    int16_t velocity;               /* 0.001 rad/s per LSB */
    uint8_t flags;                  /* RTLOOP_JOINT_* */
    uint8_t counter;
} rtloop_joint_state;

rtloop_wire_status rtloop_encode_torque_cmd(uint8_t out[RTLOOP_TORQUE_CMD_LEN],
                                            const rtloop_torque_cmd *cmd);
rtloop_wire_status rtloop_decode_torque_cmd(const uint8_t *data, unsigned length,
                                            rtloop_torque_cmd *cmd);
/* joint 1..3 -> JOINT1_STATE..JOINT3_STATE */
rtloop_wire_status rtloop_encode_joint_state(uint8_t out[RTLOOP_JOINT1_STATE_LEN], unsigned joint,
                                             const rtloop_joint_state *state);
rtloop_wire_status rtloop_decode_joint_state(const uint8_t *data, unsigned length,
                                             unsigned joint, rtloop_joint_state *state);
/* CONTROL (host -> drives): target RTLOOP_CONTROLTARGET_*, request RTLOOP_CONTROLREQUEST_* */
rtloop_wire_status rtloop_encode_control(uint8_t out[RTLOOP_CONTROL_LEN], uint8_t target,
                                         uint8_t request, uint8_t counter);
rtloop_wire_status rtloop_decode_control(const uint8_t *data, unsigned length, uint8_t *target,
                                         uint8_t *request, uint8_t *counter);
/* ARM_HEARTBEAT / HOST_HEARTBEAT (frame = RTLOOP_ARM_HEARTBEAT, RTLOOP_HOST_HEARTBEAT, ...):
 * state RTLOOP_NODESTATE_* */
rtloop_wire_status rtloop_encode_heartbeat(uint8_t *out, unsigned frame, uint8_t state,
                                           uint8_t counter);
rtloop_wire_status rtloop_decode_heartbeat(const uint8_t *data, unsigned length, unsigned frame,
                                           uint8_t *state, uint8_t *counter);
/* ARM_FAULT: active 0/1, channel 0..7 (0 = the unit, n = joint n), code RTLOOP_FAULTCODE_* */
rtloop_wire_status rtloop_encode_fault(uint8_t out[RTLOOP_ARM_FAULT_LEN], uint8_t active,
                                       uint8_t channel, uint8_t code, uint8_t counter);

#endif
