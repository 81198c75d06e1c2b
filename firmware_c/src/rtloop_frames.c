/* Frame packing and E2E profile 2 over the generated tables (rtloop_frames.h). */
#include "rtloop_frames.h"

#include <stddef.h>

#define COUNTER_MODULO_ 16u

/* Little-endian bit field: bits [start, start + bits) of the byte stream, LSB first. */
static void put_bits_(uint8_t *data, unsigned start, unsigned bits, uint32_t value) {
    for (unsigned k = 0; k < bits; ++k) {
        const unsigned bit = start + k;
        const uint8_t mask = (uint8_t)(1u << (bit & 7u));
        if ((value >> k) & 1u) data[bit >> 3] = (uint8_t)(data[bit >> 3] | mask);
        else data[bit >> 3] = (uint8_t)(data[bit >> 3] & (uint8_t)~mask);
    }
}

static uint32_t get_bits_(const uint8_t *data, unsigned start, unsigned bits) {
    uint32_t value = 0;
    for (unsigned k = 0; k < bits; ++k) {
        const unsigned bit = start + k;
        value |= (uint32_t)((data[bit >> 3] >> (bit & 7u)) & 1u) << k;
    }
    return value;
}

uint8_t rtloop_e2e_crc(const uint8_t *data, unsigned length, uint8_t data_id) {
    uint8_t crc = 0xFFu;
    for (unsigned i = 1; i < length; ++i) crc = rtloop_crc8h2f_table[crc ^ data[i]];
    return (uint8_t)(rtloop_crc8h2f_table[crc ^ data_id] ^ 0xFFu);
}

uint8_t rtloop_e2e_crc_session(const uint8_t *data, unsigned length, uint16_t session,
                               uint8_t data_id) {
    uint8_t crc = 0xFFu;
    for (unsigned i = 1; i < length; ++i) crc = rtloop_crc8h2f_table[crc ^ data[i]];
    crc = rtloop_crc8h2f_table[crc ^ (uint8_t)(session & 0xFFu)];
    crc = rtloop_crc8h2f_table[crc ^ (uint8_t)(session >> 8)];
    return (uint8_t)(rtloop_crc8h2f_table[crc ^ data_id] ^ 0xFFu);
}

int rtloop_e2e_session_frame(unsigned frame) {
    return frame == RTLOOP_TORQUE_CMD || frame == RTLOOP_WHEEL_CMD;
}

uint8_t rtloop_e2e_session_tag(const uint8_t *data) { return (uint8_t)(data[1] >> 4); }

rtloop_wire_status rtloop_e2e_seal_session(uint8_t *data, unsigned frame, uint16_t session) {
    if (!rtloop_e2e_session_frame(frame)) return RTLOOP_WIRE_E_FRAME;
    if (session == 0u) return RTLOOP_WIRE_E_RANGE;
    const rtloop_wire_frame *f = &rtloop_wire_frames[frame];
    data[1] = (uint8_t)((data[1] & 0x0Fu) | ((session & 0x0Fu) << 4));
    data[0] = rtloop_e2e_crc_session(data, f->length, session, f->data_ids[data[1] & 0x0Fu]);
    return (rtloop_wire_status)f->length;
}

uint8_t rtloop_e2e_next_counter(uint8_t counter) {
    return (uint8_t)((counter + 1u) % COUNTER_MODULO_);
}

rtloop_wire_status rtloop_wire_pack(unsigned frame, const int32_t raw[], uint8_t *out) {
    if (frame >= RTLOOP_WIRE_FRAME_COUNT) return RTLOOP_WIRE_E_FRAME;
    const rtloop_wire_frame *f = &rtloop_wire_frames[frame];
    for (unsigned i = 1; i < f->n_signals; ++i)
        if (raw[i] < f->signals[i].raw_min || raw[i] > f->signals[i].raw_max)
            return RTLOOP_WIRE_E_RANGE;
    for (unsigned i = 0; i < f->length; ++i) out[i] = 0;
    for (unsigned i = 1; i < f->n_signals; ++i)
        put_bits_(out, f->signals[i].start, f->signals[i].bits, (uint32_t)raw[i]);
    out[0] = rtloop_e2e_crc(out, f->length, f->data_ids[out[1] & 0x0Fu]);
    return (rtloop_wire_status)f->length;
}

