#include "twi.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/delay.h>
#include <util/twi.h>

#include "config.h"

#define SDA_BIT PC4
#define SCL_BIT PC5

void twi_init(void)
{
    /* open-drain emulation for recovery: PORT bits 0, the pins driven through DDR only */
    PORTC &= (uint8_t)~(_BV(SDA_BIT) | _BV(SCL_BIT));
    DDRC &= (uint8_t)~(_BV(SDA_BIT) | _BV(SCL_BIT));
    TWSR = 0; /* prescaler 1 */
    TWBR = (uint8_t)((F_CPU / POISE_TWI_HZ - 16UL) / 2UL);
    TWCR = _BV(TWEN);
}

/*
 * TWINT is waited for through the TWI interrupt: it sets twi_done and masks itself (TWIE off,
 * TWINT written 0, which leaves the flag alone). Polling TWINT itself would be simpler on the
 * chip, but simavr (1.6) never clears TWINT once set (its TWI vector is "sticky"), so a polled
 * driver would run ahead of the bus there; this way the same code is right on both.
 */
static volatile uint8_t twi_done;

/*
 * The burst read of the control loop runs in the interrupt, byte by byte (the classic AVR
 * TWI state machine): the CPU does not poll between bytes, so each byte costs the interrupt
 * (about 60 cycles) on top of the 360 cycles of the bus, not a poll loop's too.
 */
enum { A_START = 1, A_SLAW, A_REG, A_RSTART, A_SLAR, A_DATA };
#define CMD (_BV(TWINT) | _BV(TWEN) | _BV(TWIE))
static volatile uint8_t a_busy, a_state, a_pos, a_result;
static uint8_t a_addr, a_reg, a_len;
static uint8_t *a_buf;
/* a queue of reads run one after the other by the interrupt (twi_bg_start) */
static twi_job_t a_jobs[TWI_MAX_JOBS];
static uint8_t a_njobs, a_job;
static volatile uint16_t a_t0, a_t1;

static void load_job(uint8_t i)
{
    a_addr = a_jobs[i].addr;
    a_reg = a_jobs[i].reg;
    a_buf = a_jobs[i].buf;
    a_len = a_jobs[i].len;
    a_pos = 0;
    a_result = TWI_ERR_BUS; /* unless the state machine ends well */
    a_state = A_START;
}

ISR(TWI_vect)
{
    if (!a_busy) {
        TWCR = (uint8_t)(TWCR & ~(_BV(TWIE) | _BV(TWINT)));
        twi_done = 1;
        return;
    }
    uint8_t st = TW_STATUS;
    switch (a_state) {
    case A_START:
        if (st != TW_START && st != TW_REP_START)
            break;
        TWDR = (uint8_t)(a_addr << 1) | TW_WRITE;
        a_state = A_SLAW;
        TWCR = CMD;
        return;
    case A_SLAW: /* 0x28/0x30 from simavr, see start() */
        if (st == TW_MT_SLA_ACK || st == TW_MT_DATA_ACK) {
            TWDR = a_reg;
            a_state = A_REG;
            TWCR = CMD;
            return;
        }
        if (st == TW_MT_SLA_NACK || st == TW_MT_DATA_NACK)
            a_result = TWI_ERR_NACK;
        break;
    case A_REG:
        if (st == TW_MT_DATA_ACK) {
            a_state = A_RSTART;
            TWCR = CMD | _BV(TWSTA);
            return;
        }
        if (st == TW_MT_DATA_NACK)
            a_result = TWI_ERR_NACK;
        break;
    case A_RSTART:
        if (st != TW_REP_START && st != TW_START)
            break;
        TWDR = (uint8_t)(a_addr << 1) | TW_READ;
        a_state = A_SLAR;
        TWCR = CMD;
        return;
    case A_SLAR:
        if (st == TW_MR_SLA_ACK) {
            a_state = A_DATA;
            TWCR = a_len > 1 ? CMD | _BV(TWEA) : CMD;
            return;
        }
        if (st == TW_MR_SLA_NACK)
            a_result = TWI_ERR_NACK;
        break;
    case A_DATA: {
        uint8_t more = (uint8_t)(a_pos + 1) < a_len;
        if (st != (more ? TW_MR_DATA_ACK : TW_MR_DATA_NACK))
            break;
        a_buf[a_pos++] = TWDR;
        if (more) {
            TWCR = (uint8_t)(a_pos + 1) < a_len ? CMD | _BV(TWEA) : CMD;
            return;
        }
        a_result = TWI_OK;
        break;
    }
    default:
        break;
    }
    if (a_result == TWI_OK && (uint8_t)(a_job + 1) < a_njobs) {
        load_job(++a_job); /* the next read of the queue: STOP, then START */
        TWCR = CMD | _BV(TWSTO) | _BV(TWSTA);
        return;
    }
    TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO); /* done or failed: STOP, interrupt off */
    a_t1 = TCNT1;
    a_busy = 0;
}

