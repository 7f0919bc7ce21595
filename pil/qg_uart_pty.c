/* qg_uart_pty: simavr UART <-> pty bridge. See qg_uart_pty.h. */
#define _GNU_SOURCE
#include "qg_uart_pty.h"

#include <errno.h>
#include <stddef.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <sys/inotify.h>
#include <unistd.h>

#include "avr_uart.h"
#include "sim_io.h"

static void set_uart_flags(qg_uart_pty_t *u);
static void reset_hook(avr_io_t *io);

enum { QG_IRQ_BYTE_OUT = 0, QG_IRQ_XON, QG_IRQ_XOFF, QG_IRQ_COUNT };

static const char *irq_names[QG_IRQ_COUNT] = {
    [QG_IRQ_BYTE_OUT] = "8<qg_uart_pty.out",
    [QG_IRQ_XON] = "8<qg_uart_pty.xon",
    [QG_IRQ_XOFF] = "8<qg_uart_pty.xoff",
};

static void flush_tx(qg_uart_pty_t *u)
{
    while (u->tx_len > 0) {
        ssize_t w = write(u->master_fd, u->tx, u->tx_len);
        if (w <= 0)
            break;
        memmove(u->tx, u->tx + w, u->tx_len - (size_t)w);
        u->tx_len -= (size_t)w;
    }
}

/* The flood keeps at most 64 bytes queued ahead (the RX poll runs every ~22 us, a byte takes 93):
   the wire stays full, and the host's bytes from the pty go in between, ~20 ms behind at most
   (this queue and the chip's 64-byte FIFO), as a host's frames would on a noisy line. */
static void refill_flood(qg_uart_pty_t *u)
{
    uint8_t buf[64];
    while (u->flood_left > 0 && u->rx_len < sizeof buf) {
        size_t k = u->flood_left > sizeof buf ? sizeof buf : (size_t)u->flood_left;
        for (size_t i = 0; i < k; i++) {
            uint64_t s = u->flood_state;
            s ^= s << 13; s ^= s >> 7; s ^= s << 17;
            u->flood_state = s;
            buf[i] = (uint8_t)s;
        }
        qg_uart_pty_inject(u, buf, k);
        u->flood_left -= k;
    }
}

void qg_uart_pty_flood(qg_uart_pty_t *u, uint64_t n, uint64_t seed)
{
    u->flood_left = n;
    u->flood_state = seed ? seed : 1;
    refill_flood(u);
}

static void feed_rx(qg_uart_pty_t *u)
{
    refill_flood(u);
    /* refill from the pty if there is room */
    if (u->rx_len < QG_UART_PTY_BUF / 2) {
        uint8_t tmp[QG_UART_PTY_BUF / 2];
        ssize_t r = read(u->master_fd, tmp, sizeof tmp - 0);
        if (r > 0) {
            u->rx_bytes += (uint64_t)r;
            qg_uart_pty_inject(u, tmp, (size_t)r);
        }
    }
    /* push into the chip while its FIFO accepts (XOFF arrives synchronously) */
    while (u->xon && u->rx_len > 0) {
        uint8_t b = u->rx[u->rx_head];
        u->rx_head = (u->rx_head + 1) % QG_UART_PTY_BUF;
        u->rx_len--;
        u->rx_delivered++;
        avr_raise_irq(u->uart_in, b);
    }
}

/* A pty has no modem lines, so DTR cannot be read; what a host's open() does to the real board
   (Linux raises DTR on every open of a serial port, and the MEGA's USB chip turns that edge into a
   reset) is seen here as the open itself: inotify reports IN_OPEN on the slave's device node for
   every open through that path (or a symlink to it), by any process, while this bridge keeps its
   own slave fd open (so the master never hangs up). Limits: an fd inherited or passed from a
   process that opened the pty earlier is not a new open (as it raises no DTR edge on a real port
   either); a program that opens the port with DTR held low (where its platform allows) still
   counts as an open. */
int qg_uart_pty_watch_opens(qg_uart_pty_t *u)
{
    u->open_watch_fd = inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
    if (u->open_watch_fd < 0 || inotify_add_watch(u->open_watch_fd, u->slave_path, IN_OPEN) < 0) {
        fprintf(stderr, "qg_uart_pty: cannot watch %s for opens: %s\n", u->slave_path, strerror(errno));
        return -1;
    }
    return 0;
}

