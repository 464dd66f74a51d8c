#include "peripherals.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "avr_ioport.h"
#include "avr_twi.h"
#include "sim_cycle_timers.h"

/* ATmega328P data-space addresses */
#define R_DDRC 0x27
#define R_PORTB 0x25
#define R_TCCR2A 0xB0
#define R_TCCR2B 0xB1
#define R_OCR2A 0xB3

static void imu_reset(imu_model_t *m, uint8_t addr)
{
    memset(m, 0, sizeof *m);
    m->addr = addr;
    m->present = 1;
    m->regs[0x6B] = 0x40; /* PWR_MGMT_1: asleep after power-up */
    m->regs[0x75] = 0x68; /* WHO_AM_I of the MPU-6050 */
}

static uint8_t imu_read(imu_model_t *m)
{
    uint8_t r = m->ptr & 0x7F;
    m->ptr++;
    if (r >= 0x3B && r <= 0x48 && (m->regs[0x6B] & 0x40))
        return 0; /* asleep: no samples */
    return m->regs[r];
}

static void imu_write(imu_model_t *m, uint8_t v)
{
    uint8_t r = m->ptr & 0x7F;
    m->ptr++;
    if (r == 0x19 || r == 0x1A || r == 0x1B || r == 0x1C || r == 0x6B)
        m->regs[r] = r == 0x6B ? (uint8_t)(v & 0x7F) : v; /* DEVICE_RESET bit not kept */
}

static void twi_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    periph_t *p = (periph_t *)param;
    avr_twi_msg_irq_t v;
    v.u.v = value;
    uint8_t msg = v.u.twi.msg;
    if (getenv("FIL_DEBUG"))
        fprintf(stderr, "twi msg %02x addr %02x data %02x @%llu\n", msg, v.u.twi.addr, v.u.twi.data, (unsigned long long)p->avr->cycle);
    if (msg & TWI_COND_STOP)
        for (int i = 0; i < 2; i++)
            p->imu[i].selected = 0;
    if (msg & TWI_COND_START) {
        uint8_t a7 = v.u.twi.addr >> 1, rd = v.u.twi.addr & 1;
        for (int i = 0; i < 2; i++) {
            imu_model_t *m = &p->imu[i];
            m->selected = 0;
            if (m->addr != a7 || !m->present || p->sda_stuck)
                continue;
            if (m->nack_next) {
                m->nack_next--;
                continue;
            }
            m->selected = rd ? 2 : 1;
            m->got_ptr = 0;
            if (rd && m->ptr == 0x3B)
                m->reads++;
            avr_raise_irq(p->twi_in, avr_twi_irq_msg(TWI_COND_ACK, v.u.twi.addr, 1));
        }
        return;
    }
    for (int i = 0; i < 2; i++) {
        imu_model_t *m = &p->imu[i];
        if (!m->selected)
            continue;
        if ((msg & TWI_COND_WRITE) && m->selected == 1) {
            avr_raise_irq(p->twi_in, avr_twi_irq_msg(TWI_COND_ACK, v.u.twi.addr, 1));
            if (!m->got_ptr) {
                m->ptr = v.u.twi.data;
                m->got_ptr = 1;
            } else {
                imu_write(m, v.u.twi.data);
            }
        }
        if ((msg & TWI_COND_READ) && m->selected == 2)
            avr_raise_irq(p->twi_in, avr_twi_irq_msg(TWI_COND_READ, v.u.twi.addr, imu_read(m)));
    }
}

/* SCL clocks while SDA is stuck: SCL is driven through DDRC5 (open drain) by twi_recover. */
static void ddrc_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    periph_t *p = (periph_t *)param;
    uint8_t d = (uint8_t)value;
    if ((p->ddrc_prev & 0x20) && !(d & 0x20) && p->sda_stuck) { /* SCL released: a clock */
        p->scl_clocks++;
        if (p->sda_release && p->scl_clocks >= p->sda_release)
            p->sda_stuck = 0;
    }
    /* a line the AVR releases is pulled up again (open drain), SDA unless a slave holds it */
    if (!(d & 0x10))
        avr_raise_irq(p->sda_pin, !p->sda_stuck);
    if ((p->ddrc_prev & 0x20) && !(d & 0x20))
        avr_raise_irq(p->scl_pin, 1);
    p->ddrc_prev = d;
}

