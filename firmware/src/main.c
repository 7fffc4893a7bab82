/* The bridge on an Arduino Mega 2560: the hardware around bridge.c (pin map: docs/firmware.md).
 *
 * Interrupts: the encoders (INT0..INT5 for motors 0-2, PCINT0 on port B for motors 3-5), the
 * UART's receive and transmit, and timer 2's 1 kHz tick. The main loop does the rest, so an
 * encoder edge never waits for the control law: it drains received bytes into the frame reader,
 * runs the tick when it is due, and checks the watchdog between them on the microsecond clock.
 *
 * GPIOR0 marks the loop's work for the emulator (a register, not a pin: one cycle a write):
 * 1/2 tick begin/end, 3/4 frame handling begin/end (a chunk of received bytes, cut after each
 * frame taken), 5 a COMMAND taken, 6 outputs written, 7 a
 * STATE sent, 8 the inputs and the clock sampled (a frame's receipt: the instant 5 and 7 are of). GPIOR1 holds the status' low byte after each
 * change. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <string.h>
#include "bridge.h"
#include "quad.h"

#define MARK(x) (GPIOR0 = (x))
enum { MARK_TICK = 1, MARK_TICK_END = 2, MARK_FRAME = 3, MARK_FRAME_END = 4, MARK_COMMAND = 5, MARK_OUTPUTS = 6,
       MARK_SAMPLED = 7, MARK_SAMPLE = 8 };

/* -- the clock: timer 2 in CTC at 1 kHz (16 MHz / 64 / 250), 4 us a count ---------------- */

static volatile uint32_t ms;
static volatile uint8_t tick_due;

ISR(TIMER2_COMPA_vect)
{
    ms++;
    tick_due = 1;
}

static uint32_t micros(void)
{
    uint8_t sreg = SREG;
    cli();
    uint32_t m = ms;
    uint8_t t = TCNT2;
    if ((TIFR2 & _BV(OCF2A)) && t < 125)
        m++;  /* the compare matched but its interrupt has not run yet */
    SREG = sreg;
    return m * 1000u + (uint32_t)t * 4u;
}

/* -- the watchdog's deadline: timer 1 at 4 us a count (16 MHz / 64), compare A -------------
 * The main loop checks the watchdog between its other work, which is late by up to a tick's or
 * a frame's handling (0.4 ms) when the deadline falls inside one; the compare interrupt cuts the
 * drivers' sleep pin and the PWM pins at the deadline itself. */

#define SLEEP_PIN PA6
static volatile uint8_t watchdog_fired;
static uint32_t armed_for;

ISR(TIMER1_COMPA_vect)
{
    PORTA &= (uint8_t)~_BV(SLEEP_PIN);  /* every driver asleep */
    TCCR4A &= (uint8_t)~(_BV(COM4A1) | _BV(COM4B1) | _BV(COM4C1));
    TCCR5A &= (uint8_t)~(_BV(COM5A1) | _BV(COM5B1) | _BV(COM5C1));
    TIMSK1 &= (uint8_t)~_BV(OCIE1A);
    watchdog_fired = 1;
    MARK(MARK_OUTPUTS);
}

static void watchdog_init(void)
{
    TCCR1A = 0;
    TCCR1B = _BV(CS11) | _BV(CS10);     /* normal mode, /64: wraps every 262 ms */
}

/* Arm the compare for the bridge's deadline (when it moved); a deadline beyond the timer's
 * 262 ms range is left to the main loop's poll. */
static void watchdog_arm(const bridge_t *b)
{
    if (!b->enabled) {
        TIMSK1 &= (uint8_t)~_BV(OCIE1A);
        armed_for = 0;
        return;
    }
    uint32_t due = bridge_watchdog_due(b);
    if (due == armed_for)
        return;
    armed_for = due;
    uint8_t sreg = SREG;
    cli();
    uint16_t t1 = TCNT1;                /* read with the clock, so the two agree to a count */
    int32_t left = (int32_t)(due - micros());
    if (left <= 8 || left > 250000L) {
        TIMSK1 &= (uint8_t)~_BV(OCIE1A);
    } else {
        OCR1A = (uint16_t)(t1 + (uint16_t)(left / 4));
        TIFR1 = _BV(OCF1A);
        TIMSK1 |= _BV(OCIE1A);
    }
    SREG = sreg;
}

