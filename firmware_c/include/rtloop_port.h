/* The port layer: what the drive (rtloop_drive.h) needs from the board, and nothing else.
 *
 * An MCU project fills in one rtloop_port with five functions and passes it to
 * rtloop_drive_init; the drive never touches a peripheral itself. Every function gets the
 * `ctx` pointer of the struct back (the board's own state: a CAN handle, a timer ...).
 *
 * Calling context. The drive calls these functions only from inside its own API calls
 * (rtloop_drive_init, _on_frame, _tick, _sample, _actuate, _request, _raise_fault,
 * _shutdown), on the caller's stack, and never re-enters itself. The drive is not
 * reentrant: call all its functions from one context (one thread, or one ISR priority),
 * or serialise them (for example: the CAN receive ISR only queues frames and the control
 * loop feeds them to rtloop_drive_on_frame). The port functions themselves therefore
 * need not be reentrant with respect to the drive, but `send` may be called while a CAN
 * interrupt of the board runs.
 *
 * Units are the wire's (hal/wire/rtloop.dbc): torque in 0.1 N m per LSB, positions in
 * encoder counts (2^20 per revolution by default), velocities in 0.001 rad/s per LSB;
 * time in microseconds. No floating point anywhere.
 */
#ifndef RTLOOP_PORT_H
#define RTLOOP_PORT_H

#include <stdint.h>

typedef struct rtloop_port {
    void *ctx;

    /* Monotonic time in microseconds, wrapping modulo 2^32 (71.6 min): a free-running
     * timer, a DWT cycle counter divided down, ... It must never go backwards (other
     * than the wrap) and must advance at 1 MHz +- the clock's tolerance. The drive reads
     * it once per API call and compares times only by their difference, so the wrap is
     * harmless; it must be called at least every 2^31 us - 10^9 us (19 min) to keep its
     * timers right (any control loop does). */
    uint32_t (*now_us)(void *ctx);

    /* Queue one classic CAN data frame (11-bit `id`, `length` 0..8 bytes) for
     * transmission and return 0; nonzero if it could not be queued (the drive counts it
     * in counts.tx_failed and goes on: it never retries or blocks). Must not block for
     * longer than the control period; the data is only valid during the call. */
    int (*send)(void *ctx, uint16_t id, const uint8_t *data, uint8_t length);

    /* Set the power stage: `enabled` 1 = apply `torque` (three joints, 0.1 N m per LSB,
     * already clamped, ramped and zeroed by the watchdog) with the holding brakes
     * released; 0 = power stage off and brakes on (`torque` is then all zero). Called once
     * per rtloop_drive_actuate and by rtloop_drive_shutdown. */
    void (*apply_torque)(void *ctx, const int16_t torque[3], int enabled);

    /* Read the three joints: `position` in encoder counts (multi-turn, int32; outside the
     * wire's int24 the drive latches ENCODER_FAULT), `velocity` in 0.001 rad/s (int32: the
     * drive's estimate, unsaturated; the state frame saturates it to int16). Called once
     * per rtloop_drive_sample; the values are the sample the state frames report. */
    void (*read_encoders)(void *ctx, int32_t position[3], int32_t velocity[3]);

    /* A random 16-bit session nonce, 1..65535, from a true random source (a hardware
     * RNG, or a CSPRNG seeded from one): a replayed log or a second host must not guess
     * it. Called at rtloop_drive_init and each time the drive enters IDLE. A 0 is drawn
     * again (up to 8 draws, then 1 is used: fix the RNG). */
    uint16_t (*random)(void *ctx);
} rtloop_port;

#endif
