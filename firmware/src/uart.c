#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "config.h"

#define RX_SIZE 64 /* powers of two */
#define TX_SIZE 128

static volatile uint8_t buffered;
static volatile uint8_t rx_buf[RX_SIZE], tx_buf[TX_SIZE];
static volatile uint8_t rx_head, rx_tail, tx_head, tx_tail, rx_lost;

/*
 * Polled mode: the receive interrupt is enabled only while sleeping, to wake the CPU; it
 * disables itself. So no interrupt ever runs during an estimator or control step, and the
 * Timer1 cycle counts of those steps are exact. Buffered mode: it stores the byte.
 */
ISR(USART_RX_vect)
{
    if (!buffered) {
        UCSR0B &= (uint8_t)~_BV(RXCIE0);
        return;
    }
    uint8_t c = UDR0, next = (uint8_t)((rx_head + 1) & (RX_SIZE - 1));
    if (next == rx_tail) {
        if (rx_lost != 0xFF)
            rx_lost++;
        return;
    }
    rx_buf[rx_head] = c;
    rx_head = next;
}

ISR(USART_UDRE_vect)
{
    if (tx_head == tx_tail) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1) & (TX_SIZE - 1));
}

void uart_init(void)
{
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0);
    UBRR0H = (uint8_t)(POISE_UART_UBRR >> 8);
    UBRR0L = (uint8_t)POISE_UART_UBRR;
}

uint8_t uart_rx_ready(void)
{
    if (buffered || rx_head != rx_tail) /* the ring first: bytes left from buffered mode */
        return rx_head != rx_tail;
    return (UCSR0A & _BV(RXC0)) != 0;
}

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
    if (buffered || rx_head != rx_tail) {
        while (rx_head == rx_tail) {
        }
        uint8_t c = rx_buf[rx_tail];
        rx_tail = (uint8_t)((rx_tail + 1) & (RX_SIZE - 1));
        return c;
    }
    while (!(UCSR0A & _BV(RXC0))) {
    }
    return UDR0;
}

void uart_putc(uint8_t c)
{
    if (buffered) {
        uint8_t next = (uint8_t)((tx_head + 1) & (TX_SIZE - 1));
        while (next == tx_tail) { /* full: wait for the interrupt to make room */
        }
        tx_buf[tx_head] = c;
        tx_head = next;
        UCSR0B |= _BV(UDRIE0);
        return;
    }
    while (!(UCSR0A & _BV(UDRE0))) {
    }
    UDR0 = c;
}

void uart_set_buffered(uint8_t on)
{
    if (on == buffered)
        return;
    if (on) {
        cli();
        rx_head = rx_tail = tx_head = tx_tail = 0;
        buffered = 1;
        UCSR0B |= _BV(RXCIE0);
        sei();
        return;
    }
    while (tx_head != tx_tail) { /* let the transmit ring drain */
    }
    cli();
    buffered = 0; /* bytes still in the receive ring are read first (uart_getc) */
    UCSR0B &= (uint8_t)~(_BV(RXCIE0) | _BV(UDRIE0));
    sei();
}

uint8_t uart_rx_overflows(void) { return rx_lost; }
