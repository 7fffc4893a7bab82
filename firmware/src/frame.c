#include "frame.h"
#include "crc16.h"
#include <string.h>

void frame_reader_init(frame_reader_t *r)
{
    r->len = 0;
    r->resyncing = 0;
    r->rejected = 0;
}

static void reject(frame_reader_t *r)
{
    if (!r->resyncing)
        r->rejected++;
    r->resyncing = 1;
}

static void drop(frame_reader_t *r, uint16_t k)
{
    memmove(r->buf, r->buf + k, r->len - k);
    r->len -= k;
}

/* Whether a complete frame with a right CRC starts at buf[i]. */
static int valid_at(const frame_reader_t *r, uint16_t i)
{
    if (r->len < i + 2u || r->buf[i + 1] < 3u)
        return 0;
    uint16_t end = i + 1u + 1u + r->buf[i + 1] + 2u;
    if (r->len < end)
        return 0;
    uint16_t crc = crc16(r->buf + i + 1, end - 2u - (i + 1u));
    return (uint16_t)(r->buf[end - 2] | (r->buf[end - 1] << 8)) == crc;
}

static int find_start(const frame_reader_t *r, uint16_t from)
{
    for (uint16_t i = from; i < r->len; i++)
        if (r->buf[i] == FRAME_START)
            return (int)i;
    return -1;
}

/* The offset of the first complete frame with a right CRC after offset 0, or 0 if none. */
static uint16_t valid_after(const frame_reader_t *r)
{
    int i = find_start(r, 1);
    while (i >= 0) {
        if (valid_at(r, (uint16_t)i))
            return (uint16_t)i;
        i = find_start(r, (uint16_t)i + 1u);
    }
    return 0;
}

int frame_feed(frame_reader_t *r, const uint8_t *data, uint16_t n, frame_sink_t sink, void *ctx)
{
    if (n > FRAME_MAX_CHUNK)
        return -1;
    memcpy(r->buf + r->len, data, n);
    r->len += n;
    int accepted = 0;
    for (;;) {
        int start = find_start(r, 0);
        if (start < 0) {
            if (r->len)
                reject(r);
            r->len = 0;
            return accepted;
        }
        if (start) {
            reject(r);
            drop(r, (uint16_t)start);
        }
        if (r->len < 2)
            return accepted;
        uint8_t length = r->buf[1];
        if (length < 3) {
            reject(r);
            drop(r, 1);
            continue;
        }
        uint16_t end = 1u + 1u + length + 2u;
        if (r->len < end) {
            uint16_t later = valid_after(r);
            if (!later)
                return accepted;      /* wait for the rest */
            reject(r);                /* a complete good frame starts inside this one: noise */
            drop(r, later);
            continue;
        }
        if (!valid_at(r, 0)) {
            reject(r);
            drop(r, 1);
            continue;
        }
        frame_t f;
        f.type = r->buf[2];
        f.seq = (uint16_t)(r->buf[3] | (r->buf[4] << 8));
        f.n = (uint8_t)(length - 3u);
        f.payload = r->buf + FRAME_HEADER;
        sink(ctx, &f);
        accepted++;
        drop(r, end);
        r->resyncing = 0;
    }
}

uint16_t frame_encode(uint8_t *out, uint8_t type, uint16_t seq, const uint8_t *payload, uint8_t n)
{
    out[0] = FRAME_START;
    out[1] = (uint8_t)(3u + n);
    out[2] = type;
    out[3] = (uint8_t)(seq & 0xFFu);
    out[4] = (uint8_t)(seq >> 8);
    if (n && payload != out + FRAME_HEADER)
        memcpy(out + FRAME_HEADER, payload, n);
    uint16_t crc = crc16(out + 1, (uint16_t)(4u + n));
    out[FRAME_HEADER + n] = (uint8_t)(crc & 0xFFu);
    out[FRAME_HEADER + n + 1] = (uint8_t)(crc >> 8);
    return (uint16_t)(FRAME_OVERHEAD + n);
}
