/* The firmware's frame reader on the host, for the conformance test against the Python
 * FrameReader: stdin holds chunks, each a length byte (0..64) and that many bytes, fed to one
 * reader in order; stdout gets a line per accepted frame, "TYPE SEQ PAYLOAD-HEX", then
 * "rejected N". Exit 2 on a malformed input. */
#include <stdio.h>
#include "frame.h"

static void print_frame(void *ctx, const frame_t *f)
{
    (void)ctx;
    printf("%u %u ", f->type, f->seq);
    for (uint8_t i = 0; i < f->n; i++)
        printf("%02x", f->payload[i]);
    printf("\n");
}

int main(void)
{
    static frame_reader_t reader;
    uint8_t chunk[256];
    int c;
    frame_reader_init(&reader);
    while ((c = getchar()) != EOF) {
        size_t n = (size_t)c;
        if (n > FRAME_MAX_CHUNK || fread(chunk, 1, n, stdin) != n) {
            fprintf(stderr, "frames: a chunk of %zu bytes (at most %u, and whole)\n", n, FRAME_MAX_CHUNK);
            return 2;
        }
        frame_feed(&reader, chunk, (uint16_t)n, print_frame, NULL);
    }
    printf("rejected %lu\n", (unsigned long)reader.rejected);
    return 0;
}
