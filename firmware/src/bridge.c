#include "bridge.h"
#include "f32.h"
#include <string.h>

/* Gains of the position route, per joint (Q8, pid.h), tuned in the emulated loop on the twin's
 * plant with the robot's motor estimates (docs/firmware.md); a real arm needs its own. */
static const int16_t KP[MOTORS] = {3000, 3000, 3000, 2000, 2000, 2000};
#define KI_ARM 20    /* waist, shoulder, elbow */
#define KI_WRIST 10  /* wrist pitch, wrist roll, gripper */
static const int16_t KI[MOTORS] = {KI_ARM, KI_ARM, KI_ARM, KI_WRIST, KI_WRIST, KI_WRIST};
static const int16_t KD[MOTORS] = {12000, 12000, 12000, 6000, 6000, 6000};
#define SUM_LIMIT(ki) (((int32_t)PWM_STEPS << PID_SHIFT) / (ki))
static const int32_t KI_SUM_LIMIT[MOTORS] = {SUM_LIMIT(KI_ARM), SUM_LIMIT(KI_ARM), SUM_LIMIT(KI_ARM),
                                             SUM_LIMIT(KI_WRIST), SUM_LIMIT(KI_WRIST), SUM_LIMIT(KI_WRIST)};
/* The way each joint turns towards its switch: -1 towards negative counts. */
static const int8_t HOME_DIR[MOTORS] = {-1, -1, -1, -1, -1, -1};
/* the position route's slew, counts / 256 a tick, folded at compile time (a 32-bit division a joint
 * in the tick cost 700 cycles each) */
#define SLEW(speed) (((speed) * 256L + TICK_HZ / 2) / TICK_HZ)
static const int32_t SLEW_Q8[MOTORS] = POSITION_SLEW_Q8;


static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void put_u32(uint8_t *p, uint32_t x)
{
    p[0] = (uint8_t)x;
    p[1] = (uint8_t)(x >> 8);
    p[2] = (uint8_t)(x >> 16);
    p[3] = (uint8_t)(x >> 24);
}

int32_t bridge_count(const bridge_t *b, uint8_t j)
{
    return b->raw[j] - b->offset[j];
}

static void outputs_off(bridge_t *b)
{
    memset(b->duty, 0, sizeof b->duty);
    b->power = 0;
    b->enabled = b->driving = 0;
    b->homing = 0;
    b->status &= (uint16_t)~(S_ENABLED | S_HOMING);
    if (b->write_outputs)
        b->write_outputs(b);
}

void bridge_init(bridge_t *b, bridge_send_t send, bridge_sample_t sample, bridge_outputs_t write_outputs)
{
    memset(b, 0, sizeof *b);
    frame_reader_init(&b->reader);
    b->send = send;
    b->sample = sample;
    b->write_outputs = write_outputs;
    b->host_version = 1;
}

static int16_t clamp16(int32_t x, int16_t limit)
{
    return (int16_t)(x < -limit ? -limit : (x > limit ? limit : x));
}

/* The voltage route: duty = volts / supply, clipped at full duty when the supply sags below
 * the command. */
static void voltage_duties(bridge_t *b)
{
    if (b->supply_mv < SUPPLY_MIN_MV || !b->scale)
        return;
    int32_t scale = b->scale;
    for (uint8_t j = 0; j < JOINTS; j++)
        b->duty[j] = clamp16(((int32_t)b->volts_mv[j] * scale + (1L << 15)) >> 16, PWM_STEPS);
}

static void send_state(bridge_t *b, uint16_t seq)
{
    uint8_t out[FRAME_OVERHEAD + STATE_MAX_PAYLOAD];
    uint8_t *p = out + FRAME_HEADER;
    uint16_t status = b->status;
    if (b->switches)
        status |= S_AT_LIMIT;
    put_u32(p, b->now_us);
    p[4] = (uint8_t)status;
    p[5] = (uint8_t)(status >> 8);
    p[6] = JOINTS;
    for (uint8_t j = 0; j < JOINTS; j++)
        put_u32(p + 7 + 4 * j, (uint32_t)bridge_count(b, j));
    uint8_t n = 7u + 4u * JOINTS;
    if (b->host_version >= 2) {
        p[n] = PROTOCOL_VERSION;
        p[n + 1] = b->switches;
        p[n + 2] = b->homed;
        n += 3;
    }
    b->status &= (uint16_t)~S_BAD_FRAME;  /* reported once */
    b->states++;
    b->send(out, frame_encode(out, T_STATE, seq, p, n));
}

