/* CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR
 * (docs/hardware.md, "Wire protocol"; check value of "123456789": 0x29B1). */
#ifndef CRC16_H
#define CRC16_H
#include <stdint.h>

#define CRC16_INIT 0xFFFFu

/* A table of the 0x1021 register's 256 byte steps: 512 bytes of flash (PROGMEM on the AVR: no
 * SRAM), about 12 cycles a byte against 30 for the table-free form; a frame's CRC is most of
 * the cycles of its handling. */
#ifdef __AVR__
#include <avr/pgmspace.h>
#define CRC16_TABLE(i) pgm_read_word(&crc16_table[i])
#else
#define PROGMEM
#define CRC16_TABLE(i) (crc16_table[i])
#endif
extern const uint16_t crc16_table[256] PROGMEM;

static inline uint16_t crc16_update(uint16_t crc, uint8_t byte)
{
    return (uint16_t)((crc << 8) ^ CRC16_TABLE((uint8_t)((crc >> 8) ^ byte)));
}

uint16_t crc16(const uint8_t *data, uint16_t n);

#endif
