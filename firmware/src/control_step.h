/*
 * The estimator/controller cycle both modes run (thesis ch. 5): dual-accelerometer tilt (5.5)
 * -> Kalman [theta, bias] (5.6-5.9), its steady-state form, or the complementary filter (3.39)
 * -> LQR u = -K x, saturated -> the fall cut-out and the motor (only when armed). The host-sensor
 * step (host_sensor.c) fills the inputs from a SENSOR frame, the standalone loop (standalone.c)
 * from its own sensors; each step is timed with Timer1 around its call (CYCLES_MEASURE).
 * Also the parameters (PARAMS layout, PROTOCOL.md) and what they derive.
 */
#ifndef POISE_CONTROL_STEP_H
#define POISE_CONTROL_STEP_H

#include <stdint.h>

#include "complementary.h"
#include "kalman.h"

#define MODE_KALMAN 0
#define MODE_COMPLEMENTARY 1
#define MODE_KALMAN_SS 2 /* the Kalman filter with its steady-state gain */

typedef struct {
    float dt, q_theta, q_bias, r, comp_gain, mu, fall_limit;
} params_t;

extern params_t prm;
extern float enc_scale; /* rad/s per encoder count per period (standalone) */
extern kalman_t kf;
extern complementary_t cf;
extern uint8_t mode;
extern float kss[2]; /* the steady-state Kalman gain [k_theta, k_bias] (mode 2) */

/* The cycle's inputs: gyro rate, the two accelerometers' x/z, the wheel speed (SI). */
extern float in_w, in_a1x, in_a1z, in_a2x, in_a2z, in_wheel;
/* Its outputs: estimate, the accelerometer tilt (5.5) and whether it held, the cycle counts. */
extern float theta, bias, rate, theta_acc;
extern uint8_t acc_valid;
extern uint16_t seq;
extern uint16_t cyc_angle, cyc_filter, cyc_control;

/* The estimator's constants from prm (after every change of prm). */
void derive_params(void);
/* The estimator back to its start (the steady-state gain kss copied beside its state). */
void reset_estimator(void);

/* The three measured steps; noinline so each is one call between the two timer reads. */
void step_angle(void);   /* theta_acc, acc_valid from the in_a* inputs (5.5) */
void step_filter(void);  /* theta, bias, rate from in_w and theta_acc */
void step_control(void); /* the LQR command from theta, rate and in_wheel */
/* After the three steps: flags, the fall cut-out, the motor. */
void finish_cycle(void);

/* The selected estimator has had its first accelerometer angle. */
static inline uint8_t estimator_initialized(void)
{
    return mode == MODE_COMPLEMENTARY ? cf.initialized : kf.initialized;
}

#endif
