/*
 * Compile-time defaults of the poise firmware (ATmega328P, Arduino UNO, 16 MHz).
 *
 * Every value here can be changed at run time with a SET_PARAMS frame (see PROTOCOL.md)
 * while the device is disarmed. Units are SI: s, rad, rad/s, rad^2, m/s^2.
 */
#ifndef POISE_CONFIG_H
#define POISE_CONFIG_H

#include "gains.h"

#ifndef F_CPU
#define F_CPU 16000000UL
#endif

/* UART: 1 Mbaud (U2X, UBRR = 1: exact at 16 MHz; the UNO's 16U2 bridge supports it). */
#define POISE_UART_UBRR 1

/*
 * Control-loop rate of the standalone mode in Hz, and the default sample period of both modes
 * (SET_PARAMS dt changes it at run time). Default: the LQR design's rate (generated/gains.h);
 * `make LOOP_HZ=500` overrides it.
 */
#ifndef POISE_LOOP_HZ
#define POISE_LOOP_HZ (1.0f / POISE_LQR_DT_S)
#endif
#define POISE_DEFAULT_DT (1.0f / (POISE_LOOP_HZ))

/* Thesis (5.1): gyro noise variance 0.1166 (deg/s)^2 in (rad/s)^2. */
#define POISE_THESIS_GYRO_VAR (0.1166f * 3.04617419786709e-4f)
/* Thesis (5.3) at rest: accelerometer-angle variance 0.1442 deg^2 in rad^2. */
#define POISE_THESIS_ACC_ANGLE_VAR (0.1442f * 3.04617419786709e-4f)

/*
 * Kalman filter [theta, bias] (5.6-5.9) with the thesis's Q = dt sigma^2_gyro I, R = 0.1442 deg^2
 * (poise.fusion.kalman1d.ThetaBiasKFParams.thesis(dt)): per-step Q entries at the nominal dt.
 */
#define POISE_DEFAULT_Q_THETA (POISE_THESIS_GYRO_VAR * POISE_DEFAULT_DT)
#define POISE_DEFAULT_Q_BIAS (POISE_THESIS_GYRO_VAR * POISE_DEFAULT_DT)
#define POISE_DEFAULT_R POISE_THESIS_ACC_ANGLE_VAR
/* Initial covariance: theta0_std = pi rad, bias0_std = 0.035 rad/s (ThetaBiasKFParams). */
#define POISE_KF_P0_THETA 9.8696044f
#define POISE_KF_P0_BIAS (0.035f * 0.035f)

/*
 * Link watchdog (arming.c): disarm when no SENSOR frame came for about 64 ms (WDP1: 2K cycles of
 * the 128 kHz watchdog oscillator), 6 periods of the 100 Hz loop. The oscillator is not exact
 * (datasheet: it varies with voltage and temperature), so this is a safety net, not a clock.
 */
#define POISE_WATCHDOG_MS 64
#define POISE_WATCHDOG_PRESCALER _BV(WDP1)

/* Complementary filter gain c (3.39; thesis 5.2: 0.97). */
#define POISE_DEFAULT_COMP_GAIN 0.97f

/* Lever-arm ratio mu = d1/d2 of the two IMUs (thesis: 0.1251 m / 0.03 m = 4.17). */
#define POISE_DEFAULT_MU (0.1251f / 0.03f)

/* Tilt (rad) beyond which the motor is cut and the device disarms: 30 degrees. */
#define POISE_DEFAULT_FALL_LIMIT 0.52359878f

/*
 * Steady-state Kalman gain [k_theta, k_bias] of the default Q and R above at the default dt
 * (discrete Riccati equation, poise.fusion.kalman1d.steady_state_gain; a test checks these
 * numbers). SET_PARAMS does not change it: SET_KF_GAIN does (PROTOCOL.md).
 */
#define POISE_DEFAULT_KSS_THETA 0.0946111407f
#define POISE_DEFAULT_KSS_BIAS -0.0855626483f
#define POISE_KSS_BIAS_MAX 100.0f /* |k_bias| at most, 1/(rad s) */

/*
 * What SET_PARAMS and SENSOR accept (PROTOCOL.md; poise.hardware.payloads.PARAM_LIMITS and
 * SENSOR_LIMITS hold the same numbers, a test checks they agree). A value outside is refused
 * with ERROR BAD_VALUE; a SENSOR value outside also disarms, and never reaches the estimator.
 */
#define POISE_DT_MIN 1e-4f            /* s: 10 kHz */
#define POISE_DT_MAX 0.1f             /* s: 10 Hz */
#define POISE_Q_MAX 1.0f              /* rad^2, (rad/s)^2 per step */
#define POISE_R_MAX 1.0f              /* rad^2 */
#define POISE_MU_MIN 1e-3f
#define POISE_MU_MAX 1e3f
#define POISE_MU_GAP 1e-3f            /* |1 - mu| at least: (5.5) divides by it */
#define POISE_FALL_LIMIT_MAX 1.5707964f /* rad: 90 deg */
#define POISE_GYRO_MAX 100.0f         /* rad/s: 3x an MPU-6050's 2000 deg/s range */
#define POISE_ACC_MAX 1000.0f         /* m/s^2: 6x a 16 g range */
#define POISE_WHEEL_MAX 10000.0f      /* rad/s: 95 000 rpm */
#define POISE_CAL_MATRIX_MAX 10.0f    /* |entry| of a calibration matrix (SET_CALIB) */

/*
 * Standalone mode (SET_SOURCE, PROTOCOL.md): the firmware reads its own IMUs and encoder on a
 * timer-driven loop. POISE_BOOT_STANDALONE 1 starts in it (a board without a host);
 * the default 0 starts in host-sensor mode (SENSOR frames).
 */
#ifndef POISE_BOOT_STANDALONE
#define POISE_BOOT_STANDALONE 0
#endif
#define POISE_STANDALONE_DT_MIN 1e-3f /* s: the standalone loop runs at 1 kHz at most */
#define POISE_TELEMETRY_DIV 10        /* TELEMETRY frame every 10 loop steps (boot default) */

/* TWI: 400 kHz; every wait on the bus ends after 0.5 ms (8000 cycles: 20 byte times). */
#define POISE_TWI_HZ 400000UL
#define POISE_TWI_TIMEOUT_CYCLES 8000U
/*
 * The loop starts both IMUs' burst reads in the background this many cycles before each tick
 * (1.06 ms: 2 x 153 bits at 400 kHz = 12 240 cycles, plus the TWI interrupt per byte), so the
 * samples are fresh and complete when the step starts.
 */
#define POISE_IMU_LEAD_CYCLES 17000U
/* An IMU that NACKs this many loop periods in a row is reported IMU_MISSING. */
#define POISE_IMU_DEAD_PERIODS 10

/*
 * MPU-6050/9250 set-up: DLPF_CFG 3 (accelerometer 44 Hz, gyro 42 Hz, 1 kHz internal rate),
 * gyro range FS_SEL 1 (+-500 deg/s, 65.5 LSB per deg/s), accelerometer AFS_SEL 1 (+-4 g,
 * 8192 LSB per g).
 */
#define POISE_MPU_DLPF 3
#define POISE_MPU_GYRO_FS 1
#define POISE_MPU_ACC_FS 1

/* Wheel encoder counts per wheel turn after 4x decoding (a 512-line encoder). */
#define POISE_ENCODER_CPR 2048

#endif /* POISE_CONFIG_H */
