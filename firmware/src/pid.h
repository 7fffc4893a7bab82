/* A PID on counts in integers (the AVR has no FPU: a float PID for six joints would take half
 * of the 1 ms tick). */
#ifndef PID_H
#define PID_H
#include <stdint.h>

typedef struct {
    int16_t kp, ki, kd;     /* Q8: duty steps x 256 per count, per count-tick, per count/tick */
    int32_t sum;            /* integral of the error [count ticks], clamped */
    int32_t prev;           /* the last count (derivative on the measurement: no kick on a new set-point) */
    int32_t sum_limit;      /* |sum| bound: ki * sum alone reaches full duty at most */
} pid_t_;

/* sum_limit: |sum| bound, PWM_STEPS * 256 / ki (the integral alone reaches full duty), given
 * rather than divided here: a 32-bit division costs 700 AVR cycles. */
void pid_init(pid_t_ *p, int16_t kp, int16_t ki, int16_t kd, int32_t sum_limit, int32_t count);
/* One tick: the duty in [-limit, limit] towards setpoint from count. */
int16_t pid_step(pid_t_ *p, int32_t setpoint, int32_t count, int16_t limit);

#endif
