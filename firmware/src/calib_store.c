#include "calib_store.h"

#include <avr/eeprom.h>
#include <string.h>

#include "calib.h"
#include "protocol.h"

#define CAL_MAGIC 0x4350 /* "PC" */
#define CAL_VERSION 1

typedef struct {
    uint16_t magic;
    uint8_t version;
    cal_triad_t triads[CAL_TRIADS];
    uint16_t crc;
} cal_record_t;

#define CAL_EEPROM ((cal_record_t *)0)

cal_triad_t cal_triads[CAL_TRIADS];
uint8_t cal_from_eeprom;

static uint16_t record_crc(const cal_record_t *r)
{
    const uint8_t *b = (const uint8_t *)r;
    uint16_t crc = 0xFFFF;
    for (uint16_t i = 0; i < offsetof(cal_record_t, crc); i++)
        crc = proto_crc16(crc, b[i]);
    return crc;
}

static void set_triad(cal_triad_t *t, const float b[3], const float m[3][3])
{
    memcpy(t->bias, b, sizeof t->bias);
    memcpy(t->matrix, m, sizeof t->matrix);
}

void calib_load(void)
{
    set_triad(&cal_triads[CAL_ACC1], POISE_CAL_ACC1_BIAS, POISE_CAL_ACC1_MATRIX);
    set_triad(&cal_triads[CAL_ACC2], POISE_CAL_ACC2_BIAS, POISE_CAL_ACC2_MATRIX);
    set_triad(&cal_triads[CAL_GYR], POISE_CAL_GYR_BIAS, POISE_CAL_GYR_MATRIX);
    cal_from_eeprom = 0;
    cal_record_t r;
    eeprom_read_block(&r, CAL_EEPROM, sizeof r);
    if (r.magic == CAL_MAGIC && r.version == CAL_VERSION && r.crc == record_crc(&r)) {
        memcpy(cal_triads, r.triads, sizeof cal_triads);
        cal_from_eeprom = 1;
    }
}

void calib_store(uint8_t triad, const cal_triad_t *t)
{
    cal_triads[triad] = *t;
    cal_record_t r;
    r.magic = CAL_MAGIC;
    r.version = CAL_VERSION;
    memcpy(r.triads, cal_triads, sizeof r.triads);
    r.crc = record_crc(&r);
    eeprom_update_block(&r, CAL_EEPROM, sizeof r);
    cal_from_eeprom = 1;
}

void calib_clear(void)
{
    eeprom_update_word(&CAL_EEPROM->magic, 0xFFFF);
    calib_load();
}
