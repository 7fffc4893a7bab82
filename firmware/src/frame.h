/* Frames of the wire protocol (docs/hardware.md): the receiver and the encoder.
 *
 * The receiver is the host's FrameReader rule for rule, so that both accept the same frames in
 * the same order however the stream is cut (tests/firmware/test_conformance.py feeds both the
 * same chunks): it scans for START, reads LEN, waits for the whole frame and checks the CRC; on
 * a bad CRC or a LEN below 3 it drops the START byte only; while it waits for the rest of a
 * frame, a complete frame with a right CRC starting later in its buffer shows the first START
 * was noise, and it resumes there at once. */
#ifndef FRAME_H
#define FRAME_H
#include <stdint.h>

#define FRAME_START 0xA5u
#define FRAME_HEADER 5u                      /* START, LEN, TYPE, SEQ */
#define FRAME_OVERHEAD (FRAME_HEADER + 2u)   /* + CRC */
#define FRAME_MAX_LEN 255u
#define FRAME_MAX_BYTES (FRAME_MAX_LEN + 4u) /* 259: START, LEN, LEN bytes, CRC */
/* The buffer holds an incomplete frame (at most 258 bytes) plus one chunk fed at once: a feed
 * of more than FRAME_MAX_CHUNK bytes must be cut by the caller (the firmware's chunks are its
 * UART ring, 64 bytes at most). */
#define FRAME_MAX_CHUNK 64u
#define FRAME_BUFFER (FRAME_MAX_BYTES - 1u + FRAME_MAX_CHUNK)

typedef struct {
    uint8_t type;
    uint16_t seq;
    uint8_t n;                  /* payload bytes */
    const uint8_t *payload;     /* valid until the next frame_feed */
} frame_t;

typedef struct {
    uint8_t buf[FRAME_BUFFER];
    uint16_t len;
    uint8_t resyncing;          /* a rejection was counted since the last good frame */
    uint32_t rejected;          /* bad stretches between good frames, each once */
} frame_reader_t;

/* Called for every accepted frame, in order; the payload is valid during the call only. */
typedef void (*frame_sink_t)(void *ctx, const frame_t *frame);

void frame_reader_init(frame_reader_t *r);
/* Feed n <= FRAME_MAX_CHUNK bytes (returns -1, feeding nothing, for more); returns the frames
 * accepted. */
int frame_feed(frame_reader_t *r, const uint8_t *data, uint16_t n, frame_sink_t sink, void *ctx);
/* Encode a frame into out (at least n + FRAME_OVERHEAD bytes); returns its length. */
uint16_t frame_encode(uint8_t *out, uint8_t type, uint16_t seq, const uint8_t *payload, uint8_t n);

#endif
