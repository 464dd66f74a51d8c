/*
 * The frame dispatcher and the command handlers (commands.h).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "arming.h"
#include "calib_store.h"
#include "commands.h"
#include "config.h"
#include "control_step.h"
#include "host_sensor.h"
#include "lqr.h"
#include "protocol.h"
#include "standalone.h"
#include "uart.h"

uint8_t reply_tag;
static proto_parser_t parser;

void send_error(uint8_t code, uint8_t detail)
{
    uint8_t b[2] = {code, detail};
    proto_send(MSG_ERROR, reply_tag, b, 2);
}

void send_state(void)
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
        host_sensor_frame(b);
        return;
    case MSG_ARM:
        if (!arm()) {
            send_error(ERR_ARM_REFUSED, type);
            return;
        }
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
        if (source == SOURCE_STANDALONE)
            standalone_restart();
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
        standalone_clear_counts();
        break;
    case MSG_GET_STATE:
    default:
        break;
    }
    send_state();
}

void commands_init(void) { proto_reset(&parser); }

void commands_poll(void)
{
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