static void set_enc_pins(periph_t *p)
{
    static const uint8_t gray[4] = {0, 1, 3, 2}; /* AB (bit 0 A) along the count */
    uint8_t s = gray[(uint32_t)p->enc_pos & 3];
    avr_raise_irq(p->enc_a, s & 1);
    avr_raise_irq(p->enc_b, (s >> 1) & 1);
}

static avr_cycle_count_t enc_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    periph_t *p = (periph_t *)param;
    if (p->enc_pos == p->enc_target)
        return 0;
    p->enc_pos += p->enc_target > p->enc_pos ? 1 : -1;
    p->enc_edges++;
    set_enc_pins(p);
    return p->enc_pos == p->enc_target ? 0 : when + p->enc_interval;
}

static void twi_status_dbg(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    periph_t *p = (periph_t *)param;
    fprintf(stderr, "twi status %02x @%llu\n", value, (unsigned long long)p->avr->cycle);
}

#define R_TWBR 0xB8
#define R_TWSR 0xB9

void periph_twi_timing(periph_t *p)
{
    avr_t *avr = p->avr;
    if (!p->twi_real_timing || !p->twi_io)
        return;
    for (avr_cycle_timer_slot_p s = avr->cycle_timers.timer; s; s = s->next) {
        if (s->param != p->twi_io || s->when == p->twi_adjusted || s->when < avr->cycle)
            continue;
        avr_cycle_timer_t fn = s->timer;
        avr_cycle_count_t d = s->when - avr->cycle;
        static const uint32_t ps4[4] = {1, 4, 16, 64};
        uint32_t bit = 16u + 2u * avr->data[R_TWBR] * ps4[avr->data[R_TWSR] & 3];
        /* simavr schedules a START and the SLA+W byte with no delay: 1 and 9 bit times */
        uint8_t next = ((avr_twi_t *)p->twi_io)->next_twstate;
        avr_cycle_count_t nd =
            d ? d * bit / 16u : (avr_cycle_count_t)((next == 0x08 || next == 0x10) ? bit : 9u * bit);
        avr_cycle_timer_cancel(avr, fn, p->twi_io);
        avr_cycle_timer_register(avr, nd, fn, p->twi_io);
        p->twi_adjusted = avr->cycle + nd;
        return;
    }
}

/*
 * Encoder noise: pulses on channel A alone (even pulses) or on both channels at once (odd
 * pulses: a spike coupled into both lines), then the lines return to the encoder's state.
 * Two in four last NOISE_SHORT cycles (gone before the firmware's interrupt reads the pins),
 * two NOISE_LONG (it reads them in the pulse).
 */
#define NOISE_SHORT 24
#define NOISE_LONG 200
#define NOISE_WIDTH NOISE_LONG

static avr_cycle_count_t noise_end(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    set_enc_pins((periph_t *)param);
    return 0;
}

static avr_cycle_count_t noise_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    periph_t *p = (periph_t *)param;
    if (!p->noise_left)
        return 0;
    p->noise_left--;
    p->noise_pulses++;
    static const uint8_t gray[4] = {0, 1, 3, 2};
    uint8_t s = gray[(uint32_t)p->enc_pos & 3];
    avr_raise_irq(p->enc_a, !(s & 1));
    if (p->noise_pulses & 1)
        avr_raise_irq(p->enc_b, !((s >> 1) & 1));
    avr_cycle_timer_register(avr, (p->noise_pulses & 2) ? NOISE_LONG : NOISE_SHORT, noise_end, p);
    return p->noise_left ? when + p->noise_interval : 0;
}