static void count_opens(qg_uart_pty_t *u)
{
    char buf[4096] __attribute__((aligned(__alignof__(struct inotify_event))));
    if (u->open_watch_fd < 0)
        return;
    for (;;) {
        ssize_t r = read(u->open_watch_fd, buf, sizeof buf);
        if (r <= 0)
            return;
        for (char *p = buf; p < buf + r;) {
            const struct inotify_event *e = (const struct inotify_event *)p;
            if (e->mask & IN_OPEN)
                u->opens++;
            p += sizeof *e + e->len;
        }
    }
}

void qg_uart_pty_pump(qg_uart_pty_t *u)
{
    count_opens(u);
    flush_tx(u);
    feed_rx(u);
}

static avr_cycle_count_t poll_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    qg_uart_pty_t *u = (qg_uart_pty_t *)param;
    (void)avr;
    qg_uart_pty_pump(u);
    return when + u->poll_cycles;
}

static void byte_out_hook(avr_irq_t *irq, uint32_t value, void *param)
{
    qg_uart_pty_t *u = (qg_uart_pty_t *)param;
    uint8_t b = (uint8_t)value;
    (void)irq;
    u->tx_bytes++;
    if (u->capture_fd >= 0) {
        if (write(u->capture_fd, &b, 1) != 1) { /* capture is best effort */ }
    }
    if (u->tx_len == QG_UART_PTY_BUF)
        flush_tx(u);
    if (u->tx_len < QG_UART_PTY_BUF)
        u->tx[u->tx_len++] = b;
    else
        u->tx_dropped++;   /* nobody reads the pty: a real USB bridge drops too */
    if (u->tx_len >= 64)
        flush_tx(u);
}

static void xon_hook(avr_irq_t *irq, uint32_t value, void *param)
{
    qg_uart_pty_t *u = (qg_uart_pty_t *)param;
    (void)irq; (void)value;
    u->xon = 1;
}

static void xoff_hook(avr_irq_t *irq, uint32_t value, void *param)
{
    qg_uart_pty_t *u = (qg_uart_pty_t *)param;
    (void)irq; (void)value;
    u->xon = 0;
}

size_t qg_uart_pty_inject(qg_uart_pty_t *u, const uint8_t *data, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (u->rx_len == QG_UART_PTY_BUF) {
            u->rx_dropped += n - i;
            break;
        }
        u->rx[(u->rx_head + u->rx_len) % QG_UART_PTY_BUF] = data[i];
        u->rx_len++;
    }
    return i;
}

