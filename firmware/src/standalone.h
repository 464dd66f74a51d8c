/*
 * Standalone mode (PROTOCOL.md, "Sources"): the firmware's own sensors on a timer-driven loop.
 * Each period Timer1's compare B starts both IMUs' burst reads in the background
 * (POISE_IMU_LEAD_CYCLES before the tick); at the tick the step takes the encoder count and
 * the samples, converts them (calibration, (5.5)), runs the shared cycle (control_step.h) and
 * sends a TELEMETRY frame every telemetry_div-th step. A failed IMU read disarms and is
 * reported once per fault (an unsolicited ERROR); a period that ends while the step runs is an
 * overrun (armed: LOOP_OVERRUN, disarmed).
 */
#ifndef POISE_STANDALONE_H
#define POISE_STANDALONE_H

#include <stdint.h>

#define SOURCE_HOST 0
#define SOURCE_STANDALONE 1

extern uint8_t source;        /* SOURCE_HOST (SENSOR frames) or SOURCE_STANDALONE */
extern uint8_t telemetry_div; /* a TELEMETRY frame every n-th step, 0: none */
extern uint8_t sensor_ok;     /* the last IMU read succeeded */

/* Start the IMUs, the encoder and the loop; 0 (and an ERROR sent) if an IMU fails. */
uint8_t enter_standalone(void);
/* Back to host-sensor mode: disarmed, the loop, the reads and the encoder stopped. */
void leave_standalone(void);
/* New parameters while standalone: the calibration's mu, the loop restarted at prm.dt. */
void standalone_restart(void);
/* RESET: the tick counter and the worst step from 0. */
void standalone_clear_counts(void);
/* Sleep until the tick or a received byte; on a tick, one period's step. */
void standalone_run(void);

#endif
