#include "protocol.h"

#include <util/crc16.h>

#include "uart.h"

enum { S_START = 0, S_TYPE, S_LEN, S_TAG, S_PAYLOAD, S_CRC0, S_CRC1 };

uint16_t proto_crc16(uint16_t crc, uint8_t byte) { return _crc_xmodem_update(crc, byte); }

void proto_reset(proto_parser_t *p)
{
    p->state = S_START;
    p->pos = 0;
}

proto_status_t proto_feed(proto_parser_t *p, uint8_t b)
{
    switch (p->state) {
    case S_START:
        if (b == PROTO_START) {
            p->crc = 0xFFFF;
            p->state = S_TYPE;
        }
        return PROTO_NONE;
    case S_TYPE:
        p->type = b;
        p->crc = proto_crc16(p->crc, b);
        p->state = S_LEN;
        return PROTO_NONE;
    case S_LEN:
        p->len = b;
        p->crc = proto_crc16(p->crc, b);
        if (b > PROTO_MAX_PAYLOAD) {
            proto_reset(p);
            return PROTO_ERR_LENGTH;
        }
        p->pos = 0;
        p->state = S_TAG;
        return PROTO_NONE;
    case S_TAG:
        p->tag = b;
        p->crc = proto_crc16(p->crc, b);
        p->state = p->len ? S_PAYLOAD : S_CRC0;
        return PROTO_NONE;
    case S_PAYLOAD:
        p->payload[p->pos++] = b;
        p->crc = proto_crc16(p->crc, b);
        if (p->pos == p->len)
            p->state = S_CRC0;
        return PROTO_NONE;
    case S_CRC0:
        p->rx_crc = b;
        p->state = S_CRC1;
        return PROTO_NONE;
    case S_CRC1:
    default:
        p->rx_crc |= (uint16_t)b << 8;
        proto_reset(p);
        return p->rx_crc == p->crc ? PROTO_FRAME : PROTO_ERR_CRC;
    }
}

void proto_send(uint8_t type, uint8_t tag, const uint8_t *payload, uint8_t len)
{
    uint16_t crc = 0xFFFF;
    uart_putc(PROTO_START);
    uart_putc(type);
    crc = proto_crc16(crc, type);
    uart_putc(len);
    crc = proto_crc16(crc, len);
    uart_putc(tag);
    crc = proto_crc16(crc, tag);
    for (uint8_t i = 0; i < len; i++) {
        uart_putc(payload[i]);
        crc = proto_crc16(crc, payload[i]);
    }
    uart_putc((uint8_t)(crc & 0xFF));
    uart_putc((uint8_t)(crc >> 8));
}
