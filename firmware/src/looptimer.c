#include "looptimer.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

volatile uint8_t loop_tick, loop_in_step;
volatile uint16_t loop_overruns;

static uint16_t len_step, len_last, lead_cycles;
static uint8_t n_sub, k_sub;
static void (*prefetch_fn)(void);

/* OCR1A now ends the period's last interval: compare B lead cycles before it. */
static void arm_prefetch(void)
{
    if (!prefetch_fn)
        return;
    OCR1B = OCR1A - lead_cycles;
    TIFR1 = _BV(OCF1B);
    TIMSK1 |= _BV(OCIE1B);
}

ISR(TIMER1_COMPA_vect)
{
    if (++k_sub >= n_sub) {
        k_sub = 0;
        if (loop_tick || loop_in_step) {
            if (loop_overruns != 0xFFFF)
                loop_overruns++;
        }
        loop_tick = 1;
    }
    uint8_t last = k_sub == (uint8_t)(n_sub - 1);
    OCR1A += last ? len_last : len_step;
    if (last)
        arm_prefetch();
}

ISR(TIMER1_COMPB_vect)
{
    TIMSK1 &= (uint8_t)~_BV(OCIE1B); /* once per period */
    prefetch_fn();
}

void loop_timer_start(uint32_t period_cycles, uint16_t lead, void (*prefetch)(void))
{
    uint8_t n = (uint8_t)((period_cycles + 59999UL) / 60000UL);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        n_sub = n;
        len_step = (uint16_t)(period_cycles / n);
        len_last = (uint16_t)(period_cycles - (uint32_t)len_step * (n - 1));
        lead_cycles = lead < len_last - 200 ? lead : (uint16_t)(len_last - 200);
        prefetch_fn = prefetch;
        k_sub = 0;
        loop_tick = 0;
        loop_overruns = 0;
        TIMSK1 &= (uint8_t)~_BV(OCIE1B);
        OCR1A = TCNT1 + (n == 1 ? len_last : len_step);
        TIFR1 = _BV(OCF1A);
        TIMSK1 |= _BV(OCIE1A);
        if (n == 1)
            arm_prefetch();
    }
}

void loop_timer_stop(void)
{
    TIMSK1 &= (uint8_t)~(_BV(OCIE1A) | _BV(OCIE1B));
    loop_tick = 0;
}
