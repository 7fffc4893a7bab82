/* float32 values from the wire without float arithmetic: the AVR's soft float costs 100-200
 * cycles an operation, and a COMMAND's four values took 2700 cycles that way. */
#ifndef F32_H
#define F32_H
#include <stdint.h>

#define F32_ABS(u) ((u) & 0x7FFFFFFFUL)
/* |v| <= 12.0f and |v| <= 2^21 as bit patterns: for finite floats the magnitude's bits order as
 * the magnitudes do, and a NaN or an infinity is above both */
#define F32_BITS_12 0x41400000UL
#define F32_BITS_2_21 0x4A000000UL

/* round(v * scale) (halves away from zero) of the float32 with bits u, for |v| <= 2^21 and
 * scale 1, or |v| <= 2^12 and scale <= 1024 (the caller checks the range first). */
int32_t f32_scaled(uint32_t u, uint16_t scale);

#endif
