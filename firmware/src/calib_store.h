/*
 * The IMU calibration the driver applies (mpu6050.c), in RAM: three triads (IMU 1's and IMU 2's
 * accelerometers, IMU 1's gyro), each calibrated = M (raw - b) in SI units. At start-up it is
 * the build's calib.h, or, if the EEPROM holds a valid record, that record: magic "PC",
 * version 1, the three triads (3 x 12 float32), CRC-16/CCITT-FALSE over all of it (PROTOCOL.md:
 * SET_CALIB writes it, CLEAR_CALIB erases it).
 */
#ifndef POISE_CALIB_STORE_H
#define POISE_CALIB_STORE_H

#include <stdint.h>

#define CAL_ACC1 0
#define CAL_ACC2 1
#define CAL_GYR 2
#define CAL_TRIADS 3

typedef struct {
    float bias[3];   /* m/s^2 or rad/s */
    float matrix[9]; /* row-major */
} cal_triad_t;

extern cal_triad_t cal_triads[CAL_TRIADS];
extern uint8_t cal_from_eeprom; /* 1: the EEPROM record is in use, 0: calib.h */

/* calib.h, then the EEPROM record if its CRC holds. */
void calib_load(void);
/* Replace one triad and write the whole record to the EEPROM (blocking: about 3.4 ms a changed
 * byte on the chip). */
void calib_store(uint8_t triad, const cal_triad_t *t);
/* Invalidate the EEPROM record and go back to calib.h. */
void calib_clear(void);

#endif
