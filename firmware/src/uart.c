#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "config.h"

/*
 * The receive interrupt is enabled only while sleeping, to wake the CPU; it disables itself.
 * So no interrupt ever runs during an estimator or control step, and the Timer1 cycle counts
 * of those steps are exact.
 */
ISR(USART_RX_vect) { UCSR0B &= (uint8_t)~_BV(RXCIE0); }

void uart_init(void)
{
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0);
    UBRR0H = (uint8_t)(POISE_UART_UBRR >> 8);
    UBRR0L = (uint8_t)POISE_UART_UBRR;
}

uint8_t uart_rx_ready(void) { return (UCSR0A & _BV(RXC0)) != 0; }

void uart_wait_rx(void)
{
    cli();
    if (!(UCSR0A & _BV(RXC0))) {
        UCSR0B |= _BV(RXCIE0);
        set_sleep_mode(SLEEP_MODE_IDLE);
        sleep_enable();
        sei(); /* the instruction after sei runs before any interrupt: no lost wake-up */
        sleep_cpu();
        sleep_disable();
    }
    sei();
}

uint8_t uart_getc(void)
{
    while (!(UCSR0A & _BV(RXC0))) {
    }
    return UDR0;
}

void uart_putc(uint8_t c)
{
    while (!(UCSR0A & _BV(UDRE0))) {
    }
    UDR0 = c;
}
