/* The bridge firmware in the loop: its ELF on libsimavr's ATmega2560, with the arm's side of its
 * pins driven from Python (ctypes; armlaws' emulator harness).
 *
 * Python sets each motor's encoder position (a quadrature state index: a count at x4) and the
 * shim spreads the edges that get there evenly over the next run, so no two edges of a channel
 * come closer than the run allows; it feeds the UART's input a byte per character time; it
 * collects what the UART sends; it reads the PWM outputs from the timers' registers (the
 * compare value and whether the compare output drives the pin), the direction and sleep pins
 * from PORTA; it sets the limit switches (port C) and the supply sense (ADC0); and it times the
 * firmware's own marks on GPIOR0 (the 1 ms tick, the frame handling) in cycles. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <fcntl.h>
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"
#include "sim_io.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "avr_adc.h"
#include "avr_extint.h"

#define MOTORS 6
#define QUEUE 8192

/* ATmega2560 data-space addresses (avr/iom2560.h; an I/O register is its I/O address + 0x20) */
#define A_PORTA 0x22
#define A_GPIOR0 0x3E
#define A_GPIOR1 0x4A
#define EVENTS 256
#define A_TCCR4A 0xA0
#define A_TCCR5A 0x120
static const uint16_t A_OCR[MOTORS] = {0xA8, 0xAA, 0xAC, 0x128, 0x12A, 0x12C};
static const uint8_t COM_BIT[MOTORS] = {7, 5, 3, 7, 5, 3};   /* COMnx1 in TCCRnA */

/* the encoder channels: motors 0-2 on INT0..INT5 (PD0..PD3, PE4, PE5), 3-5 on PB0..PB5 */
static const char A_PORT[MOTORS] = {'D', 'D', 'E', 'B', 'B', 'B'};
static const uint8_t A_PIN[MOTORS] = {0, 2, 4, 0, 2, 4};
static const uint8_t B_PIN[MOTORS] = {1, 3, 5, 1, 3, 5};

typedef struct {
    avr_t *avr;
    avr_irq_t *a[MOTORS], *b[MOTORS], *sw[MOTORS], *adc0;
    int64_t pos[MOTORS], target[MOTORS];
    uint8_t rx[QUEUE];
    uint32_t rx_head, rx_tail;
    uint8_t tx[QUEUE];
    uint32_t tx_len;
    uint64_t tx_first_cycle;     /* the cycle the first byte still held was sent */
    uint64_t tx_last_cycle;      /* the cycle the last byte was sent */
    uint32_t cycles_per_byte;
    uint64_t next_rx;
    /* marks */
    uint64_t tick_start, frame_start, ticks, frames;
    uint64_t tick_max, frame_max, tick_sum, frame_sum;
    uint64_t outputs_cycle;      /* the last write of the outputs */
    uint64_t sample_cycle;       /* the firmware's last sample of its inputs and clock */
    /* events for Python, in order: (cycle, kind, value): kind 5 a COMMAND taken (at its receipt),
     * 6 the outputs written (value: the drivers awake), 7 a STATE sent (at its sample), 8 the status'
     * low byte changed to value */
    uint64_t ev_cycle[EVENTS];
    uint8_t ev_kind[EVENTS], ev_value[EVENTS];
    uint32_t ev_len;
    int crashed;
    uint64_t instructions;       /* avr_run calls, for the emulator's own speed */
} fw_t;

static void level(avr_irq_t *irq, int64_t pos_state, int channel)
{
    /* forward: AB = 00, 10, 11, 01 (state index mod 4) */
    int s = (int)(((pos_state % 4) + 4) % 4);
    int a = s == 1 || s == 2, b = s == 2 || s == 3;
    avr_raise_irq(irq, channel ? b : a);
}

static void set_pins(fw_t *f, int m)
{
    level(f->a[m], f->pos[m], 0);
    level(f->b[m], f->pos[m], 1);
}

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    fw_t *f = (fw_t *)param;
    if (f->tx_len == 0)
        f->tx_first_cycle = f->avr->cycle;
    if (f->tx_len < QUEUE)
        f->tx[f->tx_len++] = (uint8_t)value;
    f->tx_last_cycle = f->avr->cycle;
}

static void event(fw_t *f, uint8_t kind, uint8_t value, uint64_t cycle)
{
    if (f->ev_len == EVENTS)
        return;  /* Python drains them every physics step, a few a step */
    f->ev_cycle[f->ev_len] = cycle;
    f->ev_kind[f->ev_len] = kind;
    f->ev_value[f->ev_len] = value;
    f->ev_len++;
}

