/*
 * Standalone mode: the loop step, its sensor reads and fault handling, TELEMETRY (standalone.h).
 */
#include <avr/interrupt.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <stdint.h>
#include <string.h>

#include "arming.h"
#include "commands.h"
#include "config.h"
#include "control_step.h"
#include "cycles.h"
#include "dual_accel.h"
#include "encoder.h"
#include "looptimer.h"
#include "mpu6050.h"
#include "protocol.h"
#include "standalone.h"
#include "twi.h"
#include "uart.h"

uint8_t source = SOURCE_HOST;
uint8_t telemetry_div = POISE_TELEMETRY_DIV;
static uint8_t telemetry_k;
uint8_t sensor_ok;
static uint8_t last_error;
static uint16_t ticks, overruns_seen;
static int32_t enc_prev;
static float wheel_speed;
static uint16_t cyc_imu, cyc_bus, cyc_loop, cyc_loop_max;

static uint32_t period_cycles(void) { return (uint32_t)((float)F_CPU * prm.dt + 0.5f); }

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

void standalone_run(void)
{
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
}

void leave_standalone(void)
{
    disarm();
    loop_timer_stop();
    (void)twi_bg_wait(&read_addr, &cyc_bus);
    encoder_stop();
    source = SOURCE_HOST;
    flags &= (uint8_t)~(FLAG_STANDALONE | FLAG_SENSOR_FAULT);
    uart_set_buffered(0);
}

uint8_t enter_standalone(void)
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

void standalone_restart(void)
{
    mpu_calib_init(prm.mu);
    (void)twi_bg_wait(&read_addr, &cyc_bus); /* no background read left running */
    prefetched = 0;
    loop_timer_start(period_cycles(), POISE_IMU_LEAD_CYCLES, prefetch_imus);
    overruns_seen = 0;
    cyc_loop_max = 0;
}

void standalone_clear_counts(void)
{
    ticks = 0;
    cyc_loop_max = 0;
}
