/* USART0 at 1 Mbaud 8N1, polled; the receiver wakes the CPU from idle sleep. */
#ifndef POISE_UART_H
#define POISE_UART_H

#include <stdint.h>

void uart_init(void);
/* Sleep (idle) until a byte is waiting; returns at once if one is. */
void uart_wait_rx(void);
uint8_t uart_rx_ready(void);
uint8_t uart_getc(void);
void uart_putc(uint8_t c);

#endif
