#include "f32.h"

int32_t f32_scaled(uint32_t u, uint16_t scale)
{
    int16_t e = (int16_t)((u >> 23) & 0xFFu);
    if (e == 0)
        return 0;                               /* zero, or below 1.2e-38 */
    uint32_t m = (u & 0x7FFFFFUL) | 0x800000UL;  /* v = m * 2^(e - 150) */
    int16_t shift = (int16_t)(e - 150);
    if (scale > 1) {
        m >>= 8;                                /* 16 bits of m: m * scale stays in 32 bits */
        shift += 8;
    }
    uint32_t p = m * scale, r;
    if (shift >= 0)
        r = p << shift;
    else if (shift < -31)
        r = 0;
    else
        r = (p + (1UL << (-shift - 1))) >> (-shift);
    return (u & 0x80000000UL) ? -(int32_t)r : (int32_t)r;
}
