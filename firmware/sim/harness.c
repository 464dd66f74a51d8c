/*
 * poise-simavr: run the poise firmware on a simulated ATmega328P (libsimavr) with its UART0
 * bridged to this process's stdin/stdout, byte for byte (binary; see ../PROTOCOL.md).
 *
 *   poise-simavr [--mcu NAME] [--freq HZ] [--cycles] [--quiet] [--idle-realtime] firmware.elf
 *
 * Bytes read from stdin go into the simulated UART's receive FIFO (respecting its XON/XOFF
 * flow control, so none is dropped); every byte the firmware writes to UDR0 goes to stdout.
 * The simulation advances only while the firmware has work: when the CPU sleeps (the firmware
 * sleeps while it waits for a byte), the receive FIFO is empty and no input is pending, the
 * harness blocks on stdin. On end of input it lets the firmware finish, flushes stdout and
 * exits 0; with --cycles it prints the total simulated cycles (and time) on stderr.
 * With --idle-realtime, time also passes while the firmware is idle and no input comes: every
 * millisecond of wall time without input advances the simulation by a millisecond (as on a
 * real board), so timeouts in the firmware (its link watchdog) can fire; the default keeps
 * simulated time frozen while idle, so runs are deterministic.
 * simavr's own messages go to stderr, never to stdout.
 */
#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_io.h"
#include "sim_irq.h"

#define IN_CAP 4096
#define OUT_CAP 4096

static int out_fd = -1;
static uint8_t in_buf[IN_CAP];
static size_t in_len, in_pos;
static uint8_t out_buf[OUT_CAP];
static size_t out_len;
static int xoff = 1; /* wait for the first XON: bytes sent before RXEN is set are dropped */
static int quiet;
static int idle_realtime;

/* A one-shot cycle timer: it only bounds how far a sleeping CPU jumps ahead. */
static avr_cycle_count_t idle_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    return 0;
}

static void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("poise-simavr: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(2);
}

static void flush_out(void)
{
    size_t off = 0;
    while (off < out_len) {
        ssize_t n = write(out_fd, out_buf + off, out_len - off);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            if (errno == EPIPE)
                exit(0); /* the host went away */
            die("write to stdout failed: %s", strerror(errno));
        }
        off += (size_t)n;
    }
    out_len = 0;
}

static void uart_out_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (out_len == OUT_CAP)
        flush_out();
    out_buf[out_len++] = (uint8_t)value;
}

static void uart_xon_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    xoff = 0;
}

static void uart_xoff_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (value)
        xoff = 1;
}

static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long; /* run as fast as possible: never wait in real time */
}

static void quiet_logger(avr_t *avr, const int level, const char *fmt, va_list ap)
{
    if (quiet && level > LOG_ERROR)
        return;
    if (avr && level > avr->log)
        return;
    vfprintf(stderr, fmt, ap);
}

static avr_uart_t *find_uart(avr_t *avr, char name)
{
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (io->kind && strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == name)
            return (avr_uart_t *)io;
    return NULL;
}

static int fifo_empty(const avr_uart_t *u) { return u->input.read == u->input.write; }

/* Read what stdin has (waiting up to timeout_ms, -1 forever); 0 at end of input. */
static int read_input(int timeout_ms)
{
    struct pollfd pfd = {.fd = STDIN_FILENO, .events = POLLIN};
    int r = poll(&pfd, 1, timeout_ms);
    if (r < 0) {
        if (errno == EINTR)
            return 1;
        die("poll on stdin failed: %s", strerror(errno));
    }
    if (r == 0)
        return 1;
    ssize_t n = read(STDIN_FILENO, in_buf, IN_CAP);
    if (n < 0) {
        if (errno == EINTR || errno == EAGAIN)
            return 1;
        die("read from stdin failed: %s", strerror(errno));
    }
    if (n == 0)
        return 0;
    in_len = (size_t)n;
    in_pos = 0;
    return 1;
}

static void usage(void)
{
    fputs("usage: poise-simavr [--mcu NAME] [--freq HZ] [--cycles] [--quiet] [--idle-realtime] "
          "firmware.elf\n",
          stderr);
    exit(2);
}