/* -- the encoders ----------------------------------------------------------------------- */

static quad_t enc[MOTORS];
static volatile uint8_t enc_errors;

static inline void decode(uint8_t m, uint8_t a, uint8_t b)
{
    if (quad_update(&enc[m], a, b, QUAD) == QUAD_ERROR)
        enc_errors = 1;
}

ISR(INT0_vect) { uint8_t p = PIND; decode(0, p & _BV(PD0), p & _BV(PD1)); }
ISR(INT1_vect, ISR_ALIASOF(INT0_vect));
ISR(INT2_vect) { uint8_t p = PIND; decode(1, p & _BV(PD2), p & _BV(PD3)); }
ISR(INT3_vect, ISR_ALIASOF(INT2_vect));
ISR(INT4_vect) { uint8_t p = PINE; decode(2, p & _BV(PE4), p & _BV(PE5)); }
ISR(INT5_vect, ISR_ALIASOF(INT4_vect));

static uint8_t portb_last;

ISR(PCINT0_vect)
{
    uint8_t p = PINB, changed = p ^ portb_last;
    portb_last = p;
    if (changed & 0x03u) decode(3, p & _BV(PB0), p & _BV(PB1));
    if (changed & 0x0Cu) decode(4, p & _BV(PB2), p & _BV(PB3));
    if (changed & 0x30u) decode(5, p & _BV(PB4), p & _BV(PB5));
}

static void encoders_init(void)
{
    DDRD &= (uint8_t)~0x0Fu;
    DDRE &= (uint8_t)~(_BV(PE4) | _BV(PE5));
    DDRB &= (uint8_t)~0x3Fu;
    quad_init(&enc[0], PIND & _BV(PD0), PIND & _BV(PD1));
    quad_init(&enc[1], PIND & _BV(PD2), PIND & _BV(PD3));
    quad_init(&enc[2], PINE & _BV(PE4), PINE & _BV(PE5));
    portb_last = PINB;
    quad_init(&enc[3], portb_last & _BV(PB0), portb_last & _BV(PB1));
    quad_init(&enc[4], portb_last & _BV(PB2), portb_last & _BV(PB3));
    quad_init(&enc[5], portb_last & _BV(PB4), portb_last & _BV(PB5));
#if QUAD == 4
    EICRA = 0x55u;                      /* INT0..3 on any edge */
    EICRB = 0x05u;                      /* INT4, INT5 on any edge */
    EIMSK = 0x3Fu;
    PCMSK0 = 0x3Fu;
#elif QUAD == 2
    EICRA = 0x11u;                      /* INT0, INT2 (channel A) on any edge */
    EICRB = 0x01u;
    EIMSK = _BV(INT0) | _BV(INT2) | _BV(INT4);
    PCMSK0 = 0x15u;                     /* channel A of motors 3-5 */
#elif QUAD == 1
    /* A's edges both ways, as at x2: quad_update counts those with B low, and knows an edge of
     * A by A's level at the call before. With INT0/2/4 on the rising edge alone it saw A high at
     * every call and counted nothing on motors 0-2. */
    EICRA = 0x11u;
    EICRB = 0x01u;
    EIMSK = _BV(INT0) | _BV(INT2) | _BV(INT4);
    PCMSK0 = 0x15u;
#else
#error "QUAD must be 1, 2 or 4"
#endif
    EIFR = 0xFFu;
    PCIFR = _BV(PCIF0);
    PCICR = _BV(PCIE0);
}

/* -- the motors: timers 4 and 5, fast PWM, TOP = ICR at 25 kHz ------------------------------ */

