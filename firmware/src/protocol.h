/*
 * Binary frames (PROTOCOL.md, version 2): 0xA5, type, length, tag, payload[length], CRC-16
 * (little endian). CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor)
 * over type, length, tag and payload. Every reply carries the tag of the frame it answers
 * (0 when that frame failed to parse: its tag cannot be trusted).
 */
#ifndef POISE_PROTOCOL_H
#define POISE_PROTOCOL_H

#include <stdint.h>
#include <string.h>

#define PROTO_START 0xA5
#define PROTO_MAX_PAYLOAD 64

/* host -> device */
#define MSG_SENSOR 0x01
#define MSG_ARM 0x02
#define MSG_DISARM 0x03
#define MSG_SET_MODE 0x04
#define MSG_SET_PARAMS 0x05
#define MSG_GET_STATE 0x06
#define MSG_RESET 0x07
#define MSG_GET_PARAMS 0x08
#define MSG_SET_GAINS 0x09
#define MSG_GET_GAINS 0x0A
#define MSG_SET_KF_GAIN 0x0B
#define MSG_GET_KF_GAIN 0x0C
#define MSG_SET_SOURCE 0x0D
#define MSG_SET_CALIB 0x0E
#define MSG_GET_CALIB 0x0F
#define MSG_CLEAR_CALIB 0x10
/* device -> host */
#define MSG_STATE 0x81
#define MSG_ERROR 0x82
#define MSG_PARAMS 0x83
#define MSG_GAINS 0x84
#define MSG_KF_GAIN 0x85
#define MSG_TELEMETRY 0x86 /* unsolicited (tag 0), standalone mode */
#define MSG_CALIB 0x87

/* ERROR codes */
#define ERR_BAD_CRC 1
#define ERR_BAD_LENGTH 2
#define ERR_UNKNOWN_TYPE 3
#define ERR_ARM_REFUSED 4
#define ERR_ARMED 5
#define ERR_BAD_VALUE 6
/* standalone mode: sensor and loop faults (unsolicited, tag 0; detail: the I2C address) */
#define ERR_I2C_NACK 7
#define ERR_I2C_TIMEOUT 8
#define ERR_I2C_BUS 9
#define ERR_I2C_STUCK 10
#define ERR_IMU_MISSING 11
#define ERR_LOOP_OVERRUN 12
#define ERR_WRONG_SOURCE 13

#define SENSOR_LEN 24
#define STATE_LEN 31
#define PARAMS_LEN 28
#define GAINS_LEN 16
#define KF_GAIN_LEN 8
#define SOURCE_LEN 2
#define SET_CALIB_LEN 49 /* u8 triad, 3 + 9 f32 */
#define CALIB_LEN 50     /* u8 triad, u8 source (0 calib.h, 1 EEPROM), 3 + 9 f32 */
#define TELEMETRY_LEN 50

typedef enum { PROTO_NONE = 0, PROTO_FRAME, PROTO_ERR_CRC, PROTO_ERR_LENGTH } proto_status_t;

typedef struct {
    uint8_t state; /* parser state */
    uint8_t type;
    uint8_t len;
    uint8_t tag;
    uint8_t pos;
    uint16_t crc;
    uint16_t rx_crc;
    uint8_t payload[PROTO_MAX_PAYLOAD];
} proto_parser_t;

/* Payload fields, little endian (the AVR's own byte order). */
static inline void put_f32(uint8_t *b, float v) { memcpy(b, &v, 4); }
static inline void put_u16(uint8_t *b, uint16_t v) { memcpy(b, &v, 2); }
static inline float get_f32(const uint8_t *b)
{
    float v;
    memcpy(&v, b, 4);
    return v;
}

uint16_t proto_crc16(uint16_t crc, uint8_t byte);
void proto_reset(proto_parser_t *p);
/*
 * Feed one byte. PROTO_FRAME: a complete frame with a good CRC is in p->type/len/payload.
 * PROTO_ERR_CRC / PROTO_ERR_LENGTH: a frame was dropped (p->type says which type it claimed).
 * After a frame or an error the parser hunts for the next start byte.
 */
proto_status_t proto_feed(proto_parser_t *p, uint8_t byte);
void proto_send(uint8_t type, uint8_t tag, const uint8_t *payload, uint8_t len);

#endif
