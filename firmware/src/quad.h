/* Quadrature decoding (A leads B going forward: AB = 00, 10, 11, 01, 00, ...). */
#ifndef QUAD_H
#define QUAD_H
#include <stdint.h>

#define QUAD_ERROR 2   /* both channels changed at once: an edge was lost */

typedef struct {
    int32_t count;
    uint8_t ab;        /* the last state, A << 1 | B */
    uint8_t errors;    /* illegal transitions, saturating */
} quad_t;

void quad_init(quad_t *q, uint8_t a, uint8_t b);
/* The new pin levels of one encoder (after an interrupt on either channel); returns -1, 0, +1 or
 * QUAD_ERROR. mode: 4 (every edge), 2 (every edge of A) or 1 (A's edges with B low: one a
 * cycle of four states, counted both ways; config.h QUAD). */
int8_t quad_update(quad_t *q, uint8_t a, uint8_t b, uint8_t mode);

#endif