/* OCRnx of motors 0..5, and the COM bits that connect each to its pin */
static volatile uint16_t *const OCR[MOTORS] = {&OCR4A, &OCR4B, &OCR4C, &OCR5A, &OCR5B, &OCR5C};
static volatile uint8_t *const TCCRA[MOTORS] = {&TCCR4A, &TCCR4A, &TCCR4A, &TCCR5A, &TCCR5A, &TCCR5A};
static const uint8_t COM[MOTORS] = {_BV(COM4A1), _BV(COM4B1), _BV(COM4C1), _BV(COM5A1), _BV(COM5B1), _BV(COM5C1)};

static void motors_init(void)
{
    PORTA &= (uint8_t)~0x7Fu;           /* directions low, drivers asleep */
    DDRA |= 0x7Fu;                      /* PA0..5 direction, PA6 the drivers' SLP */
    PORTH &= (uint8_t)~(_BV(PH3) | _BV(PH4) | _BV(PH5));
    DDRH |= _BV(PH3) | _BV(PH4) | _BV(PH5);
    PORTL &= (uint8_t)~(_BV(PL3) | _BV(PL4) | _BV(PL5));
    DDRL |= _BV(PL3) | _BV(PL4) | _BV(PL5);
    ICR4 = PWM_TOP;
    ICR5 = PWM_TOP;
    TCCR4A = _BV(WGM41);                /* mode 14: fast PWM, TOP = ICR4; pins disconnected */
    TCCR4B = _BV(WGM43) | _BV(WGM42) | _BV(CS40);
    TCCR5A = _BV(WGM51);
    TCCR5B = _BV(WGM53) | _BV(WGM52) | _BV(CS50);
}

/* A duty of 0 disconnects the pin (low): OCR = 0 in fast PWM would still pulse one cycle a period. */
static void outputs_write(const struct bridge *b)
{
    uint8_t dir = 0, sreg = SREG;
    cli();  /* the watchdog's interrupt must not be undone half-way through */
    uint8_t power = b->power && !watchdog_fired;
    for (uint8_t m = 0; m < MOTORS; m++) {
        int16_t d = power ? b->duty[m] : 0;
        uint16_t mag = (uint16_t)(d < 0 ? -d : d);
        if (d < 0)
            dir |= (uint8_t)(1u << m);
        if (mag) {
            *OCR[m] = mag - 1u;
            *TCCRA[m] |= COM[m];
        } else {
            *TCCRA[m] &= (uint8_t)~COM[m];
            *OCR[m] = 0;
        }
    }
    PORTA = (uint8_t)((PORTA & 0x80u) | dir | (power ? _BV(SLEEP_PIN) : 0));
    SREG = sreg;
    if (b->enabled)
        PORTB |= _BV(PB7);
    else
        PORTB &= (uint8_t)~_BV(PB7);
    MARK(MARK_OUTPUTS);
}

/* -- the switches and the supply ------------------------------------------------------------ */

static void inputs_init(void)
{
    DDRC &= (uint8_t)~0x3Fu;
    PORTC |= 0x3Fu;                     /* pull-ups: a closed switch pulls its pin low */
    DDRB |= _BV(PB7);                   /* the board's LED: on while enabled */
    ADMUX = _BV(REFS0);                 /* AVcc reference, ADC0 */
    ADCSRB = 0;
    ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);  /* 125 kHz: 104 us a conversion */
    ADCSRA |= _BV(ADSC);
}

static uint16_t supply_mv;

static void supply_sample(void)
{
    if (ADCSRA & _BV(ADSC))
        return;                         /* still converting */
    supply_mv = (uint16_t)((int32_t)ADC * SUPPLY_NUM / SUPPLY_DEN);
    ADCSRA |= _BV(ADSC);
}

/* -- the UART: 1 Mbit/s (UBRR 0, normal speed: exact at 16 MHz; simavr ignores U2X), 8N1, rings
 * of 128 bytes ---------------------------------------------------------------------------- */

#define RING 128u
static volatile uint8_t rx[RING], tx[RING];
static volatile uint8_t rx_head, rx_tail, tx_head, tx_tail;

