/*
 * Arming and the watchdog. The device starts disarmed and drives the motor only while armed;
 * every path that stops it goes through disarm() (motor 0). The STATE flags say why it last
 * disarmed (kept until the next ARM) and how the estimator stands (PROTOCOL.md, STATE).
 *
 * Watchdog: the AVR watchdog in interrupt mode (no reset). Host-sensor mode: restarted by
 * every SENSOR frame and by ARM; if no SENSOR frame arrives for POISE_WATCHDOG_MS while armed
 * (the host died, the cable came out), the interrupt disarms and sets FLAG_TIMEOUT. Standalone
 * mode: every loop step restarts it, so it catches a stalled loop instead.
 */
#ifndef POISE_ARMING_H
#define POISE_ARMING_H

#include <stdint.h>

#define FLAG_INITIALIZED 0x01
#define FLAG_FELL 0x02
#define FLAG_SATURATED 0x04
#define FLAG_ACC_INVALID 0x08
#define FLAG_TIMEOUT 0x10
#define FLAG_SENSOR_FAULT 0x20 /* standalone: an IMU read failed (kept until ARM) */
#define FLAG_STANDALONE 0x40   /* standalone mode: own sensors, timer-driven loop */

/* Written by the watchdog interrupt too (it disarms): volatile. */
extern volatile uint8_t armed, flags;
extern volatile float u_out; /* the motor command applied (V), 0 when disarmed */

/* Motor output off. */
void disarm(void);
/*
 * ARM: refused (0 returned, nothing changed) before the estimator's first accelerometer angle,
 * beyond the fall limit, or in standalone mode while the last IMU read failed; else armed,
 * the watchdog restarted and the fall and timeout flags cleared.
 */
uint8_t arm(void);
/* The watchdog in interrupt mode, restarted. */
void watchdog_start(void);

#endif
