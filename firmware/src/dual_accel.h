/*
 * Tilt from the upright from two accelerometers on one line through the pivot
 * (thesis 5.4-5.5 as corrected in poise.measure.dual_accel).
 */
#ifndef POISE_DUAL_ACCEL_H
#define POISE_DUAL_ACCEL_H

#include <stdint.h>

/*
 * Gravity g = (a1 - mu a2) / (1 - mu) (the tangential and centripetal terms, proportional to
 * the distance from the pivot, cancel); the angle of (5.5), zero hanging down, is
 * atan2(g_x, -g_z), and the tilt from the upright is that minus pi, i.e. atan2(-g_x, g_z).
 *
 * a1x, a1z, a2x, a2z : specific force (m/s^2) of the sensors at d1 and d2, x tangential,
 *                      z from the pivot towards the sensors.
 * inv_one_minus_mu   : 1 / (1 - mu), mu = d1/d2 (negative for the prototype's mu = 4.17: it
 *                      keeps the quadrant; dropping it puts the angle off by pi).
 * mu                 : d1 / d2.
 * tilt (out)         : tilt from the upright in rad, (-pi, pi].
 * Returns 1, or 0 when the gravity estimate is zero (angle undefined; *tilt untouched).
 */
uint8_t dual_accel_tilt(float a1x, float a1z, float a2x, float a2z, float mu,
                        float inv_one_minus_mu, float *tilt);

/* The last part of dual_accel_tilt: the tilt of a gravity estimate (gx, gz) already formed
 * (the standalone driver folds (5.5) into its calibration, mpu6050.h). */
uint8_t dual_accel_tilt_of(float gx, float gz, float *tilt);

#endif
