/*
 * Host-sensor mode: the SENSOR frame's cycle (host_sensor.h).
 */
#include <avr/wdt.h>
#include <math.h>
#include <stdint.h>

#include "arming.h"
#include "commands.h"
#include "config.h"
#include "control_step.h"
#include "cycles.h"
#include "host_sensor.h"
#include "protocol.h"
#include "standalone.h"

void host_sensor_frame(const uint8_t *b)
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
