/*
 * poise firmware for the reaction-wheel pendulum (thesis ch. 5) on an ATmega328P at 16 MHz.
 *
 * Each SENSOR frame from the host (gyro rate, two accelerometers' x/z, wheel speed) runs one
 * cycle: dual-accelerometer tilt (5.5) -> Kalman [theta, bias] (5.6-5.9) or complementary
 * filter (3.39) -> LQR u = -K x, saturated -> motor (only when armed) -> STATE frame back,
 * with the Timer1 cycle count of each of the three steps. See PROTOCOL.md.
 */
#include <avr/interrupt.h>
#include <avr/wdt.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "complementary.h"
#include "config.h"
#include "cycles.h"
#include "dual_accel.h"
#include "kalman.h"
#include "lqr.h"
#include "motor.h"
#include "protocol.h"
#include "uart.h"

#define MODE_KALMAN 0
#define MODE_COMPLEMENTARY 1
#define MODE_KALMAN_SS 2 /* the Kalman filter with its steady-state gain */

#define FLAG_INITIALIZED 0x01
#define FLAG_FELL 0x02
#define FLAG_SATURATED 0x04
#define FLAG_ACC_INVALID 0x08
#define FLAG_TIMEOUT 0x10

typedef struct {
    float dt, q_theta, q_bias, r, comp_gain, mu, fall_limit;
} params_t;

static params_t prm;
static kalman_params_t kfp;
static float inv_one_minus_mu, one_minus_c;

static kalman_t kf;
static complementary_t cf;
static uint8_t mode;
static float kss[2] = {POISE_DEFAULT_KSS_THETA, POISE_DEFAULT_KSS_BIAS};
/* Written by the watchdog interrupt too (it disarms): volatile. */
static volatile uint8_t armed, flags;
static volatile float u_out;
static uint16_t seq;
static float theta, bias, rate, theta_acc;
static uint16_t cyc_angle, cyc_filter, cyc_control;
static proto_parser_t parser;

static void put_f32(uint8_t *b, float v) { memcpy(b, &v, 4); }
static float get_f32(const uint8_t *b)
{
    float v;
    memcpy(&v, b, 4);
    return v;
}

static void derive_params(void)
{
    kfp.q_theta = prm.q_theta;
    kfp.q_bias = prm.q_bias;
    kfp.r = prm.r;
    inv_one_minus_mu = 1.0f / (1.0f - prm.mu);
    one_minus_c = 1.0f - prm.comp_gain;
}

static void reset_estimator(void)
{
    kalman_reset(&kf, POISE_KF_P0_THETA, POISE_KF_P0_BIAS);
    complementary_reset(&cf);
    theta = bias = rate = theta_acc = 0.0f;
    flags &= (uint8_t)~(FLAG_INITIALIZED | FLAG_ACC_INVALID | FLAG_SATURATED);
}

static void disarm(void)
{
    armed = 0;
    u_out = 0.0f;
    motor_set(0.0f, POISE_LQR_U_MAX);
}

/*
 * Link watchdog: the AVR watchdog in interrupt mode (no reset), restarted by every SENSOR
 * frame and by ARM. If no SENSOR frame arrives for POISE_WATCHDOG_MS while armed (the host
 * died, the cable came out), the interrupt disarms: the motor stops and the next STATE frame
 * reports FLAG_TIMEOUT.
 */
static void watchdog_start(void)
{
    uint8_t sreg = SREG;
    cli();
    wdt_reset();
    MCUSR &= (uint8_t)~_BV(WDRF);
    WDTCSR = _BV(WDCE) | _BV(WDE);  /* timed sequence: change enable */
    WDTCSR = _BV(WDIE) | POISE_WATCHDOG_PRESCALER; /* interrupt mode only */
    SREG = sreg;
}

ISR(WDT_vect)
{
    /* stay in interrupt mode: the hardware clears WDIE when it also resets (WDE set), and
     * simavr before 1.8 clears it after every interrupt, so re-enable it for the next silence
     * (WDIE needs no timed sequence) */
    WDTCSR |= _BV(WDIE);
    if (armed) {
        disarm();
        flags |= FLAG_TIMEOUT;
    }
}

/* Tag of the frame being answered: every reply echoes it (0 for a frame that failed to parse). */
static uint8_t reply_tag;

static void send_error(uint8_t code, uint8_t detail)
{
    uint8_t b[2] = {code, detail};
    proto_send(MSG_ERROR, reply_tag, b, 2);
}

static void send_state(void)
{
    uint8_t b[STATE_LEN];
    memcpy(b, &seq, 2);
    put_f32(b + 2, theta);
    put_f32(b + 6, bias);
    put_f32(b + 10, rate);
    put_f32(b + 14, theta_acc);
    put_f32(b + 18, u_out);
    b[22] = armed;
    b[23] = mode;
    b[24] = flags;
    memcpy(b + 25, &cyc_angle, 2);
    memcpy(b + 27, &cyc_filter, 2);
    memcpy(b + 29, &cyc_control, 2);
    proto_send(MSG_STATE, reply_tag, b, STATE_LEN);
}

