/* The bridge's protocol rules, hardware-free (docs/hardware.md "Wire protocol", docs/firmware.md
 * "Protocol version 2"): frames in, STATE frames and motor duties out. main.c feeds it the
 * counts, switches, supply and clock; the same file builds natively. */
#ifndef BRIDGE_H
#define BRIDGE_H
#include <stdint.h>
#include "config.h"
#include "frame.h"
#include "pid.h"

enum { T_STATE = 0x01, T_COMMAND = 0x02, T_REQUEST = 0x03, T_ENABLE = 0x04, T_DISABLE = 0x05, T_HOME = 0x06 };
enum { KIND_TORQUE = 1, KIND_VOLTAGE = 2, KIND_POSITION = 3 };
enum {
    S_ENABLED = 1u << 0, S_WATCHDOG = 1u << 1, S_AT_LIMIT = 1u << 2, S_BAD_FRAME = 1u << 3,
    S_KIND_REFUSED = 1u << 4, S_FAULT = 1u << 5, S_HOMING = 1u << 6,
};
#define WATCHDOG_PERIODS 3u
/* The watchdog acts this long before its 3 periods are over, so the outputs are off within them
 * (a compare interrupt's latency and the write of the pins take a few microseconds). */
#define WATCHDOG_EARLY_US 8u
/* STATE v1: time u32, status u16, n u8, counts i32 x n; v2 appends version u8, switches u8,
 * homed u8. */
#define STATE_MAX_PAYLOAD (7u + 4u * JOINTS + 3u)

typedef void (*bridge_send_t)(const uint8_t *data, uint16_t n);
struct bridge;
/* Fills raw, switches, supply_mv and now_us: called when a frame is taken, so a STATE is sampled
 * on the receipt of its REQUEST. */
typedef void (*bridge_sample_t)(struct bridge *b);
/* Writes duty and power to the pins: called the moment the outputs turn off (DISABLE, the
 * watchdog, a fault), before anything else is done. */
typedef void (*bridge_outputs_t)(const struct bridge *b);

typedef struct bridge {
    /* inputs, set by the caller before bridge_feed / bridge_tick / bridge_poll */
    int32_t raw[MOTORS];      /* the decoders' counts */
    uint8_t switches;         /* bit j: motor j's limit switch closed */
    uint16_t supply_mv;
    int32_t scale;            /* duty steps per mV of the supply, Q16 (bridge_tick) */
    uint32_t now_us;
    uint8_t encoder_fault;    /* the decoders saw a lost edge */
    /* outputs */
    int16_t duty[MOTORS];     /* signed duty, -PWM_STEPS..PWM_STEPS; 0 off */
    uint8_t power;            /* the drivers awake (their SLP pins high) */
    /* state */
    uint16_t status;
    uint8_t enabled, driving, kind, host_version;
    uint32_t period_us, last_command_us, home_started_us;
    int32_t offset[MOTORS];   /* raw counts at the switch: homed counts are raw - offset */
    int32_t last_raw[MOTORS]; /* at the last tick, for the rate check */
    int16_t volts_mv[JOINTS];
    int32_t setpoint[JOINTS];
    int32_t sp_q8[JOINTS];    /* the set-point the PID follows (slewed, or homing's), counts x 256 */
    pid_t_ pid[JOINTS];
    uint8_t homing, homed;    /* masks of joints */
    uint32_t frames_rejected, commands, refused, states;
    uint32_t reader_rejected; /* the reader's count at the last look */
    frame_reader_t reader;
    bridge_send_t send;
    bridge_sample_t sample;
    bridge_outputs_t write_outputs;
    bridge_outputs_t frame_done;  /* after each frame taken (the emulator times frames by it) */
    uint8_t outputs_changed;  /* a frame changed the outputs: the caller writes them */
} bridge_t;

void bridge_init(bridge_t *b, bridge_send_t send, bridge_sample_t sample, bridge_outputs_t write_outputs);
/* Bytes from the host (at most FRAME_MAX_CHUNK); returns the frames accepted. */
int bridge_feed(bridge_t *b, const uint8_t *data, uint16_t n);
/* The 1 ms tick: the encoder checks, the position PIDs, the homing moves. */
void bridge_tick(bridge_t *b);
/* Between ticks, as often as possible: the watchdog; returns 1 when it turned the outputs off. */
uint8_t bridge_poll(bridge_t *b);
/* [us on the device clock] when the watchdog turns the outputs off unless a COMMAND comes first
 * (main.c arms a compare interrupt for it: the poll alone is late by a tick's or a frame's
 * handling when the deadline falls inside one). */
uint32_t bridge_watchdog_due(const bridge_t *b);
/* The watchdog's action: outputs off, WATCHDOG set (if enabled). */
void bridge_watchdog(bridge_t *b);
/* The count the host sees for joint j. */
int32_t bridge_count(const bridge_t *b, uint8_t j);

#endif
