/*
 * Arming, disarming and the watchdog interrupt (arming.h).
 */
#include <avr/interrupt.h>
#include <avr/wdt.h>
#include <math.h>
#include <stdint.h>

#include "arming.h"
#include "config.h"
#include "control_step.h"
#include "motor.h"
#include "standalone.h"

volatile uint8_t armed, flags;
volatile float u_out;

void disarm(void)
{
    armed = 0;
    u_out = 0.0f;
    motor_set(0.0f);
}

uint8_t arm(void)
{
    if (!estimator_initialized() || !(fabsf(theta) <= prm.fall_limit) ||
        (source == SOURCE_STANDALONE && !sensor_ok))
        return 0;
    wdt_reset();
    armed = 1;
    flags &= (uint8_t)~(FLAG_FELL | FLAG_TIMEOUT);
    return 1;
}

void watchdog_start(void)
{
    uint8_t sreg = SREG;
    cli();
    wdt_reset();
    MCUSR &= (uint8_t)~_BV(WDRF);
    WDTCSR = _BV(WDCE) | _BV(WDE);  /* timed sequence: change enable */
    WDTCSR = _BV(WDIE) | POISE_WATCHDOG_PRESCALER; /* interrupt mode only */
    SREG = sreg;
}

ISR(WDT_vect)
{
    /* stay in interrupt mode: the hardware clears WDIE when it also resets (WDE set), and
     * simavr before 1.8 clears it after every interrupt, so re-enable it for the next silence
     * (WDIE needs no timed sequence) */
    WDTCSR |= _BV(WDIE);
    if (armed) {
        disarm();
        flags |= FLAG_TIMEOUT;
    }
}