int qg_uart_pty_set_capture(qg_uart_pty_t *u, const char *path)
{
    if (u->capture_fd >= 0)
        close(u->capture_fd);
    u->capture_fd = open(path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (u->capture_fd < 0) {
        fprintf(stderr, "qg_uart_pty: cannot open capture %s: %s\n", path, strerror(errno));
        return -1;
    }
    return 0;
}

int qg_uart_pty_init(qg_uart_pty_t *u, avr_t *avr, char uart_name, const char *link_path)
{
    memset(u, 0, sizeof *u);
    u->avr = avr;
    u->capture_fd = -1;
    u->slave_fd = -1;
    u->open_watch_fd = -1;
    u->master_fd = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (u->master_fd < 0 || grantpt(u->master_fd) != 0 || unlockpt(u->master_fd) != 0) {
        fprintf(stderr, "qg_uart_pty: cannot create a pty: %s\n", strerror(errno));
        return -1;
    }
    if (ptsname_r(u->master_fd, u->slave_path, sizeof u->slave_path) != 0) {
        fprintf(stderr, "qg_uart_pty: ptsname: %s\n", strerror(errno));
        return -1;
    }
    u->slave_fd = open(u->slave_path, O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (u->slave_fd < 0) {
        fprintf(stderr, "qg_uart_pty: open %s: %s\n", u->slave_path, strerror(errno));
        return -1;
    }
    struct termios t;
    if (tcgetattr(u->slave_fd, &t) == 0) {
        cfmakeraw(&t);
        cfsetispeed(&t, B115200);
        cfsetospeed(&t, B115200);
        tcsetattr(u->slave_fd, TCSANOW, &t);
    }
    if (tcgetattr(u->master_fd, &t) == 0) {
        cfmakeraw(&t);
        tcsetattr(u->master_fd, TCSANOW, &t);
    }
    fcntl(u->master_fd, F_SETFL, fcntl(u->master_fd, F_GETFL) | O_NONBLOCK);
    if (link_path && *link_path) {
        snprintf(u->link_path, sizeof u->link_path, "%s", link_path);
        unlink(u->link_path);
        if (symlink(u->slave_path, u->link_path) != 0) {
            fprintf(stderr, "qg_uart_pty: symlink %s: %s\n", u->link_path, strerror(errno));
            u->link_path[0] = 0;
        }
    }

    u->uart_name = uart_name;
    set_uart_flags(u);

    u->irq = avr_alloc_irq(&avr->irq_pool, 0, QG_IRQ_COUNT, irq_names);
    avr_irq_register_notify(u->irq + QG_IRQ_BYTE_OUT, byte_out_hook, u);
    avr_irq_register_notify(u->irq + QG_IRQ_XON, xon_hook, u);
    avr_irq_register_notify(u->irq + QG_IRQ_XOFF, xoff_hook, u);
    uint32_t base = AVR_IOCTL_UART_GETIRQ(uart_name);
    avr_irq_t *src = avr_io_getirq(avr, base, UART_IRQ_OUTPUT);
    avr_irq_t *xon = avr_io_getirq(avr, base, UART_IRQ_OUT_XON);
    avr_irq_t *xoff = avr_io_getirq(avr, base, UART_IRQ_OUT_XOFF);
    u->uart_in = avr_io_getirq(avr, base, UART_IRQ_INPUT);
    if (!src || !xon || !xoff || !u->uart_in) {
        fprintf(stderr, "qg_uart_pty: chip has no UART%c\n", uart_name);
        return -1;
    }
    avr_connect_irq(src, u->irq + QG_IRQ_BYTE_OUT);
    avr_connect_irq(xon, u->irq + QG_IRQ_XON);
    avr_connect_irq(xoff, u->irq + QG_IRQ_XOFF);
    u->xon = 1;
    /* poll every ~1/4 byte time at 115200 baud */
    u->poll_cycles = avr->frequency ? avr->frequency / 46000 : 350;
    if (u->poll_cycles < 50)
        u->poll_cycles = 50;
    avr_cycle_timer_register(avr, u->poll_cycles, poll_timer, u);
    /* re-arm after every chip reset (watchdog, forced): a pseudo peripheral's reset() */
    u->reset_io.kind = "qg_uart_pty";
    u->reset_io.reset = reset_hook;
    avr_register_io(avr, &u->reset_io);
    return 0;
}

/* No console echo of the UART by simavr, and no AVR_UART_FLAG_POLL_SLEEP: with it simavr
 * usleep()s on every read of an empty RX flag, which slows polling code to well under 1 MHz
 * of simulated time per wall second (pil/flash_harness.c does the same). */
static void set_uart_flags(qg_uart_pty_t *u)
{
    uint32_t flags = 0;
    avr_ioctl(u->avr, AVR_IOCTL_UART_GET_FLAGS(u->uart_name), &flags);
    flags &= ~(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(u->avr, AVR_IOCTL_UART_SET_FLAGS(u->uart_name), &flags);
}

void qg_uart_pty_chip_reset(qg_uart_pty_t *u)
{
    avr_cycle_timer_cancel(u->avr, poll_timer, u);
    avr_cycle_timer_register(u->avr, u->poll_cycles, poll_timer, u);
    set_uart_flags(u);
    u->xon = 1;
}

static void reset_hook(avr_io_t *io)
{
    qg_uart_pty_t *u = (qg_uart_pty_t *)((char *)io - offsetof(qg_uart_pty_t, reset_io));
    qg_uart_pty_chip_reset(u);
}

void qg_uart_pty_close(qg_uart_pty_t *u)
{
    flush_tx(u);
    avr_cycle_timer_cancel(u->avr, poll_timer, u);
    if (u->link_path[0])
        unlink(u->link_path);
    if (u->capture_fd >= 0)
        close(u->capture_fd);
    if (u->slave_fd >= 0)
        close(u->slave_fd);
    if (u->open_watch_fd >= 0)
        close(u->open_watch_fd);
    if (u->master_fd >= 0)
        close(u->master_fd);
    u->master_fd = u->slave_fd = u->capture_fd = u->open_watch_fd = -1;
}