ISR(USART0_RX_vect)
{
    uint8_t c = UDR0, next = (uint8_t)((rx_head + 1u) & (RING - 1u));
    if (next != rx_tail) {              /* a full ring drops the byte: the CRC rejects its frame */
        rx[rx_head] = c;
        rx_head = next;
    }
}

ISR(USART0_UDRE_vect)
{
    if (tx_head == tx_tail) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1u) & (RING - 1u));
}

static void uart_send(const uint8_t *data, uint16_t n)
{
    uint8_t free = (uint8_t)((tx_tail - tx_head - 1u) & (RING - 1u));
    if (n > free)
        return;                         /* a whole frame or none: the host asks again */
    for (uint16_t i = 0; i < n; i++) {
        tx[tx_head] = data[i];
        tx_head = (uint8_t)((tx_head + 1u) & (RING - 1u));
    }
    UCSR0B |= _BV(UDRIE0);
}

static uint8_t uart_take(uint8_t *out)
{
    uint8_t n = 0;
    while (rx_tail != rx_head && n < FRAME_MAX_CHUNK) {
        out[n++] = rx[rx_tail];
        rx_tail = (uint8_t)((rx_tail + 1u) & (RING - 1u));
    }
    return n;
}

static void uart_init(void)
{
    UCSR0A = 0;
    UBRR0 = 0;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

/* -- the loop ------------------------------------------------------------------------------- */

static bridge_t bridge;

/* a frame's handling ends, the next frame of the same chunk begins */
static void frame_done(const struct bridge *b)
{
    (void)b;
    MARK(MARK_FRAME_END);
    MARK(MARK_FRAME);
}

static void sample_inputs(struct bridge *b)
{
    cli();
    for (uint8_t m = 0; m < MOTORS; m++)
        b->raw[m] = enc[m].count;
    uint8_t errors = enc_errors;
    enc_errors = 0;
    sei();
    b->encoder_fault = errors;
    b->switches = (uint8_t)(~PINC & 0x3Fu);
    b->supply_mv = supply_mv;
    b->now_us = micros();
    MARK(MARK_SAMPLE);
}

int main(void)
{
    motors_init();
    inputs_init();
    encoders_init();
    uart_init();
    watchdog_init();
    bridge_init(&bridge, uart_send, sample_inputs, outputs_write);
    bridge.frame_done = frame_done;
    TCCR2A = _BV(WGM21);
    OCR2A = 249;
    TCCR2B = _BV(CS22);                 /* /64 */
    TIMSK2 = _BV(OCIE2A);
    sei();
    uint8_t chunk[FRAME_MAX_CHUNK];
    for (;;) {
        uint8_t n = uart_take(chunk);
        if (n) {
            MARK(MARK_FRAME);
            uint32_t commands = bridge.commands, states = bridge.states;
            bridge.outputs_changed = 0;
            bridge_feed(&bridge, chunk, n);  /* samples the inputs when a frame is taken */
            if (bridge.outputs_changed)
                outputs_write(&bridge);
            if (bridge.states != states)
                MARK(MARK_SAMPLED);
            if (bridge.commands != commands)
                MARK(MARK_COMMAND);
            MARK(MARK_FRAME_END);
        }
        if (tick_due) {
            tick_due = 0;
            MARK(MARK_TICK);
            supply_sample();
            sample_inputs(&bridge);
            bridge_tick(&bridge);
            outputs_write(&bridge);
            MARK(MARK_TICK_END);
        }
        bridge.now_us = micros();
        if (watchdog_fired) {
            bridge_watchdog(&bridge);   /* the interrupt cut the pins; now the bridge's state */
            watchdog_fired = 0;
            outputs_write(&bridge);
        } else if (bridge_poll(&bridge)) {
            outputs_write(&bridge);
        }
        watchdog_arm(&bridge);
        if ((uint8_t)bridge.status != GPIOR1)
            GPIOR1 = (uint8_t)bridge.status;
    }
}
