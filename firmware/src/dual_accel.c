#include "dual_accel.h"

#include <math.h>

uint8_t dual_accel_tilt(float a1x, float a1z, float a2x, float a2z, float mu,
                        float inv_one_minus_mu, float *tilt)
{
    float gx = (a1x - mu * a2x) * inv_one_minus_mu;
    float gz = (a1z - mu * a2z) * inv_one_minus_mu;
    if (gx == 0.0f && gz == 0.0f)
        return 0;
    /* atan2(gx, -gz) - pi, wrapped into (-pi, pi]: atan2(-gx, gz). */
    *tilt = atan2f(-gx, gz);
    return 1;
}

uint8_t dual_accel_tilt_of(float gx, float gz, float *tilt)
{
    if (gx == 0.0f && gz == 0.0f)
        return 0;
    *tilt = atan2f(-gx, gz);
    return 1;
}