int main(int argc, char **argv)
{
    const char *mcu = "atmega328p";
    unsigned long freq = 16000000UL;
    const char *elf = NULL;
    int report_cycles = 0;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--mcu") == 0 && i + 1 < argc)
            mcu = argv[++i];
        else if (strcmp(argv[i], "--freq") == 0 && i + 1 < argc)
            freq = strtoul(argv[++i], NULL, 10);
        else if (strcmp(argv[i], "--cycles") == 0)
            report_cycles = 1;
        else if (strcmp(argv[i], "--quiet") == 0)
            quiet = 1;
        else if (strcmp(argv[i], "--idle-realtime") == 0)
            idle_realtime = 1;
        else if (argv[i][0] == '-')
            usage();
        else
            elf = argv[i];
    }
    if (!elf || freq == 0)
        usage();

    /* Keep the real stdout for the UART only; anything else printed goes to stderr. */
    out_fd = dup(STDOUT_FILENO);
    if (out_fd < 0 || dup2(STDERR_FILENO, STDOUT_FILENO) < 0)
        die("cannot redirect stdout: %s", strerror(errno));
    signal(SIGPIPE, SIG_IGN);
    avr_global_logger_set(quiet_logger);

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0)
        die("cannot read firmware %s", elf);
    avr_t *avr = avr_make_mcu_by_name(mcu);
    if (!avr)
        die("unknown MCU %s", mcu);
    avr_init(avr);
    avr->log = quiet ? LOG_ERROR : LOG_WARNING;
    fw.frequency = (uint32_t)freq;
    avr_load_firmware(avr, &fw);
    avr->frequency = (uint32_t)freq;
    avr->sleep = no_sleep;

    /* the I2C lines idle high (the pull-ups of a board with an empty bus: an IMU access gets
     * a NACK; firmware-in-the-loop with IMU models is libpoise-fil, sim/fil.c) */
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), 4), 1);
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), 5), 1);

    avr_uart_t *uart = find_uart(avr, '0');
    if (!uart)
        die("MCU %s has no UART0", mcu);
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_t *in_irq = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            uart_xon_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            uart_xoff_cb, NULL);

    int eof = 0;
    for (;;) {
        while (!xoff && in_pos < in_len)
            avr_raise_irq(in_irq, in_buf[in_pos++]);
        if (avr->state == cpu_Sleeping && in_pos == in_len && !eof) {
            /* nothing left to give: block only if the firmware is idle too */
            int idle = fifo_empty(uart);
            if (idle)
                flush_out();
            if (!read_input(idle ? (idle_realtime ? 1 : -1) : 0))
                eof = 1;
            else if (idle && idle_realtime && in_pos == in_len) {
                /* 1 ms of wall time without input: let 1 ms of simulated time pass */
                avr_cycle_count_t ms = avr->frequency / 1000;
                avr_cycle_count_t target = avr->cycle + ms;
                avr_cycle_timer_register(avr, ms, idle_tick, NULL);
                while (avr->cycle < target && avr->state == cpu_Sleeping && in_pos == in_len) {
                    int st = avr_run(avr);
                    if (st == cpu_Done || st == cpu_Crashed)
                        break;
                }
                avr_cycle_timer_cancel(avr, idle_tick, NULL);
                continue;
            }
        }
        if (eof && in_pos == in_len && avr->state == cpu_Sleeping && fifo_empty(uart))
            break;
        int st = avr_run(avr);
        if (st == cpu_Done || st == cpu_Crashed) {
            flush_out();
            fprintf(stderr, "poise-simavr: firmware %s at cycle %llu\n",
                    st == cpu_Done ? "stopped" : "crashed", (unsigned long long)avr->cycle);
            return 1;
        }
    }
    flush_out();
    if (report_cycles)
        fprintf(stderr, "poise-simavr: %llu cycles, %.9f s simulated at %lu Hz\n",
                (unsigned long long)avr->cycle, (double)avr->cycle / (double)freq, freq);
    return 0;
}
