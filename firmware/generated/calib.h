/*
 * IMU calibration applied by the firmware's driver (src/mpu6050.c): calibrated = M (raw - b)
 * in SI units (m/s^2, rad/s), the model of poise calibrate's JSON files. This committed copy is
 * the identity (no correction); `poise firmware build --calib FILE [--calib2 FILE2]` writes
 * one from calibration files into the build directory, which takes precedence.
 */
#ifndef POISE_CALIB_H
#define POISE_CALIB_H

#define POISE_CALIB_SOURCE "identity (no calibration file)"

/* IMU 1 (at d1): accelerometer bias (m/s^2) and correction matrix */
static const float POISE_CAL_ACC1_BIAS[3] = {0.0f, 0.0f, 0.0f};
static const float POISE_CAL_ACC1_MATRIX[3][3] = {{1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}};
/* IMU 2 (at d2): accelerometer, its matrix including the alignment into IMU 1's frame */
static const float POISE_CAL_ACC2_BIAS[3] = {0.0f, 0.0f, 0.0f};
static const float POISE_CAL_ACC2_MATRIX[3][3] = {{1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}};
/* IMU 1's gyroscope: bias (rad/s) and correction matrix */
static const float POISE_CAL_GYR_BIAS[3] = {0.0f, 0.0f, 0.0f};
static const float POISE_CAL_GYR_MATRIX[3][3] = {{1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}};

#endif /* POISE_CALIB_H */
