/*
 * Fixed-rate control loop clock: Timer1's compare-match A interrupt, with Timer1 left free
 * running at F_CPU (cycles.h measures with it). A period of P cycles is cut into n equal
 * compare intervals of at most 60 000 cycles (the last takes the remainder), so any period
 * from 1 ms to 0.1 s is exact to the cycle. At the end of each period the interrupt sets
 * loop_tick; a period that ends while the previous tick is still pending or while the step
 * runs (loop_in_step) counts one overrun.
 *
 * Compare-match B fires lead cycles before each tick and calls the prefetch function (in
 * interrupt context): the loop starts its sensor reads there, in the background, so that
 * they are done when the tick comes (at most the last interval's length minus 200 cycles).
 */
#ifndef POISE_LOOPTIMER_H
#define POISE_LOOPTIMER_H

#include <stdint.h>

extern volatile uint8_t loop_tick;    /* set by the interrupt, cleared by the main loop */
extern volatile uint8_t loop_in_step; /* the main loop sets it while a step runs */
extern volatile uint16_t loop_overruns;

/* Start (or restart) with a period of period_cycles CPU cycles (>= 1000); prefetch may be 0. */
void loop_timer_start(uint32_t period_cycles, uint16_t lead, void (*prefetch)(void));
void loop_timer_stop(void);

#endif
