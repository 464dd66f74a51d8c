/*
 * Cycle counts from Timer1, free running at F_CPU (prescaler 1): 62.5 ns per count at 16 MHz.
 * Timer0 runs beside it at F_CPU/1024 as a coarse clock that resolves Timer1's wrap-around, so
 * a step of up to 16 ms is either measured exactly (< 65535 cycles) or reported as 0xFFFF.
 * No interrupt is used. CYCLES_MEASURE(out, stmt) runs stmt and stores its cost in cycles in
 * out, minus the cost of the timer reads themselves (measured at start-up).
 */
#ifndef POISE_CYCLES_H
#define POISE_CYCLES_H

#include <avr/io.h>
#include <stdint.h>

extern uint16_t cycles_overhead;

void cycles_init(void);
uint16_t cycles_finish(uint16_t t0, uint8_t c0, uint16_t t1, uint8_t c1);

#define CYCLES_BARRIER() __asm__ __volatile__("" ::: "memory")

#define CYCLES_MEASURE(out, stmt)                                                               \
    do {                                                                                      \
        CYCLES_BARRIER();                                                                     \
        uint8_t c0_ = TCNT0;                                                                  \
        uint16_t t0_ = TCNT1;                                                                 \
        CYCLES_BARRIER();                                                                     \
        stmt;                                                                                 \
        CYCLES_BARRIER();                                                                     \
        uint16_t t1_ = TCNT1;                                                                 \
        uint8_t c1_ = TCNT0;                                                                  \
        CYCLES_BARRIER();                                                                     \
        (out) = cycles_finish(t0_, c0_, t1_, c1_);                                            \
    } while (0)

#endif
