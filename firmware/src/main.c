/*
 * poise firmware for the reaction-wheel pendulum (thesis ch. 5) on an ATmega328P at 16 MHz.
 *
 * Each SENSOR frame from the host (gyro rate, two accelerometers' x/z, wheel speed) runs one
 * cycle: dual-accelerometer tilt (5.5) -> Kalman [theta, bias] (5.6-5.9) or complementary
 * filter (3.39) -> LQR u = -K x, saturated -> motor (only when armed) -> STATE frame back,
 * with the Timer1 cycle count of each of the three steps (host-sensor mode). In standalone
 * mode (SET_SOURCE) the same cycle runs on a timer tick (looptimer.c) from the firmware's own
 * sensors: both IMUs over TWI (mpu6050.c), the wheel encoder (encoder.c); the host watches
 * TELEMETRY frames and configures. See PROTOCOL.md.
 */
#include <avr/interrupt.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "calib_store.h"
#include "complementary.h"
#include "config.h"
#include "cycles.h"
#include "dual_accel.h"
#include "encoder.h"
#include "kalman.h"
#include "looptimer.h"
#include "lqr.h"
#include "motor.h"
#include "mpu6050.h"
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
#define FLAG_SENSOR_FAULT 0x20 /* standalone: an IMU read failed (kept until ARM) */
#define FLAG_STANDALONE 0x40   /* standalone mode: own sensors, timer-driven loop */

#define SOURCE_HOST 0
#define SOURCE_STANDALONE 1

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

/* standalone mode */
static uint8_t source = SOURCE_HOST;
static uint8_t telemetry_div = POISE_TELEMETRY_DIV, telemetry_k;
static uint8_t sensor_ok, last_error;
static uint16_t ticks, overruns_seen;
static int32_t enc_prev;
static float enc_scale; /* rad/s per count per period */
static float wheel_speed;
static uint16_t cyc_imu, cyc_bus, cyc_loop, cyc_loop_max;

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
    enc_scale = 6.2831853f / ((float)POISE_ENCODER_CPR * prm.dt);
}

static uint32_t period_cycles(void) { return (uint32_t)((float)F_CPU * prm.dt + 0.5f); }

static void reset_estimator(void)
{
    kalman_reset(&kf, POISE_KF_P0_THETA, POISE_KF_P0_BIAS);
    kf.k_theta = kss[0]; /* the steady-state gain beside the state: one pointer for the step */
    kf.k_bias = kss[1];
    complementary_reset(&cf);
    theta = bias = rate = theta_acc = 0.0f;
    flags &= (uint8_t)~(FLAG_INITIALIZED | FLAG_ACC_INVALID | FLAG_SATURATED);
}

