#include "quad.h"

/* x4: index (previous AB) << 2 | (new AB). Forward 0->2->3->1->0 counts +1, backward -1, no
 * change 0, both bits changed QUAD_ERROR. */
static const int8_t STEP[16] = {
    /* from 00 */ 0, -1, +1, QUAD_ERROR,
    /* from 01 */ +1, 0, QUAD_ERROR, -1,
    /* from 10 */ -1, QUAD_ERROR, 0, +1,
    /* from 11 */ QUAD_ERROR, +1, -1, 0,
};

void quad_init(quad_t *q, uint8_t a, uint8_t b)
{
    q->count = 0;
    q->ab = (uint8_t)((a ? 2u : 0u) | (b ? 1u : 0u));
    q->errors = 0;
}

int8_t quad_update(quad_t *q, uint8_t a, uint8_t b, uint8_t mode)
{
    uint8_t ab = (uint8_t)((a ? 2u : 0u) | (b ? 1u : 0u));
    uint8_t prev = q->ab;
    int8_t step;
    q->ab = ab;
    if (mode == 4) {
        step = STEP[(prev << 2) | ab];
        if (step == QUAD_ERROR) {
            if (q->errors < 255u)
                q->errors++;
            return QUAD_ERROR;
        }
    } else if (((prev ^ ab) & 2u) == 0) {
        step = 0;                           /* A did not move: x2 and x1 count A's edges only */
    } else if (mode == 2) {
        step = (int8_t)((a != 0) != (b != 0) ? +1 : -1);
    } else {
        /* x1: A's edges with B low, the one boundary of four states, counted both ways: rising
         * forward +1, falling backward -1. (Rising A either way, -1 with B high, counted
         * forward and backward at different boundaries: a joint dithering across A's rising edge
         * gained a count each time.) */
        step = b ? 0 : (int8_t)(a ? +1 : -1);
    }
    q->count += step;
    return step;
}