static void bad_frame(bridge_t *b)
{
    b->status |= S_BAD_FRAME;
    b->frames_rejected++;
}

static void command(bridge_t *b, const frame_t *f)
{
    if (f->n < 2 || f->n != 2u + 4u * f->payload[1]) {
        bad_frame(b);
        return;
    }
    uint8_t kind = f->payload[0], n = f->payload[1];
    if ((kind != KIND_VOLTAGE && kind != KIND_POSITION) || n != JOINTS) {
        /* torque needs a current sensor, which this build has not */
        b->status |= S_KIND_REFUSED;
        b->refused++;
        return;
    }
    uint32_t limit = kind == KIND_VOLTAGE ? F32_BITS_12 : F32_BITS_2_21;
    for (uint8_t j = 0; j < JOINTS; j++) {
        if (F32_ABS(get_u32(f->payload + 2 + 4 * j)) > limit) {
            /* non-finite or out of range: refused as malformed, and the outputs made safe (a host
             * sending this is broken) */
            bad_frame(b);
            memset(b->duty, 0, sizeof b->duty);
            b->driving = 0;
            return;
        }
    }
    b->commands++;
    if (!b->enabled)
        return;
    if (b->homing)
        b->homing = 0;  /* the host took over: the homing move ends */
    b->status &= (uint16_t)~S_HOMING;
    b->last_command_us = b->now_us;
    if (kind != b->kind || !b->driving) {
        for (uint8_t j = 0; j < JOINTS; j++) {
            pid_init(&b->pid[j], KP[j], KI[j], KD[j], KI_SUM_LIMIT[j], bridge_count(b, j));
            b->sp_q8[j] = bridge_count(b, j) * 256L;  /* the slewed set-point starts where the joint is */
        }
    }
    b->kind = kind;
    b->driving = 1;
    b->power = 1;
    for (uint8_t j = 0; j < JOINTS; j++) {
        uint32_t u = get_u32(f->payload + 2 + 4 * j);
        if (kind == KIND_VOLTAGE)
            b->volts_mv[j] = (int16_t)f32_scaled(u, 1000);
        else
            b->setpoint[j] = f32_scaled(u, 1);
    }
    if (kind == KIND_VOLTAGE)
        voltage_duties(b);  /* acts at once, not at the next tick */
}

static void handle(bridge_t *b, const frame_t *f)
{
    switch (f->type) {
    case T_COMMAND:
        command(b, f);
        return;
    case T_REQUEST:
        if (b->homing)
            b->last_command_us = b->now_us;  /* a homing host polls: its REQUESTs feed the watchdog */
        break;
    case T_ENABLE: {
        if (f->n != 4 && f->n != 5) {
            bad_frame(b);
            return;
        }
        uint32_t period = get_u32(f->payload);
        if (!period) {
            bad_frame(b);
            return;
        }
        b->period_us = period;
        b->host_version = f->n == 5 && f->payload[4] >= 2 ? 2 : 1;
        memset(b->duty, 0, sizeof b->duty);
        b->enabled = 1;
        b->driving = 0;
        b->power = 0;
        b->last_command_us = b->now_us;
        b->status = (uint16_t)((b->status | S_ENABLED) & ~(S_WATCHDOG | S_KIND_REFUSED | S_FAULT));
        break;
    }
    case T_DISABLE:
        outputs_off(b);
        break;
    case T_HOME:
        if (f->n != 1 || !b->enabled || (f->payload[0] & (uint8_t)~((1u << JOINTS) - 1u))) {
            bad_frame(b);
            return;
        }
        memset(b->duty, 0, sizeof b->duty);
        b->driving = 0;
        b->homing = f->payload[0];
        b->homed &= (uint8_t)~b->homing;
        b->power = b->homing != 0;
        for (uint8_t j = 0; j < JOINTS; j++) {
            pid_init(&b->pid[j], KP[j], KI[j], KD[j], KI_SUM_LIMIT[j], bridge_count(b, j));
            b->sp_q8[j] = bridge_count(b, j) * 256L;  /* every joint held, the homed ones moving */
        }
        b->home_started_us = b->last_command_us = b->now_us;
        if (b->homing)
            b->status |= S_HOMING;
        break;
    default:
        return;  /* a type this device does not know: ignored, as the host ignores one */
    }
    send_state(b, f->seq);
}