static void disarm(void)
{
    armed = 0;
    u_out = 0.0f;
    motor_set(0.0f);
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

static void send_calib(uint8_t triad)
{
    uint8_t b[CALIB_LEN];
    b[0] = triad;
    b[1] = cal_from_eeprom;
    memcpy(b + 2, &cal_triads[triad], 48);
    proto_send(MSG_CALIB, reply_tag, b, CALIB_LEN);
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

/* After the three steps: flags, the fall cut-out, the motor. */
static void finish_cycle(void)
{
    flags = (uint8_t)((flags & (FLAG_FELL | FLAG_TIMEOUT | FLAG_SENSOR_FAULT | FLAG_STANDALONE)) |
                      (initialized() ? FLAG_INITIALIZED : 0) | (acc_valid ? 0 : FLAG_ACC_INVALID) |
                      (u_sat ? FLAG_SATURATED : 0));
    if (armed && !(fabsf(theta) <= prm.fall_limit)) {
        disarm();
        flags |= FLAG_FELL;
    }
    u_out = armed ? u_cmd : 0.0f;
    motor_set(u_out);
}

static void handle_sensor(const uint8_t *b)
{
    if (source != SOURCE_HOST) {
        send_error(ERR_WRONG_SOURCE, MSG_SENSOR); /* the firmware reads its own sensors */
        return;
    }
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
    finish_cycle();
    send_state();
}


/* ---- standalone mode: own sensors on a timer-driven loop ---- */

static void put_u16(uint8_t *b, uint16_t v) { memcpy(b, &v, 2); }

static void send_telemetry(void)
{
    uint8_t b[TELEMETRY_LEN];
    int32_t count = enc_prev; /* the count this step used */
    put_u16(b, ticks);
    put_f32(b + 2, theta);
    put_f32(b + 6, bias);
    put_f32(b + 10, rate);
    put_f32(b + 14, theta_acc);
    put_f32(b + 18, u_out);
    put_f32(b + 22, wheel_speed);
    memcpy(b + 26, &count, 4);
    b[30] = armed;
    b[31] = mode;
    b[32] = flags;
    b[33] = last_error;
    put_u16(b + 34, loop_overruns);
    put_u16(b + 36, cyc_bus);
    put_u16(b + 38, cyc_filter);
    put_u16(b + 40, cyc_control);
    put_u16(b + 42, cyc_loop);
    put_u16(b + 44, cyc_loop_max);
    put_u16(b + 46, encoder_errors());
    put_u16(b + 48, cyc_angle);
    proto_send(MSG_TELEMETRY, 0, b, TELEMETRY_LEN);
}

/* An unsolicited ERROR (tag 0): a fault found by the loop, not an answer to a frame. */
static void report_fault(uint8_t code, uint8_t detail)
{
    uint8_t tag = reply_tag;
    reply_tag = 0;
    send_error(code, detail);
    reply_tag = tag;
}

/*
 * An IMU transfer failed: disarm at once, tell the host (once per fault: the loop retries
 * every period and reports again only when the fault changes), free the bus if SDA is held
 * (I2C_STUCK, whether the 9 clocks freed it or not); an IMU that has not answered for
 * POISE_IMU_DEAD_PERIODS periods is reported IMU_MISSING.
 */
static uint8_t fail_run; /* periods in a row whose IMU read failed */

static void sensor_fault(uint8_t e, uint8_t addr)
{
    disarm();
    if (e != MPU_ERR_WHO_AM_I && !twi_sda_high()) {
        (void)twi_recover(); /* SDA held low: clock it free (the next period tries again) */
        e = MPU_ERR_STUCK;
    }
    uint8_t code = (uint8_t)(ERR_BAD_VALUE + e); /* NACK 7, TIMEOUT 8, BUS 9, STUCK 10, WHO 11 */
    if (fail_run < 255)
        fail_run++;
    if (fail_run >= POISE_IMU_DEAD_PERIODS && code == ERR_I2C_NACK)
        code = ERR_IMU_MISSING; /* no answer for that long: the IMU is gone */
    flags |= FLAG_SENSOR_FAULT;
    if (sensor_ok || code != last_error)
        report_fault(code, addr);
    sensor_ok = 0;
    last_error = code;
}

static mpu_raw_t raw1, raw2;
static uint8_t read_status, read_addr;
static uint8_t buf1[MPU_BURST_LEN], buf2[MPU_BURST_LEN];
static volatile uint8_t prefetched; /* the background reads of this period were started */

/* Timer1 compare B, POISE_IMU_LEAD_CYCLES before the tick: both burst reads in the background. */
static void prefetch_imus(void)
{
    static const twi_job_t jobs[2] = {
        {MPU_ADDR_1, MPU_REG_ACCEL_XOUT_H, MPU_BURST_LEN, buf1},
        {MPU_ADDR_2, MPU_REG_ACCEL_XOUT_H, MPU_BURST_LEN, buf2},
    };
    if (twi_bg_busy())
        return;
    twi_bg_start(jobs, 2);
    prefetched = 1;
}

/* Wait for the background reads (start them now if the timer did not: the first period). */
__attribute__((noinline)) static void step_read_imus(void)
{
    if (!prefetched)
        prefetch_imus();
    prefetched = 0;
    uint16_t duration;
    read_status = (uint8_t)twi_bg_wait(&read_addr, &duration);
    cyc_bus = duration;
    if (read_status == MPU_OK) {
        mpu_decode(buf1, &raw1);
        mpu_decode(buf2, &raw2);
    }
}

__attribute__((noinline)) static void step_convert_angle(void)
{
    float gx, gz;
    mpu_gravity(&raw1, &raw2, &gx, &gz, &in_w);
    acc_valid = dual_accel_tilt_of(gx, gz, &theta_acc);
}

/* One period of the standalone loop: read, estimate, control, drive; telemetry. */
static void standalone_step(void)
{
    wdt_reset(); /* the loop is alive (the watchdog guards the loop here, not the link) */
    uint8_t c0 = TCNT0;
    uint16_t t0 = TCNT1;
    int32_t count = encoder_count();
    in_wheel = (float)(count - enc_prev) * enc_scale;
    enc_prev = count;
    wheel_speed = in_wheel;
    CYCLES_MEASURE(cyc_imu, step_read_imus());
    if (read_status != MPU_OK) {
        sensor_fault(read_status, read_addr);
    } else {
        sensor_ok = 1;
        fail_run = 0;
        seq++;
        ticks++;
        CYCLES_MEASURE(cyc_angle, step_convert_angle());
        CYCLES_MEASURE(cyc_filter, step_filter());
        CYCLES_MEASURE(cyc_control, step_control());
        finish_cycle();
    }
    uint16_t n = loop_overruns;
    if (n != overruns_seen) { /* a period ended while a step still ran: timing broken */
        overruns_seen = n;
        if (armed) {
            disarm();
            report_fault(ERR_LOOP_OVERRUN, 0);
        }
        last_error = ERR_LOOP_OVERRUN;
    }
    uint16_t t1 = TCNT1;
    uint8_t c1 = TCNT0;
    cyc_loop = cycles_finish(t0, c0, t1, c1);
    if (cyc_loop > cyc_loop_max)
        cyc_loop_max = cyc_loop;
    if (telemetry_div && ++telemetry_k >= telemetry_div) {
        telemetry_k = 0;
        send_telemetry();
    }
}

static void leave_standalone(void)
{
    disarm();
    loop_timer_stop();
    (void)twi_bg_wait(&read_addr, &cyc_bus);
    encoder_stop();
    source = SOURCE_HOST;
    flags &= (uint8_t)~(FLAG_STANDALONE | FLAG_SENSOR_FAULT);
    uart_set_buffered(0);
}

/* Start the IMUs, the encoder and the loop; 0 (and an ERROR sent) if an IMU fails. */
static uint8_t enter_standalone(void)
{
    static const uint8_t addr[2] = {MPU_ADDR_1, MPU_ADDR_2};
    twi_init();
    if (!twi_sda_high() && twi_recover() != TWI_OK) {
        last_error = ERR_I2C_STUCK;
        send_error(ERR_I2C_STUCK, addr[0]);
        return 0;
    }
    for (uint8_t i = 0; i < 2; i++) {
        uint8_t who;
        mpu_status_t e = mpu_init(addr[i], &who);
        if (e != MPU_OK) {
            last_error = (uint8_t)(ERR_BAD_VALUE + e);
            send_error(last_error, addr[i]);
            return 0;
        }
    }
    mpu_calib_init(prm.mu);
    disarm();
    reset_estimator();
    source = SOURCE_STANDALONE;
    flags = (uint8_t)((flags & ~FLAG_SENSOR_FAULT) | FLAG_STANDALONE);
    sensor_ok = 1;
    last_error = 0;
    ticks = 0;
    cyc_loop_max = 0;
    telemetry_k = 0;
    encoder_init();
    enc_prev = encoder_count();
    wheel_speed = 0.0f;
    uart_set_buffered(1);
    loop_timer_start(period_cycles(), POISE_IMU_LEAD_CYCLES, prefetch_imus);
    overruns_seen = 0;
    prefetched = 0;
    return 1;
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
           p->fall_limit <= POISE_FALL_LIMIT_MAX &&
           (source == SOURCE_HOST || p->dt >= POISE_STANDALONE_DT_MIN);
}

static void handle_frame(uint8_t type, uint8_t len, const uint8_t *b)
{
    static const uint8_t expected_len[] = {
        [MSG_SENSOR] = SENSOR_LEN, [MSG_ARM] = 0,        [MSG_DISARM] = 0,
        [MSG_SET_MODE] = 1,        [MSG_SET_PARAMS] = PARAMS_LEN, [MSG_GET_STATE] = 0,
        [MSG_RESET] = 0,           [MSG_GET_PARAMS] = 0,        [MSG_SET_GAINS] = GAINS_LEN,
        [MSG_GET_GAINS] = 0,       [MSG_SET_KF_GAIN] = KF_GAIN_LEN, [MSG_GET_KF_GAIN] = 0,
        [MSG_SET_SOURCE] = SOURCE_LEN, [MSG_SET_CALIB] = SET_CALIB_LEN, [MSG_GET_CALIB] = 1,
        [MSG_CLEAR_CALIB] = 0,
    };
    if (type < MSG_SENSOR || type > MSG_CLEAR_CALIB) {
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
        if (!initialized() || !(fabsf(theta) <= prm.fall_limit) ||
            (source == SOURCE_STANDALONE && !sensor_ok)) {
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
        if (source == SOURCE_STANDALONE) {
            mpu_calib_init(prm.mu);
            (void)twi_bg_wait(&read_addr, &cyc_bus); /* no background read left running */
            prefetched = 0;
            loop_timer_start(period_cycles(), POISE_IMU_LEAD_CYCLES, prefetch_imus);
            overruns_seen = 0;
            cyc_loop_max = 0;
        }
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
    case MSG_SET_CALIB: {
        if (armed) {
            send_error(ERR_ARMED, type);
            return;
        }
        if (source != SOURCE_HOST) { /* the EEPROM write would stall the loop */
            send_error(ERR_WRONG_SOURCE, type);
            return;
        }
        cal_triad_t t;
        float *v = t.bias; /* bias[3] then matrix[9]: 12 floats in a row */
        uint8_t ok = b[0] < CAL_TRIADS;
        const float bmax = b[0] == CAL_GYR ? POISE_GYRO_MAX : POISE_ACC_MAX;
        for (uint8_t i = 0; i < 12; i++) {
            v[i] = get_f32(b + 1 + 4 * i);
            if (!(fabsf(v[i]) <= (i < 3 ? bmax : POISE_CAL_MATRIX_MAX)))
                ok = 0; /* NaN fails too */
        }
        if (!ok) {
            send_error(ERR_BAD_VALUE, type);
            return;
        }
        calib_store(b[0], &t);
        send_calib(b[0]);
        return;
    }
    case MSG_GET_CALIB:
        if (b[0] >= CAL_TRIADS) {
            send_error(ERR_BAD_VALUE, type);
            return;
        }
        send_calib(b[0]);
        return;
    case MSG_CLEAR_CALIB:
        if (armed) {
            send_error(ERR_ARMED, type);
            return;
        }
        if (source != SOURCE_HOST) {
            send_error(ERR_WRONG_SOURCE, type);
            return;
        }
        calib_clear();
        break;
    case MSG_SET_SOURCE:
        if (armed) {
            send_error(ERR_ARMED, type);
            return;
        }
        if (b[0] > SOURCE_STANDALONE ||
            (b[0] == SOURCE_STANDALONE && prm.dt < POISE_STANDALONE_DT_MIN)) {
            send_error(ERR_BAD_VALUE, type);
            return;
        }
        telemetry_div = b[1];
        if (b[0] == SOURCE_HOST) {
            if (source != SOURCE_HOST)
                leave_standalone();
            reset_estimator();
        } else if (!enter_standalone()) {
            return; /* the ERROR is the reply */
        }
        break;
    case MSG_RESET:
        disarm();
        reset_estimator();
        flags &= FLAG_STANDALONE;
        seq = 0;
        ticks = 0;
        cyc_loop_max = 0;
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
    calib_load(); /* calib.h, or the EEPROM record if it is valid */
    mode = MODE_KALMAN;
    motor_init(POISE_LQR_U_MAX);
    disarm(); /* safe default: motor off until ARM */
    reset_estimator();
    cycles_init();
    watchdog_start();
    uart_init();
    proto_reset(&parser);
    sei();
#if POISE_BOOT_STANDALONE
    reply_tag = 0;
    (void)enter_standalone();
#endif
    for (;;) {
        if (source == SOURCE_STANDALONE) {
            /* sleep until the tick or a byte (both are interrupts in this mode) */
            cli();
            if (!loop_tick && !uart_rx_ready()) {
                set_sleep_mode(SLEEP_MODE_IDLE);
                sleep_enable();
                sei();
                sleep_cpu();
                sleep_disable();
            }
            sei();
            if (loop_tick) {
                loop_tick = 0;
                loop_in_step = 1;
                standalone_step();
                loop_in_step = 0;
            }
        } else {
            uart_wait_rx();
        }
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