static void on_mark(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    fw_t *f = (fw_t *)param;
    avr->data[addr] = v;
    uint64_t now = avr->cycle, d;
    switch (v) {
    case 1: f->tick_start = now; break;
    case 2:
        d = now - f->tick_start;
        f->ticks++;
        f->tick_sum += d;
        if (d > f->tick_max) f->tick_max = d;
        break;
    case 3: f->frame_start = now; break;
    case 4:
        d = now - f->frame_start;
        f->frames++;
        f->frame_sum += d;
        if (d > f->frame_max) f->frame_max = d;
        break;
    case 6:  /* the outputs written: value 1 while the drivers are awake */
        f->outputs_cycle = now;
        event(f, 6, (avr->data[A_PORTA] >> 6) & 1, now);
        break;
    case 5: event(f, 5, 0, f->sample_cycle); break;  /* a COMMAND, at its receipt */
    case 7: event(f, 7, 0, f->sample_cycle); break;  /* a STATE, at its sample */
    case 8: f->sample_cycle = now; break;
    default: break;
    }
}

static void on_status(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    avr->data[addr] = v;
    event((fw_t *)param, 8, v, avr->cycle);
}

/* The events since the last call (at most max); returns how many. */
int fw_events(fw_t *f, uint64_t *cycle, uint8_t *kind, uint8_t *value, int max)
{
    int n = (int)f->ev_len < max ? (int)f->ev_len : max;
    memcpy(cycle, f->ev_cycle, sizeof(uint64_t) * (size_t)n);
    memcpy(kind, f->ev_kind, (size_t)n);
    memcpy(value, f->ev_value, (size_t)n);
    f->ev_len = 0;
    return n;
}

fw_t *fw_open(const char *elf, uint32_t frequency)
{
    /* simavr prints what it loads and configures on stdout, and its errors on stderr: a harness's
     * stdout is its port line, and its errors one line of its own */
    fflush(stdout);
    fflush(stderr);
    int saved = dup(1), saved_err = dup(2), null = open("/dev/null", O_WRONLY);
    dup2(null, 1);
    dup2(null, 2);
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    avr_t *avr = NULL;
    if (elf_read_firmware(elf, &fw) == 0)
        avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) {
        dup2(saved, 1);
        dup2(saved_err, 2);
        close(saved);
        close(saved_err);
        close(null);
        return NULL;
    }
    fw_t *f = calloc(1, sizeof *f);
    f->avr = avr;
    avr_init(avr);
    fw.frequency = frequency;
    strcpy(fw.mmcu, "atmega2560");
    avr_load_firmware(avr, &fw);
    avr->frequency = frequency;
    avr->avcc = avr->vcc = 5000;
    avr->aref = 5000;
    avr->log = 0;
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_uart_out, f);
    /* the firmware sets every external interrupt to any edge; simavr's default also polls a low pin
     * every cycle for the level mode (40 times slower while an encoder rests on a low level) */
    for (uint8_t i = 0; i < 8; i++)
        avr_extint_set_strict_lvl_trig(avr, i, 0);
    avr_register_io_write(avr, A_GPIOR0, on_mark, f);
    avr_register_io_write(avr, A_GPIOR1, on_status, f);
    for (int m = 0; m < MOTORS; m++) {
        f->a[m] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(A_PORT[m]), A_PIN[m]);
        f->b[m] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(A_PORT[m]), B_PIN[m]);
        f->sw[m] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), m);
        set_pins(f, m);
        avr_raise_irq(f->sw[m], 1);  /* open: the pull-up holds the pin high */
    }
    f->adc0 = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
    /* 1 Mbit/s, as simavr times a byte: start, 8 data, its parity slot, stop: 11 bit times */
    f->cycles_per_byte = frequency / 1000000u * 11u;
    /* the firmware's start (it writes its UART's baud rate, which simavr prints) */
    while (avr->cycle < frequency / 1000u && avr->state != cpu_Crashed && avr->state != cpu_Done)
        avr_run(avr);
    fflush(stdout);
    fflush(stderr);
    dup2(saved, 1);
    dup2(saved_err, 2);
    close(saved);
    close(saved_err);
    close(null);
    return f;
}

void fw_close(fw_t *f)
{
    if (!f)
        return;
    avr_terminate(f->avr);
    free(f->avr);
    free(f);
}

void fw_set_position(fw_t *f, int motor, int64_t state_index)
{
    f->target[motor] = state_index;
}

int64_t fw_position(fw_t *f, int motor)
{
    return f->pos[motor];
}

void fw_set_switch(fw_t *f, int motor, int closed)
{
    avr_raise_irq(f->sw[motor], closed ? 0 : 1);
}

void fw_set_supply(fw_t *f, uint32_t millivolts_at_pin)
{
    avr_raise_irq(f->adc0, millivolts_at_pin);
}

