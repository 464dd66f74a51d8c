/*
 * The thesis's Kalman filter on [theta, gyro bias] (5.6-5.9, 3.33-3.35, Joseph form), float.
 * Same algorithm, step by step, as poise.fusion.kalman1d.ThetaBiasKF (init_from_acc, no wrap).
 */
#ifndef POISE_KALMAN_H
#define POISE_KALMAN_H

#include <stdint.h>

typedef struct {
    float theta; /* rad */
    float bias;  /* rad/s */
    float p00, p01, p11;
    uint8_t initialized;
    float k_theta, k_bias; /* steady-state gain of kalman_ss_step (kalman_reset keeps it) */
} kalman_t;

typedef struct {
    float q_theta; /* Q_thetatheta per step, rad^2 */
    float q_bias;  /* Q_bb per step, (rad/s)^2 */
    float r;       /* R, rad^2 */
} kalman_params_t;

/* theta = 0, bias = 0, P = diag(p0_theta, p0_bias), not initialised. */
void kalman_reset(kalman_t *kf, float p0_theta, float p0_bias);

/*
 * One predict (x- = A x + B w, P- = A P A^T + Q; A = [[1, -h], [0, 1]], B = [h, 0]) and, when
 * z_valid, one correction with z (rad). The first valid z sets theta = z, P00 = R, P01 = 0.
 * A non-finite w holds the state (P grows by Q).
 */
void kalman_step(kalman_t *kf, const kalman_params_t *p, float w, float z, uint8_t z_valid,
                 float h);

/*
 * The same filter with its steady-state gain kf->k_theta, kf->k_bias (the gain the full filter
 * converges to, from the discrete Riccati equation: poise.fusion.kalman1d.steady_state_gain):
 * no covariance, so about a third of the work. P is left untouched.
 */
void kalman_ss_step(kalman_t *kf, float w, float z, uint8_t z_valid, float h);

#endif
