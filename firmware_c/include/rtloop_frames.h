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
/* The CRC of a session-bound frame (TORQUE_CMD, WHEEL_CMD): over data[1..length-1], then
 * the session's low byte, its high byte, then data_id (hal.wire.e2e.e2e_crc with session). */
uint8_t rtloop_e2e_crc_session(const uint8_t *data, unsigned length, uint16_t session,
                               uint8_t data_id);
/* 1 if the frame has its DBC length and a valid CRC for its counter, else 0. */
int rtloop_e2e_crc_ok(unsigned frame, const uint8_t *data, unsigned length);
/* The same for a session-bound frame, its CRC covering `session`. */
int rtloop_e2e_crc_ok_session(unsigned frame, const uint8_t *data, unsigned length,
                              uint16_t session);
uint8_t rtloop_e2e_next_counter(uint8_t counter);
/* 1 for the frames whose CRC covers the session (SESSION_FRAMES: TORQUE_CMD, WHEEL_CMD). */
int rtloop_e2e_session_frame(unsigned frame);
/* Seal a packed session-bound frame for `session` (1..65535): SessionTag (the high nibble
 * of byte 1) = session & 0xF, then the session CRC (hal.wire.e2e.seal_session). */
rtloop_wire_status rtloop_e2e_seal_session(uint8_t *data, unsigned frame, uint16_t session);
/* The SessionTag of a session-bound frame: data[1] >> 4. */
uint8_t rtloop_e2e_session_tag(const uint8_t *data);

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
    uint8_t session_bound;          /* 1: the CRC covers `session` */
    uint32_t counts[7];             /* per rtloop_e2e_status */
    uint32_t lost_frames;
    uint16_t session;
} rtloop_e2e_receiver;

/* A receiver of one stream, not bound to a session. */
rtloop_wire_status rtloop_e2e_init(rtloop_e2e_receiver *rx, unsigned frame,
                                   uint8_t max_delta_counter);
/* From now on the stream's CRC must cover `session` (a session-bound frame only). */
rtloop_wire_status rtloop_e2e_bind_session(rtloop_e2e_receiver *rx, uint16_t session);
void rtloop_e2e_reset(rtloop_e2e_receiver *rx);   /* next valid frame is INITIAL */
rtloop_e2e_status rtloop_e2e_check(rtloop_e2e_receiver *rx, const uint8_t *data,
                                   unsigned length);
/* 1 for INITIAL, OK, OK_SOME_LOST: the frame carries new data. */
int rtloop_e2e_fresh(rtloop_e2e_status status);

/* Typed frames of the arm drive (raw wire units: 0.1 N m, counts, 0.001 rad/s). */
typedef struct {
    int16_t torque[3];              /* TORQUE_CMD.Torque1..3, 0.1 N m per LSB */
    uint8_t counter;
    uint8_t session_tag;            /* decoded SessionTag; the encoder takes the session */
} rtloop_torque_cmd;

#define RTLOOP_JOINT_TORQUE_ENABLED 1u
#define RTLOOP_JOINT_TORQUE_LIMITED 2u
#define RTLOOP_JOINT_FAULT 4u

typedef struct {
    int32_t position;               /* encoder counts (int24) */
    int16_t velocity;               /* 0.001 rad/s per LSB */
    uint8_t flags;                  /* RTLOOP_JOINT_* */
    uint8_t counter;
    uint8_t cmd_counter;            /* CmdCounter: the newest fresh command's counter */
    uint8_t cmd_age;                /* CmdAge: samples since it came, 0..15 (15 = none/old) */
} rtloop_joint_state;

/* TORQUE_CMD of `session` (1..65535): its SessionTag and its session-bound CRC. */
rtloop_wire_status rtloop_encode_torque_cmd(uint8_t out[RTLOOP_TORQUE_CMD_LEN],
                                            const rtloop_torque_cmd *cmd, uint16_t session);
rtloop_wire_status rtloop_decode_torque_cmd(const uint8_t *data, unsigned length,
                                            rtloop_torque_cmd *cmd);
/* joint 1..3 -> JOINT1_STATE..JOINT3_STATE */
rtloop_wire_status rtloop_encode_joint_state(uint8_t out[RTLOOP_JOINT1_STATE_LEN], unsigned joint,
                                             const rtloop_joint_state *state);
rtloop_wire_status rtloop_decode_joint_state(const uint8_t *data, unsigned length,
                                             unsigned joint, rtloop_joint_state *state);
/* CONTROL (host -> drives): target RTLOOP_CONTROLTARGET_*, request RTLOOP_CONTROLREQUEST_*,
 * session (ARM: the drive's announced nonce; DISABLE/ENABLE/CLEAR_FAULT: its present
 * session; ESTOP: any) */
rtloop_wire_status rtloop_encode_control(uint8_t out[RTLOOP_CONTROL_LEN], uint8_t target,
                                         uint8_t request, uint8_t counter, uint16_t session);
rtloop_wire_status rtloop_decode_control(const uint8_t *data, unsigned length, uint8_t *target,
                                         uint8_t *request, uint8_t *counter, uint16_t *session);
/* ARM_HEARTBEAT / HOST_HEARTBEAT (frame = RTLOOP_ARM_HEARTBEAT, RTLOOP_HOST_HEARTBEAT, ...):
 * state RTLOOP_NODESTATE_*, session (a drive's nonce or armed session; the host's, 0 = none) */
rtloop_wire_status rtloop_encode_heartbeat(uint8_t *out, unsigned frame, uint8_t state,
                                           uint8_t counter, uint16_t session);
rtloop_wire_status rtloop_decode_heartbeat(const uint8_t *data, unsigned length, unsigned frame,
                                           uint8_t *state, uint8_t *counter, uint16_t *session);
/* ARM_FAULT: active 0/1, channel 0..7 (0 = the unit, n = joint n), code RTLOOP_FAULTCODE_*,
 * session: the drive's present session */
rtloop_wire_status rtloop_encode_fault(uint8_t out[RTLOOP_ARM_FAULT_LEN], uint8_t active,
                                       uint8_t channel, uint8_t code, uint8_t counter,
                                       uint16_t session);

#endif
