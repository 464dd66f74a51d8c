#include "encoder.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#define ENC_MASK (_BV(PD2) | _BV(PD3))

/*
 * The interrupt only adds to a 16-bit delta (short: few registers to save); encoder_count()
 * folds it into the 32-bit count with interrupts off. 32 767 edges between two reads at most:
 * 3.2 million edges a second at the 100 Hz loop.
 */
static int32_t count; /* main context only */
static volatile int16_t delta;
static volatile uint16_t errors;
static volatile uint8_t prev4; /* previous AB << 2: bit 2 = A (PD2), bit 3 = B (PD3) */

/* index prev << 2 | cur; A leads B forwards: 0 -> 1 -> 3 -> 2 -> 0. 2 = invalid */
static const int8_t step_table[16] = {0, 1, -1, 2, -1, 0, 2, 1, 1, 2, 0, -1, 2, -1, 1, 0};

ISR(PCINT2_vect)
{
    uint8_t cur = (uint8_t)((PIND >> PD2) & 3);
    int8_t d = step_table[prev4 | cur];
    prev4 = (uint8_t)(cur << 2);
    if (d == 2) {
        if (errors != 0xFFFF)
            errors++;
    } else {
        delta += d;
    }
}

void encoder_init(void)
{
    DDRD &= (uint8_t)~ENC_MASK;
    PORTD &= (uint8_t)~ENC_MASK;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        prev4 = (uint8_t)(((PIND >> PD2) & 3) << 2);
        count = 0;
        delta = 0;
        errors = 0;
        PCMSK2 |= _BV(PCINT18) | _BV(PCINT19);
        PCIFR = _BV(PCIF2);
        PCICR |= _BV(PCIE2);
    }
}

void encoder_stop(void)
{
    PCICR &= (uint8_t)~_BV(PCIE2);
    PCMSK2 &= (uint8_t)~(_BV(PCINT18) | _BV(PCINT19));
}

int32_t encoder_count(void)
{
    int16_t d;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        d = delta;
        delta = 0;
    }
    count += d;
    return count;
}

uint16_t encoder_errors(void)
{
    uint16_t e;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { e = errors; }
    return e;
}
