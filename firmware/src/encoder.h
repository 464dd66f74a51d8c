/*
 * Quadrature wheel encoder on pin-change interrupts: channel A on PD2 (Arduino D2, PCINT18),
 * channel B on PD3 (D3, PCINT19), 4x decoding (every edge of either channel counts).
 *
 * The interrupt looks the transition (previous AB, new AB) up in a table: +1, -1, 0 (a
 * glitch that came back before the interrupt read the pins) or invalid (both channels changed:
 * an edge was missed, noise faster than the interrupt); an invalid transition does not move
 * the count and increments encoder_errors. The count is signed 32-bit (2^31 counts: 10^6
 * wheel turns at 2048 counts per turn). Wheel speed = count difference per loop period.
 */
#ifndef POISE_ENCODER_H
#define POISE_ENCODER_H

#include <stdint.h>

/* Pull-ups off (the encoder drives the lines), pin-change interrupts on PD2/PD3. */
void encoder_init(void);
/* Pin-change interrupts off. */
void encoder_stop(void);
/* The count (folds in the interrupt's edges since the last call; main context only). */
int32_t encoder_count(void);
/* Invalid transitions seen since encoder_init (saturates at 65535). */
uint16_t encoder_errors(void);

#endif
