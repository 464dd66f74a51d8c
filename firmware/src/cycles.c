#include "cycles.h"

uint16_t cycles_overhead;

uint16_t cycles_finish(uint16_t t0, uint8_t c0, uint16_t t1, uint8_t c1)
{
    uint16_t fine = (uint16_t)(t1 - t0);        /* elapsed mod 65536 */
    uint8_t coarse = (uint8_t)(c1 - c0);         /* elapsed / 1024, +-1 tick */
    /* elapsed lies in ((coarse - 1) * 1024, (coarse + 1) * 1024); 65536 = 64 ticks */
    if (coarse > 64 || (coarse == 64 && fine < 32768))
        return 0xFFFF;                           /* 65536 cycles or more */
    if (fine <= cycles_overhead)
        return 0;
    fine -= cycles_overhead;
    return fine == 0xFFFF ? 0xFFFE : fine;
}

void cycles_init(void)
{
    TCCR0A = 0;
    TCCR0B = _BV(CS02) | _BV(CS00); /* Timer0: normal mode, clk/1024 (coarse clock) */
    TIMSK0 = 0;
    TCCR1A = 0;
    TCCR1B = _BV(CS10); /* Timer1: normal mode, clk/1 */
    TIMSK1 = 0;         /* no interrupts */
    cycles_overhead = 0;
    uint16_t d;
    CYCLES_MEASURE(d, (void)0);
    cycles_overhead = d;
}