void periph_encoder_noise(periph_t *p, uint32_t pulses, avr_cycle_count_t span)
{
    avr_cycle_timer_cancel(p->avr, noise_timer, p);
    p->noise_left = pulses;
    if (!pulses)
        return;
    p->noise_interval = span / (pulses + 1);
    if (p->noise_interval <= NOISE_WIDTH)
        p->noise_interval = NOISE_WIDTH + 1;
    avr_cycle_timer_register(p->avr, p->noise_interval + p->noise_interval / 3, noise_timer, p);
}

void periph_init(periph_t *p, avr_t *avr)
{
    memset(p, 0, sizeof *p);
    p->avr = avr;
    imu_reset(&p->imu[0], 0x68);
    imu_reset(&p->imu[1], 0x69);
    p->twi_in = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT);
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (io->kind && strcmp(io->kind, "twi") == 0)
            p->twi_io = io;
    p->twi_real_timing = 1;
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
                            twi_hook, p);
    if (getenv("FIL_DEBUG"))
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_STATUS),
                                twi_status_dbg, p);
    p->sda_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), 4);
    avr_raise_irq(p->sda_pin, 1); /* the pull-ups: both lines idle high */
    p->scl_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), 5);
    avr_raise_irq(p->scl_pin, 1);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'),
                                          IOPORT_IRQ_DIRECTION_ALL),
                            ddrc_hook, p);
    p->enc_a = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
    p->enc_b = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 3);
    set_enc_pins(p);
}

void periph_pins_after_reset(periph_t *p)
{
    /* simavr drops a raise of an IRQ to the value it holds: go through the other level */
    static const uint8_t gray[4] = {0, 1, 3, 2};
    uint8_t s = gray[(uint32_t)p->enc_pos & 3];
    p->sda_stuck = 0;
    p->ddrc_prev = 0;
    avr_raise_irq(p->sda_pin, 0);
    avr_raise_irq(p->sda_pin, 1);
    avr_raise_irq(p->scl_pin, 0);
    avr_raise_irq(p->scl_pin, 1);
    avr_raise_irq(p->enc_a, !(s & 1));
    avr_raise_irq(p->enc_b, !((s >> 1) & 1));
    set_enc_pins(p);
}

void periph_set_sample(periph_t *p, int i, const uint8_t regs14[14])
{
    memcpy(&p->imu[i].regs[0x3B], regs14, 14);
}

void periph_encoder_to(periph_t *p, int32_t target, avr_cycle_count_t span)
{
    avr_cycle_timer_cancel(p->avr, enc_timer, p);
    p->enc_target = target;
    int64_t n = (int64_t)target - p->enc_pos;
    if (n < 0)
        n = -n;
    if (n == 0)
        return;
    p->enc_interval = span / (avr_cycle_count_t)(n + 1);
    if (p->enc_interval < 1)
        p->enc_interval = 1;
    avr_cycle_timer_register(p->avr, p->enc_interval, enc_timer, p);
}

void periph_sda_stuck(periph_t *p, int stuck, uint32_t release_after)
{
    p->sda_stuck = stuck;
    p->sda_release = release_after;
    p->scl_clocks = 0;
    avr_raise_irq(p->sda_pin, stuck ? 0 : 1);
}

void periph_motor(const periph_t *p, int *duty, int *dir, double *pwm_hz)
{
    const uint8_t *d = p->avr->data;
    uint8_t a = d[R_TCCR2A], b = d[R_TCCR2B];
    static const int presc[8] = {0, 1, 8, 32, 64, 128, 256, 1024};
    int ps = presc[b & 7];
    int connected = (a & 0xC0) == 0x80; /* COM2A = 2: non-inverting */
    *duty = connected && ps ? d[R_OCR2A] : 0;
    *dir = (d[R_PORTB] >> 4) & 1;
    int wgm = (a & 3) | ((b >> 1) & 4);
    double top = 256.0;
    if (!ps)
        *pwm_hz = 0.0;
    else if (wgm == 1)
        *pwm_hz = (double)p->avr->frequency / (ps * 510.0); /* phase correct */
    else
        *pwm_hz = (double)p->avr->frequency / (ps * top);
}
