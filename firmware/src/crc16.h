/* CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR
 * (docs/hardware.md, "Wire protocol"; check value of "123456789": 0x29B1). */
#ifndef CRC16_H
#define CRC16_H
#include <stdint.h>

#define CRC16_INIT 0xFFFFu

/* One byte into a running CRC: the byte-wise form of the 0x1021 shift register, with no table,
 * so it costs no flash or SRAM and about 30 AVR cycles a byte. */
static inline uint16_t crc16_update(uint16_t crc, uint8_t byte)
{
    crc = (uint16_t)((crc >> 8) | (crc << 8));
    crc ^= byte;
    crc ^= (uint16_t)((crc & 0xFFu) >> 4);
    crc ^= (uint16_t)(crc << 12);
    crc ^= (uint16_t)((crc & 0xFFu) << 5);
    return crc;
}

uint16_t crc16(const uint8_t *data, uint16_t n);

#endif
