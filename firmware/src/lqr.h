/*
 * LQR state feedback u = -K x, saturated at +/-u_max. The gains start as generated/gains.h
 * (written by `poise design lqr --plant thesis --header`) and can be replaced at run time
 * (SET_GAINS, PROTOCOL.md); u_max never above the header's POISE_LQR_U_MAX (the supply).
 */
#ifndef POISE_LQR_H
#define POISE_LQR_H

#include <stdint.h>

typedef struct {
    float k[3];  /* on [theta, theta_dot, wheel speed]: V/rad, V s/rad, V s/rad */
    float u_max; /* saturation of u in V, 0 < u_max <= POISE_LQR_U_MAX */
} lqr_gains_t;

/* The gains in use. */
extern lqr_gains_t lqr_gains;

/* Back to the header's gains. */
void lqr_reset_gains(void);

/* Replace the gains; returns 0 (and changes nothing) for a non-finite gain or a bad u_max. */
uint8_t lqr_set_gains(const lqr_gains_t *g);

/*
 * x: [theta (rad), theta_dot (rad/s), wheel speed (rad/s)]. Returns u (V) in
 * [-u_max, u_max]; *saturated = 1 when clipped.
 */
float lqr_control(const float x[3], uint8_t *saturated);

#endif
