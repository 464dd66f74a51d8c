/*
 * USART0 at 1 Mbaud 8N1.
 *
 * Polled (host-sensor mode): the receiver only wakes the CPU from idle sleep, so no interrupt
 * runs during a step and the cycle counts are exact. Buffered (standalone mode, where the
 * control loop runs on its own clock and a frame may arrive during a step): a receive
 * interrupt fills a 64-byte ring and a data-register-empty interrupt drains a 128-byte
 * transmit ring, so neither a frame from the host nor the telemetry stalls the loop
 * (uart_putc waits only when the transmit ring is full).
 */
#ifndef POISE_UART_H
#define POISE_UART_H

#include <stdint.h>

void uart_init(void);
/* Sleep (idle) until a byte is waiting; returns at once if one is. Polled mode only. */
void uart_wait_rx(void);
uint8_t uart_rx_ready(void);
uint8_t uart_getc(void);
void uart_putc(uint8_t c);
/* Switch to buffered (1) or polled (0) mode; leaving buffered mode drains the transmit ring. */
void uart_set_buffered(uint8_t on);
/* Bytes lost because the receive ring was full (buffered mode; saturates at 255). */
uint8_t uart_rx_overflows(void);

#endif
