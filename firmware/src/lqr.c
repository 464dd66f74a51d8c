#include "lqr.h"

#include <math.h>

#include "gains.h"

#if POISE_LQR_N_STATES != 3 || POISE_LQR_K_ROWS != 1
#error "the firmware expects a single-input LQR gain on [theta, theta_dot, wheel_speed]"
#endif

float lqr_control(const float x[3], float u_max, uint8_t *saturated)
{
    float u = 0.0f;
    for (uint8_t i = 0; i < POISE_LQR_N_STATES; i++)
        u -= POISE_LQR_K[0][i] * x[i];
    *saturated = 0;
    if (isnan(u)) {
        *saturated = 1;
        return 0.0f;
    }
    if (u > u_max) {
        u = u_max;
        *saturated = 1;
    } else if (u < -u_max) {
        u = -u_max;
        *saturated = 1;
    }
    return u;
}