static void on_frame(void *ctx, const frame_t *f)
{
    bridge_t *b = (bridge_t *)ctx;
    if (b->sample)
        b->sample(b);
    b->outputs_changed = 1;
    handle(b, f);
    if (b->frame_done)
        b->frame_done(b);
}

int bridge_feed(bridge_t *b, const uint8_t *data, uint16_t n)
{
    int accepted = frame_feed(&b->reader, data, n, on_frame, b);
    if (b->reader.rejected != b->reader_rejected) {
        b->frames_rejected += b->reader.rejected - b->reader_rejected;
        b->reader_rejected = b->reader.rejected;
        b->status |= S_BAD_FRAME;
    }
    return accepted;
}

static void fault(bridge_t *b)
{
    outputs_off(b);
    b->status |= S_FAULT;
}

void bridge_tick(bridge_t *b)
{
    /* duty steps per mV of the supply (Q16), once a tick: a COMMAND's handling needs no division */
    b->scale = b->supply_mv >= SUPPLY_MIN_MV ? ((int32_t)PWM_STEPS << 16) / b->supply_mv : 0;
    uint8_t jump = 0;
    for (uint8_t j = 0; j < MOTORS; j++) {
        int32_t d = b->raw[j] - b->last_raw[j];
        if (d > MAX_COUNTS_PER_TICK || d < -MAX_COUNTS_PER_TICK)
            jump = 1;
        b->last_raw[j] = b->raw[j];
    }
    if (jump || b->encoder_fault) {
        if (!(b->status & S_FAULT))
            fault(b);
        return;
    }
    if (!b->enabled)
        return;
    if (b->supply_mv < SUPPLY_MIN_MV) {
        fault(b);  /* the motor power is cut (the E-stop) */
        return;
    }
    if (b->homing) {
        for (uint8_t j = 0; j < JOINTS; j++) {
            uint8_t bit = (uint8_t)(1u << j);
            if ((b->homing & bit) && (b->switches & bit)) {
                b->offset[j] = b->raw[j];   /* this count is 0 from now on: hold it there */
                b->homing &= (uint8_t)~bit;
                b->homed |= bit;
                b->sp_q8[j] = 0;
            } else if (b->homing & bit) {
                b->sp_q8[j] += HOME_DIR[j] * HOME_STEP_Q8;
            }
            b->duty[j] = pid_step(&b->pid[j], b->sp_q8[j] >> 8, bridge_count(b, j), PWM_STEPS);
        }
        if (!b->homing) {
            memset(b->duty, 0, sizeof b->duty);
            b->status &= (uint16_t)~S_HOMING;
            b->power = 0;             /* done: the gearboxes hold the arm, as while disabled */
        } else if ((uint32_t)(b->now_us - b->home_started_us) > HOME_TIMEOUT_MS * 1000UL) {
            fault(b);  /* a switch that never closed: a broken switch or a jammed joint */
        }
        return;
    }
    if (!b->driving)
        return;
    if (b->kind == KIND_POSITION) {
        for (uint8_t j = 0; j < JOINTS; j++) {
            int32_t to = b->setpoint[j] * 256L - b->sp_q8[j], slew = SLEW_Q8[j];
            b->sp_q8[j] += to > slew ? slew : (to < -slew ? -slew : to);
            b->duty[j] = pid_step(&b->pid[j], b->sp_q8[j] >> 8, bridge_count(b, j), PWM_STEPS);
        }
    } else {
        voltage_duties(b);  /* the supply may have moved */
    }
}

uint32_t bridge_watchdog_due(const bridge_t *b)
{
    return b->last_command_us + WATCHDOG_PERIODS * b->period_us - WATCHDOG_EARLY_US;
}

void bridge_watchdog(bridge_t *b)
{
    if (b->enabled) {
        outputs_off(b);
        b->status |= S_WATCHDOG;
    }
}

uint8_t bridge_poll(bridge_t *b)
{
    if (b->enabled && (int32_t)(b->now_us - bridge_watchdog_due(b)) >= 0) {
        bridge_watchdog(b);
        return 1;
    }
    return 0;
}
