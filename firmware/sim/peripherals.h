/*
 * Simulated peripherals of the poise board for libsimavr (firmware-in-the-loop, fil.c):
 * two MPU-6050 I2C slaves on the TWI (the register subset the driver uses), a quadrature
 * encoder driven onto PD2/PD3 (pin-change interrupts), a stuck-bus model on SDA (PC4) and
 * the motor output read from Timer2 (OCR2A, COM2A, prescaler) and the direction pin PB4.
 */
#ifndef POISE_SIM_PERIPHERALS_H
#define POISE_SIM_PERIPHERALS_H

#include <stdint.h>

#include "sim_avr.h"
#include "sim_irq.h"

typedef struct {
    uint8_t addr;       /* 7-bit */
    uint8_t regs[128];  /* register file; 0x3B..0x48 hold the sample */
    uint8_t ptr;        /* register pointer (auto-increments) */
    uint8_t selected;   /* addressed since the last START/STOP: 1 write, 2 read */
    uint8_t got_ptr;    /* the first written byte (the register pointer) came */
    uint8_t present;    /* 0: a dead IMU (never acknowledges) */
    uint32_t nack_next; /* acknowledge no address phase for the next n transfers */
    uint32_t reads;     /* burst reads of the sample registers started */
} imu_model_t;

typedef struct {
    avr_t *avr;
    imu_model_t imu[2];
    avr_irq_t *twi_in;
    /* SDA held low by a slave: while set, no address is acknowledged and PC4 reads low;
     * released after sda_release SCL clocks (0: never) */
    int sda_stuck;
    uint32_t sda_release, scl_clocks;
    uint8_t ddrc_prev;
    avr_irq_t *sda_pin, *scl_pin;
    /* encoder: the pins follow enc_pos towards enc_target, one edge every enc_interval
     * cycles (a cycle timer); noise: short pulses on A, or on A and B (periph_encoder_noise) */
    avr_irq_t *enc_a, *enc_b;
    int32_t enc_pos, enc_target;
    avr_cycle_count_t enc_interval;
    uint64_t enc_edges;
    uint32_t noise_left, noise_pulses;
    avr_cycle_count_t noise_interval;
    /* TWI bit timing: simavr 1.6 clocks the TWI at 16 CPU cycles per bit whatever TWBR says;
     * periph_twi_timing stretches each of its bus timers to the rate TWBR sets */
    void *twi_io;
    avr_cycle_count_t twi_adjusted;
    int twi_real_timing;
} periph_t;

void periph_init(periph_t *p, avr_t *avr);
/* After avr_reset: the bus lines idle high, the encoder pins at the current count again. */
void periph_pins_after_reset(periph_t *p);
/* Sample registers (14 bytes, ACCEL_XOUT_H .. GYRO_ZOUT_L) of IMU i. */
void periph_set_sample(periph_t *p, int i, const uint8_t regs14[14]);
/* Move the encoder to count target over the next span cycles (edges evenly spread). */
void periph_encoder_to(periph_t *p, int32_t target, avr_cycle_count_t span);
/* pulses noise pulses spread over the next span cycles (encoder noise, peripherals.c) */
void periph_encoder_noise(periph_t *p, uint32_t pulses, avr_cycle_count_t span);
/* pulses noise pulses spread over the next span cycles (encoder noise, peripherals.c) */
void periph_encoder_noise(periph_t *p, uint32_t pulses, avr_cycle_count_t span);
/* SDA held low (1) or released (0); release after n SCL clocks (0: stays stuck). */
void periph_sda_stuck(periph_t *p, int stuck, uint32_t release_after);
/* Call after every instruction: rescale a TWI bus timer just registered (twi_real_timing). */
void periph_twi_timing(periph_t *p);
/* Motor: duty 0..255 (0 if OC2A is disconnected), direction pin, PWM frequency in Hz. */
void periph_motor(const periph_t *p, int *duty, int *dir, double *pwm_hz);

#endif
