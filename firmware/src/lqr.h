/*
 * LQR state feedback u = -K x, saturated at +/-u_max (gains from generated/gains.h, written by
 * `poise design lqr --plant thesis --header`).
 */
#ifndef POISE_LQR_H
#define POISE_LQR_H

#include <stdint.h>

/*
 * x: [theta (rad), theta_dot (rad/s), wheel speed (rad/s)]. Returns u (V) in [-u_max, u_max];
 * *saturated = 1 when clipped.
 */
float lqr_control(const float x[3], float u_max, uint8_t *saturated);

#endif