rtloop_wire_status rtloop_wire_unpack(unsigned frame, const uint8_t *data, unsigned length,
                                      int32_t raw[]) {
    if (frame >= RTLOOP_WIRE_FRAME_COUNT) return RTLOOP_WIRE_E_FRAME;
    const rtloop_wire_frame *f = &rtloop_wire_frames[frame];
    if (length != f->length) return RTLOOP_WIRE_E_LENGTH;
    for (unsigned i = 0; i < f->n_signals; ++i) {
        const rtloop_wire_signal *s = &f->signals[i];
        const uint32_t value = get_bits_(data, s->start, s->bits);
        if (s->is_signed && s->bits < 32u && (value >> (s->bits - 1u)) & 1u)
            raw[i] = (int32_t)((int64_t)value - ((int64_t)1 << s->bits));
        else
            raw[i] = (int32_t)value;
    }
    return RTLOOP_WIRE_OK;
}

int rtloop_wire_frame_of_id(uint32_t can_id) {
    for (unsigned i = 0; i < RTLOOP_WIRE_FRAME_COUNT; ++i)
        if (rtloop_wire_frames[i].id == can_id) return (int)i;
    return RTLOOP_WIRE_E_FRAME;
}

int rtloop_e2e_crc_ok(unsigned frame, const uint8_t *data, unsigned length) {
    if (frame >= RTLOOP_WIRE_FRAME_COUNT) return 0;
    const rtloop_wire_frame *f = &rtloop_wire_frames[frame];
    return length == f->length
           && data[0] == rtloop_e2e_crc(data, length, f->data_ids[data[1] & 0x0Fu]);
}

int rtloop_e2e_crc_ok_session(unsigned frame, const uint8_t *data, unsigned length,
                              uint16_t session) {
    if (frame >= RTLOOP_WIRE_FRAME_COUNT) return 0;
    const rtloop_wire_frame *f = &rtloop_wire_frames[frame];
    return length == f->length
           && data[0] == rtloop_e2e_crc_session(data, length, session,
                                                f->data_ids[data[1] & 0x0Fu]);
}

rtloop_wire_status rtloop_e2e_init(rtloop_e2e_receiver *rx, unsigned frame,
                                   uint8_t max_delta_counter) {
    if (frame >= RTLOOP_WIRE_FRAME_COUNT) return RTLOOP_WIRE_E_FRAME;
    if (max_delta_counter < 1u || max_delta_counter > 14u) return RTLOOP_WIRE_E_RANGE;
    rx->frame = (uint8_t)frame;
    rx->max_delta_counter = max_delta_counter;
    rx->last_counter = -1;
    rx->session_bound = 0;
    rx->session = 0;
    for (unsigned i = 0; i < 7u; ++i) rx->counts[i] = 0;
    rx->lost_frames = 0;
    return RTLOOP_WIRE_OK;
}

rtloop_wire_status rtloop_e2e_bind_session(rtloop_e2e_receiver *rx, uint16_t session) {
    if (!rtloop_e2e_session_frame(rx->frame)) return RTLOOP_WIRE_E_FRAME;
    rx->session_bound = 1;
    rx->session = session;
    return RTLOOP_WIRE_OK;
}

void rtloop_e2e_reset(rtloop_e2e_receiver *rx) { rx->last_counter = -1; }

static rtloop_e2e_status classify_(rtloop_e2e_receiver *rx, const uint8_t *data,
                                   unsigned length) {
    if (data == NULL) return RTLOOP_E2E_NO_NEW_DATA;
    if (rx->session_bound ? !rtloop_e2e_crc_ok_session(rx->frame, data, length, rx->session)
                          : !rtloop_e2e_crc_ok(rx->frame, data, length))
        return RTLOOP_E2E_ERROR;
    const int8_t counter = (int8_t)(data[1] & 0x0Fu), last = rx->last_counter;
    rx->last_counter = counter;
    if (last < 0) return RTLOOP_E2E_INITIAL;
    const unsigned delta = ((unsigned)counter + COUNTER_MODULO_ - (unsigned)last) % COUNTER_MODULO_;
    if (delta == 0u) return RTLOOP_E2E_REPEATED;
    if (delta == 1u) return RTLOOP_E2E_OK;
    if (delta <= rx->max_delta_counter) {
        rx->lost_frames += delta - 1u;
        return RTLOOP_E2E_OK_SOME_LOST;
    }
    return RTLOOP_E2E_WRONG_SEQUENCE;
}

rtloop_e2e_status rtloop_e2e_check(rtloop_e2e_receiver *rx, const uint8_t *data,
                                   unsigned length) {
    const rtloop_e2e_status status = classify_(rx, data, length);
    ++rx->counts[status];
    return status;
}

int rtloop_e2e_fresh(rtloop_e2e_status status) {
    return status == RTLOOP_E2E_INITIAL || status == RTLOOP_E2E_OK
           || status == RTLOOP_E2E_OK_SOME_LOST;
}

