/*
 * Motor drive: H-bridge with 8-bit PWM on OC2A (PB3, Arduino D11) and the direction on PB4
 * (D12); PWM duty = |u| / u_max. motor_set(0, .) stops it.
 */
#ifndef POISE_MOTOR_H
#define POISE_MOTOR_H

void motor_init(void);
void motor_set(float u, float u_max);

#endif
