#include "motor.h"

#include <avr/io.h>

void motor_init(void)
{
    PORTB &= (uint8_t)~(_BV(PB3) | _BV(PB4));
    DDRB |= _BV(PB3) | _BV(PB4);
    OCR2A = 0;
    TCCR2A = _BV(COM2A1) | _BV(WGM20); /* phase-correct PWM, TOP 0xFF, non-inverting OC2A */
    TCCR2B = _BV(CS20);                /* clk/1: 16 MHz / 510 = 31.4 kHz */
}

void motor_set(float u, float u_max)
{
    float m = u < 0.0f ? -u : u;
    uint8_t duty = 0;
    if (u_max > 0.0f && m > 0.0f) {
        float f = m / u_max * 255.0f + 0.5f;
        duty = f >= 255.0f ? 255 : (uint8_t)f;
    }
    if (u < 0.0f)
        PORTB |= _BV(PB4);
    else
        PORTB &= (uint8_t)~_BV(PB4);
    OCR2A = duty;
}

uint8_t motor_duty(void) { return OCR2A; }
