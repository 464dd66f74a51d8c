/*
 * MPU-6050 / MPU-9250-class IMUs on the TWI bus (twi.h): start-up, burst read, SI conversion.
 *
 * mpu_init: WHO_AM_I (0x75) must read 0x68 (MPU-6050), 0x71 (MPU-9250) or 0x73 (MPU-9255);
 * PWR_MGMT_1 (0x6B) = 0x01 (awake, PLL on the X gyro), CONFIG (0x1A) = POISE_MPU_DLPF,
 * SMPLRT_DIV (0x19) = 0, GYRO_CONFIG (0x1B) = POISE_MPU_GYRO_FS << 3, ACCEL_CONFIG (0x1C) =
 * POISE_MPU_ACC_FS << 3, each range read back. mpu_read: one burst of the 14 bytes
 * ACCEL_XOUT_H .. GYRO_ZOUT_L (big endian). mpu_gravity: SI with the configured ranges, then
 * the calibration (calib_store.h: calib.h or the EEPROM record; calibrated = M (raw - b),
 * poise calibrate's model), for the
 * components the pendulum uses: accelerometer x and z (folded into (5.5)), gyro y (the pivot).
 * Mounting: the IMU's axes are the body's (x tangential, z from the pivot out, y the pivot).
 */
#ifndef POISE_MPU6050_H
#define POISE_MPU6050_H

#include <stdint.h>

#include "twi.h"

#define MPU_ADDR_1 0x68 /* AD0 low: IMU 1, at d1 */
#define MPU_ADDR_2 0x69 /* AD0 high: IMU 2, at d2 */

#define MPU_REG_SMPLRT_DIV 0x19
#define MPU_REG_CONFIG 0x1A
#define MPU_REG_GYRO_CONFIG 0x1B
#define MPU_REG_ACCEL_CONFIG 0x1C
#define MPU_REG_ACCEL_XOUT_H 0x3B
#define MPU_REG_PWR_MGMT_1 0x6B
#define MPU_REG_WHO_AM_I 0x75
#define MPU_BURST_LEN 14

typedef enum {
    MPU_OK = 0,
    MPU_ERR_NACK = TWI_ERR_NACK,
    MPU_ERR_TIMEOUT = TWI_ERR_TIMEOUT,
    MPU_ERR_BUS = TWI_ERR_BUS,
    MPU_ERR_STUCK = TWI_ERR_STUCK,
    MPU_ERR_WHO_AM_I = 5, /* answered, but not an MPU-6050/9250 (or a range did not stick) */
} mpu_status_t;

typedef struct {
    int16_t acc[3]; /* LSB */
    int16_t temp;
    int16_t gyr[3]; /* LSB */
} mpu_raw_t;

/* Check, wake and configure the IMU at addr; *who gets the WHO_AM_I byte (0 if unread). */
mpu_status_t mpu_init(uint8_t addr, uint8_t *who);
/* One 14-byte burst read. */
mpu_status_t mpu_read(uint8_t addr, mpu_raw_t *raw);
/* The 14 big-endian register bytes of a burst as words (a background read's buffer). */
void mpu_decode(const uint8_t b[MPU_BURST_LEN], mpu_raw_t *raw);
/*
 * Precompute, for the configured ranges and mu = d1/d2, the two linear maps from the raw
 * samples of both IMUs to the gravity estimate of (5.5), g = (a1 - mu a2) / (1 - mu) with
 * a_n = M_n (raw_n lsb - b_n) (calib.h), and IMU 1's calibrated gyro y. Call at start-up and
 * whenever mu changes.
 */
void mpu_calib_init(float mu);
/* Gravity x/z (m/s^2) of (5.5) and the pivot rate (rad/s) from the two raw samples: 12
 * multiplications for g (instead of 12 for the calibration and 6 for (5.5)), 3 for the rate. */
void mpu_gravity(const mpu_raw_t *r1, const mpu_raw_t *r2, float *gx, float *gz, float *rate);

#endif
