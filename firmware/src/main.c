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
 *
 * main.c: start-up and the main loop. The cycle is control_step.c, its two sources
 * host_sensor.c and standalone.c, the frames commands.c, arming and the watchdog arming.c.
 */
#include <avr/interrupt.h>
#include <stdint.h>

#include "arming.h"
#include "calib_store.h"
#include "commands.h"
#include "config.h"
#include "control_step.h"
#include "cycles.h"
#include "lqr.h"
#include "motor.h"
#include "standalone.h"
#include "uart.h"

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
    commands_init();
    sei();
#if POISE_BOOT_STANDALONE
    reply_tag = 0;
    (void)enter_standalone();
#endif
    for (;;) {
        if (source == SOURCE_STANDALONE)
            standalone_run(); /* sleep until the tick or a byte; the step on a tick */
        else
            uart_wait_rx();
        commands_poll();
    }
}