static void send_gains(void)
{
    uint8_t b[GAINS_LEN];
    for (uint8_t i = 0; i < 3; i++)
        put_f32(b + 4 * i, lqr_gains.k[i]);
    put_f32(b + 12, lqr_gains.u_max);
    proto_send(MSG_GAINS, reply_tag, b, GAINS_LEN);
}

static void send_kf_gain(void)
{
    uint8_t b[KF_GAIN_LEN];
    put_f32(b, kss[0]);
    put_f32(b + 4, kss[1]);
    proto_send(MSG_KF_GAIN, reply_tag, b, KF_GAIN_LEN);
}

static void send_params(void)
{
    uint8_t b[PARAMS_LEN];
    const float *v = &prm.dt;
    for (uint8_t i = 0; i < 7; i++)
        put_f32(b + 4 * i, v[i]);
    proto_send(MSG_PARAMS, reply_tag, b, PARAMS_LEN);
}

/* The three measured steps; noinline so each is one call between the two timer reads. */
static uint8_t acc_valid;
static float in_w, in_a1x, in_a1z, in_a2x, in_a2z, in_wheel;
static float x_est[3];
static uint8_t u_sat;
static float u_cmd;

__attribute__((noinline)) static void step_angle(void)
{
    acc_valid = dual_accel_tilt(in_a1x, in_a1z, in_a2x, in_a2z, prm.mu, inv_one_minus_mu,
                                &theta_acc);
}

