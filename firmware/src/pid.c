#include "pid.h"
#include "config.h"

void pid_init(pid_t_ *p, int16_t kp, int16_t ki, int16_t kd, int32_t sum_limit, int32_t count)
{
    p->kp = kp;
    p->ki = ki;
    p->kd = kd;
    p->sum = 0;
    p->prev = count;
    p->sum_limit = sum_limit;
}

static int32_t clamp32(int32_t x, int32_t lo, int32_t hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

int16_t pid_step(pid_t_ *p, int32_t setpoint, int32_t count, int16_t limit)
{
    /* errors beyond 2^15 counts saturate the output anyway; the clamp keeps the products in 32 bits */
    int32_t e = clamp32(setpoint - count, -32767L, 32767L);
    int32_t d = clamp32(p->prev - count, -32767L, 32767L);
    p->prev = count;
    int32_t u = (int32_t)p->kp * e + (int32_t)p->ki * p->sum + (int32_t)p->kd * d;
    u >>= PID_SHIFT;
    /* conditional integration: the sum does not grow while the output is saturated that way */
    if (!((u >= limit && e > 0) || (u <= -limit && e < 0)))
        p->sum = clamp32(p->sum + e, -p->sum_limit, p->sum_limit);
    return (int16_t)clamp32(u, -limit, limit);
}