void twi_bg_start(const twi_job_t *jobs, uint8_t n)
{
    if (a_busy || n == 0 || n > TWI_MAX_JOBS)
        return;
    for (uint8_t i = 0; i < n; i++)
        a_jobs[i] = jobs[i];
    a_njobs = n;
    a_job = 0;
    load_job(0);
    a_t0 = TCNT1;
    a_busy = 1;
    TWCR = CMD | _BV(TWSTA);
}

twi_status_t twi_bg_wait(uint8_t *failed_addr, uint16_t *duration)
{
    uint8_t seen = 0xFF;
    uint16_t t0 = TCNT1;
    while (a_busy) {
        uint8_t now = (uint8_t)(a_state + a_pos + (a_job << 5));
        if (now != seen) {
            seen = now;
            t0 = TCNT1;
        } else if ((uint16_t)(TCNT1 - t0) > POISE_TWI_TIMEOUT_CYCLES) {
            cli();
            uint8_t still = a_busy;
            a_busy = 0;
            if (still)
                TWCR = _BV(TWEN) | _BV(TWSTO); /* abandon: STOP, no interrupt */
            sei();
            if (still) {
                *failed_addr = a_addr;
                *duration = 0xFFFF;
                return TWI_ERR_TIMEOUT;
            }
        }
    }
    *failed_addr = a_addr;
    *duration = (uint16_t)(a_t1 - a_t0);
    return (twi_status_t)a_result;
}

uint8_t twi_bg_busy(void) { return a_busy; }

twi_status_t twi_read_burst(uint8_t addr, uint8_t reg, uint8_t *data, uint8_t len)
{
    uint16_t t0 = TCNT1;
    while ((TWCR & _BV(TWSTO)) && (uint16_t)(TCNT1 - t0) <= POISE_TWI_TIMEOUT_CYCLES) {
    }
    twi_job_t job = {addr, reg, len, data};
    twi_bg_start(&job, 1);
    uint8_t a;
    uint16_t d;
    return twi_bg_wait(&a, &d);
}

/* Start a bus action (TWINT cleared) and wait for it at most POISE_TWI_TIMEOUT_CYCLES. */
static uint8_t act(uint8_t bits)
{
    twi_done = 0;
    TWCR = (uint8_t)(bits | _BV(TWINT) | _BV(TWEN) | _BV(TWIE));
    uint16_t t0 = TCNT1;
    while (!twi_done) {
        if ((uint16_t)(TCNT1 - t0) > POISE_TWI_TIMEOUT_CYCLES) {
            TWCR = _BV(TWEN); /* no interrupt left armed */
            return 0;
        }
    }
    return 1;
}

static void stop(void)
{
    TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO);
    uint16_t t0 = TCNT1; /* TWSTO clears itself when the STOP is out */
    while ((TWCR & _BV(TWSTO)) && (uint16_t)(TCNT1 - t0) <= POISE_TWI_TIMEOUT_CYCLES) {
    }
}

