/* Build options and the arm's constants (docs/firmware.md explains each). Every option can be
 * set on make's command line: make QUAD=2 JOINTS=6. */
#ifndef CONFIG_H
#define CONFIG_H

/* Joints the host drives, the first JOINTS of the six motors in pin-map order (waist,
 * shoulder, elbow, wrist pitch, wrist roll, gripper). armlaws drives four by default: its model
 * of the ED7220C locks the wrist roll and has no gripper joint. */
#ifndef JOINTS
#define JOINTS 4
#endif
#define MOTORS 6

/* Quadrature decoding: 4 (every edge of A and B), 2 (every edge of A) or 1 (A's edges with B
 * low: rising forward, falling backward). x2 and x1 take A's interrupts on both edges. */
#ifndef QUAD
#define QUAD 4
#endif

#define PROTOCOL_VERSION 2

/* PWM: timers 4 and 5 in fast PWM with TOP = ICRn: 16 MHz / (TOP + 1) = 25 kHz, above hearing
 * and within the Pololu G2 drivers' 100 kHz. A duty is 0..PWM_STEPS. */
#define PWM_TOP 639u
#define PWM_STEPS (PWM_TOP + 1u)

#define TICK_HZ 1000u

/* A voltage COMMAND beyond the motors' 12 V rating, or a position set-point beyond 2^21 counts
 * (760 rad at the waist's 2758.6 counts/rad: the host's supervisor keeps it inside the joint
 * limits, this catches a host that sends garbage), is refused as out of range (f32.h). */
/* The supply below which the motor power counts as cut (the E-stop): the firmware then holds its
 * outputs at 0 and reports FAULT. */
#define SUPPLY_MIN_MV 6000
/* Supply sense: ADC0 behind a 47k / 10k divider, AVcc reference (5 V): mV = adc * 5000 * 57 /
 * (10 * 1024). */
#define SUPPLY_NUM 28500L
#define SUPPLY_DEN 1024L

/* Encoder fault: more counts in one 1 ms tick than any motor can make. The fastest joint under
 * no load, the wrist roll at 20 rad/s with 477.5 counts/rad, makes 9.6 counts a millisecond;
 * the waist 3.7. 40 a millisecond is beyond every motor by four times. */
#define MAX_COUNTS_PER_TICK 40

/* Position route: PID on counts at 1 kHz, gains in 1/256 duty steps (Q8): u = (KP e + KI sum e
 * + KD (e - e_prev)) / 256, clipped to +-PWM_STEPS. */
#define PID_SHIFT 8
/* The position route's set-point moves towards the host's at most this fast (SLEW: counts/s): 1.5 rad/s
 * at each joint's counts per radian (urdf/ed7220c.toml [encoders]): the PID overshoots a ramp's
 * speed (2.2 rad/s at the wrist pitch, measured in the emulated loop), inside the 3 rad/s limits
 * the host's supervisor enforces; at 2.5 rad/s it went past them, and without the ramp to 3.3. */
#define POSITION_SLEW_Q8 {SLEW(4138L), SLEW(3131L), SLEW(3782L), SLEW(1635L), SLEW(716L), SLEW(716L)}

/* Homing: each joint's set-point moves towards its switch at HOME_SPEED counts/s (0.11 rad/s
 * at the waist, 0.28 at the wrist pitch) and the position PID follows it, so gravity on the
 * shoulder cannot stall the move as a fixed duty would; HOME_TIMEOUT_MS for all of them. */
#define HOME_SPEED 300L
#define HOME_STEP_Q8 ((HOME_SPEED * 256L + TICK_HZ / 2) / TICK_HZ)  /* counts / 256 a tick */
#define HOME_TIMEOUT_MS 30000UL

#endif
