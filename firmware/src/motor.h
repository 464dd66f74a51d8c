/*
 * Motor drive: an H-bridge with PWM on OC2A (PB3, Arduino D11) and the direction on PB4 (D12).
 * Timer2 in phase-correct 8-bit PWM at F_CPU / 510 = 31.4 kHz (no prescaler: above hearing,
 * and within what common H-bridges switch). Duty = |u| / u_max (0 ... 255/255), direction
 * high for u < 0. motor_init leaves it stopped (duty 0): the firmware starts disarmed.
 */
#ifndef POISE_MOTOR_H
#define POISE_MOTOR_H

#include <stdint.h>

/* u_max (V): the command of full duty (the supply). */
void motor_init(float u_max);
/* Command u in V: duty round(|u| / u_max * 255), saturated; direction from its sign. */
void motor_set(float u);
/* The duty now written to OCR2A (0 ... 255). */
uint8_t motor_duty(void);

#endif
