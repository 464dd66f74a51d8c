/*
 * libpoise-fil: the poise firmware on a simulated ATmega328P (libsimavr) with the board's
 * peripherals (peripherals.c: two MPU-6050 on the TWI, the wheel encoder, the motor output),
 * driven in lock step by a host program through a C API (Python: poise.hardware.fil, ctypes).
 *
 * The host sets the IMUs' sample registers and the encoder's target count, runs the AVR for a
 * number of cycles (fil_run; time advances only there, so runs are deterministic), reads the
 * motor's PWM duty and direction, and exchanges UART bytes with the firmware (fil_uart_write,
 * fil_uart_read). fil_watch stops a run when a byte of the firmware's RAM becomes non-zero
 * (the loop's tick flag: the host aligns its periods with the firmware's). fil_profile counts
 * the cycles spent with the program counter inside an address range (an interrupt handler).
 */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "avr_eeprom.h"
#include "avr_uart.h"
#include "peripherals.h"
#include "sim_avr.h"
#include "sim_cycle_timers.h"
#include "sim_elf.h"
#include "sim_io.h"
#include "sim_irq.h"

#define IN_CAP 4096
#define OUT_CAP 65536
#define N_PROF 4

typedef struct {
    avr_t *avr;
    periph_t per;
    avr_irq_t *uart_in;
    int xoff;
    uint8_t in[IN_CAP];
    size_t in_len, in_pos;
    uint8_t out[OUT_CAP];
    size_t out_len;
    uint32_t out_lost;
    int watch; /* data-space address, -1 none */
    uint32_t prof_lo[N_PROF], prof_hi[N_PROF];
    uint64_t prof_cycles[N_PROF], prof_entries[N_PROF];
    int state;
} fil_t;

static void uart_out_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    fil_t *f = (fil_t *)param;
    if (f->out_len < OUT_CAP)
        f->out[f->out_len++] = (uint8_t)value;
    else
        f->out_lost++;
}

static void uart_xon_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    ((fil_t *)param)->xoff = 0;
}

static void uart_xoff_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    if (value)
        ((fil_t *)param)->xoff = 1;
}

static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

static void quiet_logger(avr_t *avr, const int level, const char *fmt, va_list ap)
{
    (void)avr;
    if (level <= LOG_ERROR)
        vfprintf(stderr, fmt, ap);
}

static avr_cycle_count_t stop_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    return 0;
}

fil_t *fil_open(const char *elf, unsigned long freq)
{
    avr_global_logger_set(quiet_logger);
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0)
        return NULL;
    avr_t *avr = avr_make_mcu_by_name("atmega328p");
    if (!avr)
        return NULL;
    fil_t *f = calloc(1, sizeof *f);
    if (!f)
        return NULL;
    avr_init(avr);
    avr->log = LOG_ERROR;
    fw.frequency = (uint32_t)freq;
    avr_load_firmware(avr, &fw);
    avr->frequency = (uint32_t)freq;
    avr->sleep = no_sleep;
    f->avr = avr;
    f->xoff = 1;
    f->watch = -1;
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    f->uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out_cb, f);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            uart_xon_cb, f);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            uart_xoff_cb, f);
    periph_init(&f->per, avr);
    return f;
}

void fil_close(fil_t *f)
{
    if (!f)
        return;
    avr_terminate(f->avr);
    free(f);
}

/*
 * Run until cycles more have passed (exactly: a cycle timer bounds a sleeping CPU's jump).
 * Returns 0, 1 if the watched byte became non-zero (the run stops after that instruction),
 * -1 if the firmware stopped or crashed.
 */
int fil_run(fil_t *f, uint64_t cycles, int stop_on_watch)
{
    avr_t *avr = f->avr;
    avr_cycle_count_t target = avr->cycle + cycles;
    avr_cycle_timer_register(avr, cycles ? cycles : 1, stop_tick, f);
    int was = f->watch >= 0 ? avr->data[f->watch] != 0 : 0;
    int ret = 0;
    while (avr->cycle < target) {
        while (!f->xoff && f->in_pos < f->in_len)
            avr_raise_irq(f->uart_in, f->in[f->in_pos++]);
        uint32_t pc = avr->pc;
        avr_cycle_count_t c0 = avr->cycle;
        int asleep = avr->state == cpu_Sleeping;
        int st = avr_run(avr);
        if (st == cpu_Done || st == cpu_Crashed) {
            ret = -1;
            break;
        }
        periph_twi_timing(&f->per);
        /* time asleep is nobody's (a call that executes SLEEP may also jump the sleep) */
        asleep |= avr->state == cpu_Sleeping;
        for (int i = 0; !asleep && i < N_PROF; i++)
            if (f->prof_hi[i] && pc >= f->prof_lo[i] && pc < f->prof_hi[i]) {
                f->prof_cycles[i] += avr->cycle - c0;
                if (pc == f->prof_lo[i])
                    f->prof_entries[i]++;
            }
        if (f->watch >= 0) {
            int now = avr->data[f->watch] != 0;
            if (stop_on_watch && now && !was) {
                ret = 1;
                break;
            }
            was = now;
        }
    }
    avr_cycle_timer_cancel(avr, stop_tick, f);
    if (f->in_pos == f->in_len)
        f->in_pos = f->in_len = 0;
    return ret;
}

