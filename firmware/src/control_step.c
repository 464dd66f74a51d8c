/*
 * The estimator/controller cycle shared by the host-sensor and standalone modes (control_step.h).
 */
#include <math.h>
#include <stdint.h>

#include "arming.h"
#include "config.h"
#include "control_step.h"
#include "dual_accel.h"
#include "lqr.h"
#include "motor.h"

params_t prm;
static kalman_params_t kfp;
static float inv_one_minus_mu, one_minus_c;
float enc_scale;

kalman_t kf;
complementary_t cf;
uint8_t mode;
float kss[2] = {POISE_DEFAULT_KSS_THETA, POISE_DEFAULT_KSS_BIAS};

float in_w, in_a1x, in_a1z, in_a2x, in_a2z, in_wheel;
float theta, bias, rate, theta_acc;
uint8_t acc_valid;
uint16_t seq;
uint16_t cyc_angle, cyc_filter, cyc_control;

static float x_est[3];
static uint8_t u_sat;
static float u_cmd;

void derive_params(void)
{
    kfp.q_theta = prm.q_theta;
    kfp.q_bias = prm.q_bias;
    kfp.r = prm.r;
    inv_one_minus_mu = 1.0f / (1.0f - prm.mu);
    one_minus_c = 1.0f - prm.comp_gain;
    enc_scale = 6.2831853f / ((float)POISE_ENCODER_CPR * prm.dt);
}

void reset_estimator(void)
{
    kalman_reset(&kf, POISE_KF_P0_THETA, POISE_KF_P0_BIAS);
    kf.k_theta = kss[0]; /* the steady-state gain beside the state: one pointer for the step */
    kf.k_bias = kss[1];
    complementary_reset(&cf);
    theta = bias = rate = theta_acc = 0.0f;
    flags &= (uint8_t)~(FLAG_INITIALIZED | FLAG_ACC_INVALID | FLAG_SATURATED);
}

__attribute__((noinline)) void step_angle(void)
{
    acc_valid = dual_accel_tilt(in_a1x, in_a1z, in_a2x, in_a2z, prm.mu, inv_one_minus_mu,
                                &theta_acc);
}

__attribute__((noinline)) void step_filter(void)
{
    if (mode == MODE_KALMAN || mode == MODE_KALMAN_SS) {
        if (mode == MODE_KALMAN)
            kalman_step(&kf, &kfp, in_w, theta_acc, acc_valid, prm.dt);
        else
            kalman_ss_step(&kf, in_w, theta_acc, acc_valid, prm.dt);
        theta = kf.theta;
        bias = kf.bias;
        rate = in_w - kf.bias;
    } else {
        complementary_step(&cf, one_minus_c, in_w, theta_acc, acc_valid, prm.dt);
        theta = cf.theta;
        bias = 0.0f;
        rate = in_w;
    }
}

__attribute__((noinline)) void step_control(void)
{
    x_est[0] = theta;
    x_est[1] = rate;
    x_est[2] = in_wheel;
    u_cmd = lqr_control(x_est, &u_sat);
}

void finish_cycle(void)
{
    flags = (uint8_t)((flags & (FLAG_FELL | FLAG_TIMEOUT | FLAG_SENSOR_FAULT | FLAG_STANDALONE)) |
                      (estimator_initialized() ? FLAG_INITIALIZED : 0) |
                      (acc_valid ? 0 : FLAG_ACC_INVALID) | (u_sat ? FLAG_SATURATED : 0));
    if (armed && !(fabsf(theta) <= prm.fall_limit)) {
        disarm();
        flags |= FLAG_FELL;
    }
    u_out = armed ? u_cmd : 0.0f;
    motor_set(u_out);
}