__attribute__((noinline)) static void step_filter(void)
{
    if (mode == MODE_KALMAN || mode == MODE_KALMAN_SS) {
        if (mode == MODE_KALMAN)
            kalman_step(&kf, &kfp, in_w, theta_acc, acc_valid, prm.dt);
        else
            kalman_ss_step(&kf, kss, in_w, theta_acc, acc_valid, prm.dt);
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

__attribute__((noinline)) static void step_control(void)
{
    x_est[0] = theta;
    x_est[1] = rate;
    x_est[2] = in_wheel;
    u_cmd = lqr_control(x_est, &u_sat);
}

static uint8_t initialized(void)
{
    return mode == MODE_COMPLEMENTARY ? cf.initialized : kf.initialized;
}

static void handle_sensor(const uint8_t *b)
{
    static const float limit[6] = {POISE_GYRO_MAX, POISE_ACC_MAX, POISE_ACC_MAX,
                                   POISE_ACC_MAX, POISE_ACC_MAX, POISE_WHEEL_MAX};
    float v[6];
    for (uint8_t i = 0; i < 6; i++) {
        v[i] = get_f32(b + 4 * i);
        if (!(fabsf(v[i]) <= limit[i])) { /* NaN fails too */
            disarm(); /* no trustworthy input: stop the motor, leave the estimator alone */
            send_error(ERR_BAD_VALUE, MSG_SENSOR);
            return;
        }
    }
    in_w = v[0];
    in_a1x = v[1];
    in_a1z = v[2];
    in_a2x = v[3];
    in_a2z = v[4];
    in_wheel = v[5];
    wdt_reset(); /* the host is alive */
    seq++;
    CYCLES_MEASURE(cyc_angle, step_angle());
    CYCLES_MEASURE(cyc_filter, step_filter());
    CYCLES_MEASURE(cyc_control, step_control());
    flags = (uint8_t)((flags & (FLAG_FELL | FLAG_TIMEOUT)) | (initialized() ? FLAG_INITIALIZED : 0) |
                      (acc_valid ? 0 : FLAG_ACC_INVALID) | (u_sat ? FLAG_SATURATED : 0));
    if (armed && !(fabsf(theta) <= prm.fall_limit)) {
        disarm();
        flags |= FLAG_FELL;
    }
    u_out = armed ? u_cmd : 0.0f;
    motor_set(u_out, POISE_LQR_U_MAX);
    send_state();
}

static uint8_t params_valid(const params_t *p)
{
    const float *v = &p->dt;
    for (uint8_t i = 0; i < 7; i++)
        if (!isfinite(v[i]))
            return 0;
    return p->dt >= POISE_DT_MIN && p->dt <= POISE_DT_MAX && p->q_theta >= 0.0f &&
           p->q_theta <= POISE_Q_MAX && p->q_bias >= 0.0f && p->q_bias <= POISE_Q_MAX &&
           p->r > 0.0f && p->r <= POISE_R_MAX && p->comp_gain >= 0.0f && p->comp_gain < 1.0f &&
           p->mu >= POISE_MU_MIN && p->mu <= POISE_MU_MAX &&
           fabsf(1.0f - p->mu) >= POISE_MU_GAP && p->fall_limit > 0.0f &&
           p->fall_limit <= POISE_FALL_LIMIT_MAX;
}

static void handle_frame(uint8_t type, uint8_t len, const uint8_t *b)
{
    static const uint8_t expected_len[] = {
        [MSG_SENSOR] = SENSOR_LEN, [MSG_ARM] = 0,        [MSG_DISARM] = 0,
        [MSG_SET_MODE] = 1,        [MSG_SET_PARAMS] = PARAMS_LEN, [MSG_GET_STATE] = 0,
        [MSG_RESET] = 0,           [MSG_GET_PARAMS] = 0,        [MSG_SET_GAINS] = GAINS_LEN,
        [MSG_GET_GAINS] = 0,       [MSG_SET_KF_GAIN] = KF_GAIN_LEN, [MSG_GET_KF_GAIN] = 0,
    };
    if (type < MSG_SENSOR || type > MSG_GET_KF_GAIN) {
        send_error(ERR_UNKNOWN_TYPE, type);
        return;
    }
    if (len != expected_len[type]) {
        send_error(ERR_BAD_LENGTH, type);
        return;
    }
    switch (type) {
    case MSG_SENSOR:
        handle_sensor(b);
        return;
    case MSG_ARM:
        if (!initialized() || !(fabsf(theta) <= prm.fall_limit)) {
            send_error(ERR_ARM_REFUSED, type);
            return;
        }
        wdt_reset();
        armed = 1;
        flags &= (uint8_t)~(FLAG_FELL | FLAG_TIMEOUT);
        break;
    case MSG_DISARM:
        disarm();
        break;
    case MSG_SET_MODE:
        if (armed) {
            send_error(ERR_ARMED, type);
            return;
        }
        if (b[0] > MODE_KALMAN_SS) {
            send_error(ERR_BAD_VALUE, type);
            return;
        }
        mode = b[0];
        reset_estimator();
        break;
    case MSG_SET_PARAMS: {
        if (armed) {
            send_error(ERR_ARMED, type);
            return;
        }
        params_t p;
        float *v = &p.dt;
        for (uint8_t i = 0; i < 7; i++)
            v[i] = get_f32(b + 4 * i);
        if (!params_valid(&p)) {
            send_error(ERR_BAD_VALUE, type);
            return;
        }
        prm = p;
        derive_params();
        reset_estimator();
        send_params();
        return;
    }
    case MSG_GET_PARAMS:
        send_params();
        return;
    case MSG_SET_GAINS: {
        if (armed) {
            send_error(ERR_ARMED, type);
            return;
        }
        lqr_gains_t g;
        for (uint8_t i = 0; i < 3; i++)
            g.k[i] = get_f32(b + 4 * i);
        g.u_max = get_f32(b + 12);
        if (!lqr_set_gains(&g)) {
            send_error(ERR_BAD_VALUE, type);
            return;
        }
        send_gains();
        return;
    }
    case MSG_GET_GAINS:
        send_gains();
        return;
    case MSG_SET_KF_GAIN: {
        if (armed) {
            send_error(ERR_ARMED, type);
            return;
        }
        float k0 = get_f32(b), k1 = get_f32(b + 4);
        /* a gain the filter can converge with: 0 < k_theta < 1, |k_bias| bounded */
        if (!(k0 > 0.0f && k0 < 1.0f && fabsf(k1) <= POISE_KSS_BIAS_MAX)) {
            send_error(ERR_BAD_VALUE, type);
            return;
        }
        kss[0] = k0;
        kss[1] = k1;
        reset_estimator();
        send_kf_gain();
        return;
    }
    case MSG_GET_KF_GAIN:
        send_kf_gain();
        return;
    case MSG_RESET:
        disarm();
        reset_estimator();
        flags = 0;
        seq = 0;
        break;
    case MSG_GET_STATE:
    default:
        break;
    }
    send_state();
}

int main(void)
{
    prm.dt = POISE_DEFAULT_DT;
    prm.q_theta = POISE_DEFAULT_Q_THETA;
    prm.q_bias = POISE_DEFAULT_Q_BIAS;
    prm.r = POISE_DEFAULT_R;
    prm.comp_gain = POISE_DEFAULT_COMP_GAIN;
    prm.mu = POISE_DEFAULT_MU;
    prm.fall_limit = POISE_DEFAULT_FALL_LIMIT;
    derive_params();
    lqr_reset_gains();
    mode = MODE_KALMAN;
    motor_init();
    disarm(); /* safe default: motor off until ARM */
    reset_estimator();
    cycles_init();
    watchdog_start();
    uart_init();
    proto_reset(&parser);
    sei();
    for (;;) {
        uart_wait_rx();
        while (uart_rx_ready()) {
            proto_status_t st = proto_feed(&parser, uart_getc());
            reply_tag = st == PROTO_FRAME ? parser.tag : 0;
            if (st == PROTO_FRAME)
                handle_frame(parser.type, parser.len, parser.payload);
            else if (st == PROTO_ERR_CRC)
                send_error(ERR_BAD_CRC, parser.type);
            else if (st == PROTO_ERR_LENGTH)
                send_error(ERR_BAD_LENGTH, parser.type);
        }
    }
}