uint64_t fil_cycle(const fil_t *f) { return f->avr->cycle; }

/* 1 (default): TWI transfers take the bit time TWBR sets (400 kHz: 40 cycles a bit); 0: the
 * simulator's own 16 cycles a bit. */
void fil_twi_real_timing(fil_t *f, int on) { f->per.twi_real_timing = on; }

/* Queue bytes for the UART's receiver (fed as its flow control allows); 0 if full. */
int fil_uart_write(fil_t *f, const uint8_t *data, size_t n)
{
    if (f->in_pos) {
        memmove(f->in, f->in + f->in_pos, f->in_len - f->in_pos);
        f->in_len -= f->in_pos;
        f->in_pos = 0;
    }
    if (f->in_len + n > IN_CAP)
        return 0;
    memcpy(f->in + f->in_len, data, n);
    f->in_len += n;
    return 1;
}

size_t fil_uart_read(fil_t *f, uint8_t *buf, size_t cap)
{
    size_t n = f->out_len < cap ? f->out_len : cap;
    memcpy(buf, f->out, n);
    memmove(f->out, f->out + n, f->out_len - n);
    f->out_len -= n;
    return n;
}

void fil_set_imu(fil_t *f, int i, const uint8_t *regs14) { periph_set_sample(&f->per, i, regs14); }
int fil_imu_reg(const fil_t *f, int i, int reg) { return f->per.imu[i & 1].regs[reg & 0x7F]; }
void fil_set_imu_reg(fil_t *f, int i, int reg, int value)
{
    f->per.imu[i & 1].regs[reg & 0x7F] = (uint8_t)value;
}
/* present 0: a dead IMU; nack_next: the next n address phases are not acknowledged. */
void fil_imu_fault(fil_t *f, int i, int present, uint32_t nack_next)
{
    f->per.imu[i & 1].present = (uint8_t)present;
    f->per.imu[i & 1].nack_next = nack_next;
}
uint32_t fil_imu_reads(const fil_t *f, int i) { return f->per.imu[i & 1].reads; }
void fil_encoder_to(fil_t *f, int32_t target, uint64_t span)
{
    periph_encoder_to(&f->per, target, span);
}
void fil_encoder_noise(fil_t *f, uint32_t pulses, uint64_t span)
{
    periph_encoder_noise(&f->per, pulses, span);
}
uint32_t fil_encoder_noise_pulses(const fil_t *f) { return f->per.noise_pulses; }
int32_t fil_encoder_pos(const fil_t *f) { return f->per.enc_pos; }
void fil_sda_stuck(fil_t *f, int stuck, uint32_t release_after)
{
    periph_sda_stuck(&f->per, stuck, release_after);
}
uint32_t fil_scl_clocks(const fil_t *f) { return f->per.scl_clocks; }
void fil_motor(const fil_t *f, int *duty, int *dir, double *hz)
{
    periph_motor(&f->per, duty, dir, hz);
}
void fil_watch(fil_t *f, int data_addr) { f->watch = data_addr; }

/* A reset of the MCU (power cycle): RAM and registers start over, the EEPROM keeps its bytes
 * (simavr's reset leaves the EEPROM alone). */
void fil_reset(fil_t *f)
{
    avr_reset(f->avr);
    periph_pins_after_reset(&f->per); /* the reset cleared the pin registers: drive them again */
    f->xoff = 1;
    f->in_len = f->in_pos = 0;
}

/* One EEPROM byte (0 ... 1023): read (value < 0) or write; returns the byte (-1: bad address). */
int fil_eeprom(fil_t *f, int addr, int value)
{
    if (addr < 0 || addr > 1023)
        return -1;
    uint8_t v = (uint8_t)value;
    avr_eeprom_desc_t d = {.ee = &v, .offset = (uint16_t)addr, .size = 1};
    /* (simavr's avr_ioctl returns the last module's answer, -1, even when the EEPROM served) */
    (void)avr_ioctl(f->avr, value >= 0 ? AVR_IOCTL_EEPROM_SET : AVR_IOCTL_EEPROM_GET, &d);
    return v;
}
int fil_peek(const fil_t *f, int data_addr) { return f->avr->data[data_addr]; }
void fil_profile(fil_t *f, int slot, uint32_t lo, uint32_t hi)
{
    f->prof_lo[slot] = lo;
    f->prof_hi[slot] = hi;
    f->prof_cycles[slot] = f->prof_entries[slot] = 0;
}
void fil_profile_get(const fil_t *f, int slot, uint64_t *cycles, uint64_t *entries)
{
    *cycles = f->prof_cycles[slot];
    *entries = f->prof_entries[slot];
}
