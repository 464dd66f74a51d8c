#include "kalman.h"

#include <math.h>

void kalman_reset(kalman_t *kf, float p0_theta, float p0_bias)
{
    kf->theta = 0.0f;
    kf->bias = 0.0f;
    kf->p00 = p0_theta;
    kf->p01 = 0.0f;
    kf->p11 = p0_bias;
    kf->initialized = 0;
}

void kalman_ss_step(kalman_t *kf, float w, float z, uint8_t z_valid, float h)
{
    if (isfinite(w))
        kf->theta += h * (w - kf->bias);
    if (z_valid) {
        if (kf->initialized) {
            float y = z - kf->theta;
            kf->theta += kf->k_theta * y;
            kf->bias += kf->k_bias * y;
        } else {
            kf->theta = z;
            kf->initialized = 1;
        }
    }
}

void kalman_step(kalman_t *kf, const kalman_params_t *p, float w, float z, uint8_t z_valid,
                 float h)
{
    float p00 = kf->p00, p01 = kf->p01, p11 = kf->p11;
    if (isfinite(w)) {
        kf->theta += h * (w - kf->bias);
        p00 = p00 - 2.0f * h * p01 + h * h * p11 + p->q_theta;
        p01 = p01 - h * p11;
        p11 = p11 + p->q_bias;
    } else {
        p00 += p->q_theta;
        p11 += p->q_bias;
    }
    if (z_valid) {
        if (kf->initialized) {
            float y = z - kf->theta;
            float s = p00 + p->r;
            float k0 = p00 / s;
            float k1 = p01 / s;
            kf->theta += k0 * y;
            kf->bias += k1 * y;
            float a = 1.0f - k0;
            float n00 = a * a * p00 + k0 * k0 * p->r;
            float n01 = a * (p01 - k1 * p00) + k0 * k1 * p->r;
            float n11 = k1 * k1 * p00 - 2.0f * k1 * p01 + p11 + k1 * k1 * p->r;
            p00 = n00;
            p01 = n01;
            p11 = n11;
        } else {
            kf->theta = z;
            p00 = p->r;
            p01 = 0.0f;
            kf->initialized = 1;
        }
    }
    kf->p00 = p00;
    kf->p01 = p01;
    kf->p11 = p11;
}