/* Typed frames: positional raw lists in the DBC's order, by the generated indices. */
rtloop_wire_status rtloop_encode_torque_cmd(uint8_t out[RTLOOP_TORQUE_CMD_LEN],
                                            const rtloop_torque_cmd *cmd, uint16_t session) {
    int32_t raw[RTLOOP_TORQUE_CMD_SIGNALS] = {0};
    if (session == 0u) return RTLOOP_WIRE_E_RANGE;
    raw[RTLOOP_TORQUE_CMD_COUNTER] = cmd->counter;
    raw[RTLOOP_TORQUE_CMD_TORQUE1] = cmd->torque[0];
    raw[RTLOOP_TORQUE_CMD_TORQUE2] = cmd->torque[1];
    raw[RTLOOP_TORQUE_CMD_TORQUE3] = cmd->torque[2];
    const rtloop_wire_status st = rtloop_wire_pack(RTLOOP_TORQUE_CMD, raw, out);
    return st < 0 ? st : rtloop_e2e_seal_session(out, RTLOOP_TORQUE_CMD, session);
}

rtloop_wire_status rtloop_decode_torque_cmd(const uint8_t *data, unsigned length,
                                            rtloop_torque_cmd *cmd) {
    int32_t raw[RTLOOP_TORQUE_CMD_SIGNALS];
    const rtloop_wire_status st = rtloop_wire_unpack(RTLOOP_TORQUE_CMD, data, length, raw);
    if (st < 0) return st;
    cmd->counter = (uint8_t)raw[RTLOOP_TORQUE_CMD_COUNTER];
    cmd->session_tag = (uint8_t)raw[RTLOOP_TORQUE_CMD_SESSIONTAG];
    cmd->torque[0] = (int16_t)raw[RTLOOP_TORQUE_CMD_TORQUE1];
    cmd->torque[1] = (int16_t)raw[RTLOOP_TORQUE_CMD_TORQUE2];
    cmd->torque[2] = (int16_t)raw[RTLOOP_TORQUE_CMD_TORQUE3];
    return RTLOOP_WIRE_OK;
}

static const uint8_t joint_frames_[3] = {RTLOOP_JOINT1_STATE, RTLOOP_JOINT2_STATE,
                                         RTLOOP_JOINT3_STATE};

rtloop_wire_status rtloop_encode_joint_state(uint8_t out[RTLOOP_JOINT1_STATE_LEN], unsigned joint,
                                             const rtloop_joint_state *state) {
    if (joint < 1u || joint > 3u) return RTLOOP_WIRE_E_FRAME;
    int32_t raw[RTLOOP_JOINT1_STATE_SIGNALS] = {0};
    raw[RTLOOP_JOINT1_STATE_COUNTER] = state->counter;
    raw[RTLOOP_JOINT1_STATE_TORQUEENABLED] = (state->flags & RTLOOP_JOINT_TORQUE_ENABLED) != 0u;
    raw[RTLOOP_JOINT1_STATE_TORQUELIMITED] = (state->flags & RTLOOP_JOINT_TORQUE_LIMITED) != 0u;
    raw[RTLOOP_JOINT1_STATE_FAULT] = (state->flags & RTLOOP_JOINT_FAULT) != 0u;
    raw[RTLOOP_JOINT1_STATE_POSITION] = state->position;
    raw[RTLOOP_JOINT1_STATE_VELOCITY] = state->velocity;
    raw[RTLOOP_JOINT1_STATE_CMDCOUNTER] = state->cmd_counter;
    raw[RTLOOP_JOINT1_STATE_CMDAGE] = state->cmd_age;
    return rtloop_wire_pack(joint_frames_[joint - 1u], raw, out);
}

rtloop_wire_status rtloop_decode_joint_state(const uint8_t *data, unsigned length,
                                             unsigned joint, rtloop_joint_state *state) {
    if (joint < 1u || joint > 3u) return RTLOOP_WIRE_E_FRAME;
    int32_t raw[RTLOOP_JOINT1_STATE_SIGNALS];
    const rtloop_wire_status st = rtloop_wire_unpack(joint_frames_[joint - 1u], data, length,
                                                     raw);
    if (st < 0) return st;
    state->counter = (uint8_t)raw[RTLOOP_JOINT1_STATE_COUNTER];
    state->flags = (uint8_t)((raw[RTLOOP_JOINT1_STATE_TORQUEENABLED] ? RTLOOP_JOINT_TORQUE_ENABLED : 0u)
                             | (raw[RTLOOP_JOINT1_STATE_TORQUELIMITED] ? RTLOOP_JOINT_TORQUE_LIMITED : 0u)
                             | (raw[RTLOOP_JOINT1_STATE_FAULT] ? RTLOOP_JOINT_FAULT : 0u));
    state->position = raw[RTLOOP_JOINT1_STATE_POSITION];
    state->velocity = (int16_t)raw[RTLOOP_JOINT1_STATE_VELOCITY];
    state->cmd_counter = (uint8_t)raw[RTLOOP_JOINT1_STATE_CMDCOUNTER];
    state->cmd_age = (uint8_t)raw[RTLOOP_JOINT1_STATE_CMDAGE];
    return RTLOOP_WIRE_OK;
}