/* Send START (or repeated START) and SLA+R/W; the TWI status code or 0 on a timeout. */
static twi_status_t start(uint8_t sla)
{
    if (!act(_BV(TWSTA)))
        return TWI_ERR_TIMEOUT;
    uint8_t st = TW_STATUS;
    if (st != TW_START && st != TW_REP_START)
        return TWI_ERR_BUS;
    TWDR = sla;
    if (!act(0))
        return TWI_ERR_TIMEOUT;
    st = TW_STATUS;
    /* after SLA+W, simavr (1.6) reports the data-byte codes 0x28/0x30 where the chip reports
     * 0x18/0x20; neither can mean anything else here, so both are taken */
    if (st == TW_MT_SLA_ACK || st == TW_MR_SLA_ACK || (!(sla & 1) && st == TW_MT_DATA_ACK))
        return TWI_OK;
    if (st == TW_MT_SLA_NACK || st == TW_MR_SLA_NACK || (!(sla & 1) && st == TW_MT_DATA_NACK))
        return TWI_ERR_NACK;
    return TWI_ERR_BUS;
}

static twi_status_t send(uint8_t b)
{
    TWDR = b;
    if (!act(0))
        return TWI_ERR_TIMEOUT;
    uint8_t st = TW_STATUS;
    if (st == TW_MT_DATA_ACK)
        return TWI_OK;
    return st == TW_MT_DATA_NACK ? TWI_ERR_NACK : TWI_ERR_BUS;
}

twi_status_t twi_write_reg(uint8_t addr, uint8_t reg, const uint8_t *data, uint8_t len)
{
    twi_status_t e = start((uint8_t)(addr << 1) | TW_WRITE);
    if (e == TWI_OK)
        e = send(reg);
    for (uint8_t i = 0; e == TWI_OK && i < len; i++)
        e = send(data[i]);
    stop();
    return e;
}

twi_status_t twi_read_regs(uint8_t addr, uint8_t reg, uint8_t *data, uint8_t len)
{
    twi_status_t e = start((uint8_t)(addr << 1) | TW_WRITE);
    if (e == TWI_OK)
        e = send(reg);
    if (e == TWI_OK)
        e = start((uint8_t)(addr << 1) | TW_READ);
    for (uint8_t i = 0; e == TWI_OK && i < len; i++) {
        uint8_t last = i + 1 == len;
        if (!act(last ? 0 : _BV(TWEA))) {
            e = TWI_ERR_TIMEOUT;
            break;
        }
        if (TW_STATUS != (last ? TW_MR_DATA_NACK : TW_MR_DATA_ACK)) {
            e = TWI_ERR_BUS;
            break;
        }
        data[i] = TWDR;
    }
    stop();
    return e;
}

static uint8_t sda_pin(void) { return (PINC & _BV(SDA_BIT)) != 0; }

uint8_t twi_sda_high(void)
{
    TWCR = 0;
    DDRC &= (uint8_t)~(_BV(SDA_BIT) | _BV(SCL_BIT));
    _delay_us(1);
    uint8_t h = sda_pin();
    TWCR = _BV(TWEN);
    return h;
}

twi_status_t twi_recover(void)
{
    TWCR = 0; /* the pins are plain I/O now */
    DDRC &= (uint8_t)~(_BV(SDA_BIT) | _BV(SCL_BIT));
    for (uint8_t i = 0; i < 9 && !sda_pin(); i++) {
        DDRC |= _BV(SCL_BIT); /* SCL low */
        _delay_us(5);
        DDRC &= (uint8_t)~_BV(SCL_BIT); /* released: high */
        _delay_us(5);
    }
    uint8_t ok = sda_pin();
    if (ok) { /* STOP by hand: SDA low, SCL high, then SDA released */
        DDRC |= _BV(SCL_BIT);
        _delay_us(5);
        DDRC |= _BV(SDA_BIT);
        _delay_us(5);
        DDRC &= (uint8_t)~_BV(SCL_BIT);
        _delay_us(5);
        DDRC &= (uint8_t)~_BV(SDA_BIT);
        _delay_us(5);
        ok = sda_pin();
    }
    TWCR = _BV(TWEN);
    return ok ? TWI_OK : TWI_ERR_STUCK;
}
