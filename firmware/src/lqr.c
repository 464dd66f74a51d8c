#include "lqr.h"

#include <math.h>

#include "gains.h"

#if POISE_LQR_N_STATES != 3 || POISE_LQR_K_ROWS != 1
#error "the firmware expects a single-input LQR gain on [theta, theta_dot, wheel_speed]"
#endif

lqr_gains_t lqr_gains;

void lqr_reset_gains(void)
{
    for (uint8_t i = 0; i < 3; i++)
        lqr_gains.k[i] = POISE_LQR_K[0][i];
    lqr_gains.u_max = POISE_LQR_U_MAX;
}

uint8_t lqr_set_gains(const lqr_gains_t *g)
{
    for (uint8_t i = 0; i < 3; i++)
        if (!isfinite(g->k[i]))
            return 0;
    if (!(g->u_max > 0.0f && g->u_max <= POISE_LQR_U_MAX))
        return 0;
    lqr_gains = *g;
    return 1;
}

float lqr_control(const float x[3], uint8_t *saturated)
{
    float u = 0.0f;
    for (uint8_t i = 0; i < 3; i++)
        u -= lqr_gains.k[i] * x[i];
    *saturated = 0;
    if (isnan(u)) {
        *saturated = 1;
        return 0.0f;
    }
    if (u > lqr_gains.u_max) {
        u = lqr_gains.u_max;
        *saturated = 1;
    } else if (u < -lqr_gains.u_max) {
        u = -lqr_gains.u_max;
        *saturated = 1;
    }
    return u;
}
