/*
 * Host-sensor mode (the power-up default): one cycle per SENSOR frame, answered with STATE
 * (PROTOCOL.md). A frame holding a value no sensor can read is refused with BAD_VALUE and
 * disarms, without touching the estimator; in standalone mode it is refused with WRONG_SOURCE.
 */
#ifndef POISE_HOST_SENSOR_H
#define POISE_HOST_SENSOR_H

#include <stdint.h>

/* b: the SENSOR payload (6 x f32: gyro rate, acc1 x/z, acc2 x/z, wheel speed). */
void host_sensor_frame(const uint8_t *b);

#endif