rtloop_wire_status rtloop_encode_control(uint8_t out[RTLOOP_CONTROL_LEN], uint8_t target,
                                         uint8_t request, uint8_t counter, uint16_t session) {
    int32_t raw[RTLOOP_CONTROL_SIGNALS] = {0};
    raw[RTLOOP_CONTROL_COUNTER] = counter;
    raw[RTLOOP_CONTROL_TARGET] = target;
    raw[RTLOOP_CONTROL_REQUEST] = request;
    raw[RTLOOP_CONTROL_SESSION] = session;
    return rtloop_wire_pack(RTLOOP_CONTROL, raw, out);
}

rtloop_wire_status rtloop_decode_control(const uint8_t *data, unsigned length, uint8_t *target,
                                         uint8_t *request, uint8_t *counter, uint16_t *session) {
    int32_t raw[RTLOOP_CONTROL_SIGNALS];
    const rtloop_wire_status st = rtloop_wire_unpack(RTLOOP_CONTROL, data, length, raw);
    if (st < 0) return st;
    *target = (uint8_t)raw[RTLOOP_CONTROL_TARGET];
    *request = (uint8_t)raw[RTLOOP_CONTROL_REQUEST];
    *counter = (uint8_t)raw[RTLOOP_CONTROL_COUNTER];
    *session = (uint16_t)raw[RTLOOP_CONTROL_SESSION];
    return RTLOOP_WIRE_OK;
}

/* Every heartbeat frame has the layout of ARM_HEARTBEAT (CRC, Counter, State, Session). */
static int is_heartbeat_(unsigned frame) {
    return frame == RTLOOP_ARM_HEARTBEAT || frame == RTLOOP_HOST_HEARTBEAT
           || frame == RTLOOP_AGV_HEARTBEAT;
}

rtloop_wire_status rtloop_encode_heartbeat(uint8_t *out, unsigned frame, uint8_t state,
                                           uint8_t counter, uint16_t session) {
    if (!is_heartbeat_(frame)) return RTLOOP_WIRE_E_FRAME;
    int32_t raw[RTLOOP_ARM_HEARTBEAT_SIGNALS] = {0};
    raw[RTLOOP_ARM_HEARTBEAT_COUNTER] = counter;
    raw[RTLOOP_ARM_HEARTBEAT_STATE] = state;
    raw[RTLOOP_ARM_HEARTBEAT_SESSION] = session;
    return rtloop_wire_pack(frame, raw, out);
}

rtloop_wire_status rtloop_decode_heartbeat(const uint8_t *data, unsigned length, unsigned frame,
                                           uint8_t *state, uint8_t *counter,
                                           uint16_t *session) {
    if (!is_heartbeat_(frame)) return RTLOOP_WIRE_E_FRAME;
    int32_t raw[RTLOOP_ARM_HEARTBEAT_SIGNALS];
    const rtloop_wire_status st = rtloop_wire_unpack(frame, data, length, raw);
    if (st < 0) return st;
    *state = (uint8_t)raw[RTLOOP_ARM_HEARTBEAT_STATE];
    *counter = (uint8_t)raw[RTLOOP_ARM_HEARTBEAT_COUNTER];
    *session = (uint16_t)raw[RTLOOP_ARM_HEARTBEAT_SESSION];
    return RTLOOP_WIRE_OK;
}

rtloop_wire_status rtloop_encode_fault(uint8_t out[RTLOOP_ARM_FAULT_LEN], uint8_t active,
                                       uint8_t channel, uint8_t code, uint8_t counter,
                                       uint16_t session) {
    int32_t raw[RTLOOP_ARM_FAULT_SIGNALS] = {0};
    raw[RTLOOP_ARM_FAULT_COUNTER] = counter;
    raw[RTLOOP_ARM_FAULT_ACTIVE] = active;
    raw[RTLOOP_ARM_FAULT_CHANNEL] = channel;
    raw[RTLOOP_ARM_FAULT_FAULTCODE] = code;
    raw[RTLOOP_ARM_FAULT_SESSION] = session;
    return rtloop_wire_pack(RTLOOP_ARM_FAULT, raw, out);
}