/* Queue bytes for the UART's input; returns how many were taken. */
int fw_write(fw_t *f, const uint8_t *data, int n)
{
    int i = 0;
    for (; i < n; i++) {
        uint32_t next = (f->rx_head + 1) % QUEUE;
        if (next == f->rx_tail)
            break;
        f->rx[f->rx_head] = data[i];
        f->rx_head = next;
    }
    return i;
}

/* The bytes the UART sent since the last call (at most max). */
int fw_read(fw_t *f, uint8_t *out, int max)
{
    int n = (int)f->tx_len < max ? (int)f->tx_len : max;
    memcpy(out, f->tx, (size_t)n);
    memmove(f->tx, f->tx + n, f->tx_len - (uint32_t)n);
    f->tx_len -= (uint32_t)n;
    return n;
}

uint64_t fw_tx_first_cycle(fw_t *f) { return f->tx_first_cycle; }
uint64_t fw_tx_last_cycle(fw_t *f) { return f->tx_last_cycle; }
uint32_t fw_cycles_per_byte(fw_t *f) { return f->cycles_per_byte; }
uint64_t fw_cycle(fw_t *f) { return f->avr->cycle; }
uint64_t fw_instructions(fw_t *f) { return f->instructions; }
int fw_state(fw_t *f) { return f->avr->state; }
int fw_crashed(fw_t *f) { return f->crashed; }

/* Run `cycles` cycles: encoder edges spread evenly towards each target, a received byte every
 * character time. Returns 0, or -1 if the core crashed or stopped. */
int fw_run(fw_t *f, uint64_t cycles)
{
    avr_t *avr = f->avr;
    uint64_t start = avr->cycle, end = start + cycles;
    uint64_t next[MOTORS], step[MOTORS];
    for (int m = 0; m < MOTORS; m++) {
        int64_t d = f->target[m] - f->pos[m];
        uint64_t k = (uint64_t)(d < 0 ? -d : d);
        step[m] = k ? cycles / k : 0;
        next[m] = k ? start + step[m] / 2 : UINT64_MAX;
    }
    if (f->next_rx < start)
        f->next_rx = start;
    while (avr->cycle < end) {
        uint64_t event = end;
        for (int m = 0; m < MOTORS; m++)
            if (next[m] < event)
                event = next[m];
        if (f->rx_tail != f->rx_head && f->next_rx < event)
            event = f->next_rx;
        while (avr->cycle < event) {
            int state = avr_run(avr);
            f->instructions++;
            if (state == cpu_Crashed || state == cpu_Done) {
                f->crashed = 1;
                return -1;
            }
        }
        for (int m = 0; m < MOTORS; m++) {
            if (next[m] <= avr->cycle) {
                f->pos[m] += f->target[m] > f->pos[m] ? 1 : -1;
                set_pins(f, m);
                next[m] = f->pos[m] == f->target[m] ? UINT64_MAX : next[m] + step[m];
            }
        }
        if (f->rx_tail != f->rx_head && f->next_rx <= avr->cycle) {
            avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), f->rx[f->rx_tail]);
            f->rx_tail = (f->rx_tail + 1) % QUEUE;
            f->next_rx = avr->cycle + f->cycles_per_byte;
        }
    }
    return 0;
}

/* The outputs: duty[m] in 1/(TOP+1) steps with its sign (negative: the direction pin high),
 * 0 while the compare output is disconnected or the drivers sleep; returns the PORTA byte. */
int fw_outputs(fw_t *f, int32_t *duty)
{
    uint8_t *d = f->avr->data;
    uint8_t porta = d[A_PORTA];
    int awake = (porta >> 6) & 1;
    for (int m = 0; m < MOTORS; m++) {
        uint8_t tccra = d[m < 3 ? A_TCCR4A : A_TCCR5A];
        int on = awake && ((tccra >> COM_BIT[m]) & 1);
        int32_t mag = on ? (int32_t)(d[A_OCR[m]] | (d[A_OCR[m] + 1] << 8)) + 1 : 0;
        duty[m] = (porta >> m) & 1 ? -mag : mag;
    }
    return porta;
}

/* The marks' figures: [ticks, tick max, tick sum, frames, frame max, frame sum, outputs cycle] */
void fw_marks(fw_t *f, uint64_t *out)
{
    out[0] = f->ticks; out[1] = f->tick_max; out[2] = f->tick_sum;
    out[3] = f->frames; out[4] = f->frame_max; out[5] = f->frame_sum;
    out[6] = f->outputs_cycle;
}

void fw_reset_marks(fw_t *f)
{
    f->ticks = f->tick_max = f->tick_sum = f->frames = f->frame_max = f->frame_sum = 0;
}
