#include "motor.h"

#include <avr/io.h>

static float duty_per_volt; /* 255 / u_max: one multiplication per command, no division */

void motor_init(float u_max)
{
    duty_per_volt = u_max > 0.0f ? 255.0f / u_max : 0.0f;
    PORTB &= (uint8_t)~(_BV(PB3) | _BV(PB4));
    DDRB |= _BV(PB3) | _BV(PB4);
    OCR2A = 0;
    TCCR2A = _BV(COM2A1) | _BV(WGM20); /* phase-correct PWM, TOP 0xFF, non-inverting OC2A */
    TCCR2B = _BV(CS20);                /* clk/1: 16 MHz / 510 = 31.4 kHz */
}

void motor_set(float u)
{
    float m = u < 0.0f ? -u : u;
    uint8_t duty = 0;
    if (m > 0.0f) {
        float f = m * duty_per_volt + 0.5f;
        duty = f >= 255.0f ? 255 : (uint8_t)f;
    }
    if (u < 0.0f)
        PORTB |= _BV(PB4);
    else
        PORTB &= (uint8_t)~_BV(PB4);
    OCR2A = duty;
}

uint8_t motor_duty(void) { return OCR2A; }
