/*
 * TWI (I2C) master on the ATmega328P's hardware TWI, polled, 400 kHz (TWBR from config.h).
 *
 * Every wait on TWINT is bounded by POISE_TWI_TIMEOUT_CYCLES of Timer1 (cycles.h: free running
 * at F_CPU), so no call ever hangs. A failed transfer sends STOP and returns an error code;
 * twi_recover() frees a bus whose SDA a slave holds low (it clocks SCL up to 9 times, then
 * makes a STOP by hand, as in the I2C specification's bus clear, section 3.1.16).
 * Pins: SDA = PC4 (Arduino A4), SCL = PC5 (A5); external pull-ups (the IMU boards have them).
 */
#ifndef POISE_TWI_H
#define POISE_TWI_H

#include <stdint.h>

typedef enum {
    TWI_OK = 0,
    TWI_ERR_NACK = 1,     /* the slave did not acknowledge its address or a data byte */
    TWI_ERR_TIMEOUT = 2,  /* TWINT did not come within POISE_TWI_TIMEOUT_CYCLES */
    TWI_ERR_BUS = 3,      /* an unexpected status (bus error, arbitration lost) */
    TWI_ERR_STUCK = 4,    /* SDA still low after 9 SCL clocks: the bus cannot be freed */
} twi_status_t;

/* Enable the TWI at POISE_TWI_HZ (TWBR = (F_CPU / f - 16) / 2, prescaler 1). */
void twi_init(void);
/* Write len bytes from data to register reg of 7-bit address addr. */
twi_status_t twi_write_reg(uint8_t addr, uint8_t reg, const uint8_t *data, uint8_t len);
/* Read len (>= 1) bytes from register reg on: START, SLA+W, reg, repeated START, SLA+R, ... */
twi_status_t twi_read_regs(uint8_t addr, uint8_t reg, uint8_t *data, uint8_t len);
/*
 * The same read driven by the TWI interrupt byte by byte: the caller waits; each step of the
 * transfer must come within POISE_TWI_TIMEOUT_CYCLES.
 */
twi_status_t twi_read_burst(uint8_t addr, uint8_t reg, uint8_t *data, uint8_t len);

/* Background reads: up to TWI_MAX_JOBS register reads, run by the interrupt one after the
 * other while the CPU does something else (the control loop's IMU reads, started by a timer
 * before the tick). twi_bg_start returns at once (it does nothing if reads are running; it may
 * be called from an interrupt); twi_bg_wait waits for the end (each step within
 * POISE_TWI_TIMEOUT_CYCLES), returns the first failure, the address it concerned and the
 * duration of the whole queue in cycles. */
#define TWI_MAX_JOBS 2
typedef struct {
    uint8_t addr, reg, len;
    uint8_t *buf;
} twi_job_t;
void twi_bg_start(const twi_job_t *jobs, uint8_t n);
twi_status_t twi_bg_wait(uint8_t *failed_addr, uint16_t *duration);
uint8_t twi_bg_busy(void);
/*
 * Bus clear: TWI off, SCL clocked (open drain: DDR only, the pull-ups lift the lines) until SDA
 * reads high, at most 9 times, then a STOP by hand; the TWI on again. TWI_OK if SDA is high
 * at the end, else TWI_ERR_STUCK.
 */
twi_status_t twi_recover(void);
/* SDA's level now (1 high: idle); reads the pin with the TWI off, then enables it again. */
uint8_t twi_sda_high(void);

#endif
