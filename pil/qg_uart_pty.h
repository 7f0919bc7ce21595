/* qg_uart_pty: bridge one simavr UART to a Linux pseudo-terminal, without threads.
 *
 * Part of quadgen's PIL harness (pil/); also reused by the host tools (the stk500v2
 * bootloader in simavr). The simulated chip's UART TX bytes go to the pty master (and to an
 * optional raw capture file); bytes a host writes to the pty slave are fed into the UART RX
 * at most one simavr FIFO's worth at a time (UART XON/XOFF IRQs are honoured), polled from a
 * cycle timer so the bridge works with any avr_run() loop, lock-step or free-running.
 *
 * Usage:
 *   qg_uart_pty_t u;
 *   if (qg_uart_pty_init(&u, avr, '0', "/tmp/board.pty") != 0) ...;   // link path may be NULL
 *   printf("%s\n", u.slave_path);                                     // e.g. /dev/pts/7
 *   ... avr_run() loop ...
 *   qg_uart_pty_close(&u);
 * Extra calls: qg_uart_pty_inject() (bytes into RX as if received, e.g. a garbage flood),
 * qg_uart_pty_set_capture() (append every TX byte to a file).
 */
#ifndef QG_UART_PTY_H
#define QG_UART_PTY_H

#include <stddef.h>
#include <stdint.h>
#include "sim_avr.h"
#include "sim_irq.h"
#include "sim_io.h"

#define QG_UART_PTY_BUF 4096

typedef struct qg_uart_pty_t {
    avr_t *avr;
    int master_fd;            /* non-blocking pty master */
    int slave_fd;             /* kept open so the master never sees EIO/hangup */
    char slave_path[128];
    char link_path[256];      /* symlink to slave_path, removed at close ("" if none) */
    int capture_fd;           /* raw TX capture, -1 if none */
    avr_irq_t *irq;           /* our IRQs: [0] byte from chip, [1] xon, [2] xoff */
    avr_irq_t *uart_in;       /* chip's UART_IRQ_INPUT */
    int xon;                  /* chip RX FIFO accepts bytes */
    uint32_t poll_cycles;     /* cycle-timer period of the RX poll */
    /* bytes waiting to go into the chip's RX (from the pty or injected) */
    uint8_t rx[QG_UART_PTY_BUF];
    size_t rx_head, rx_len;
    /* bytes from the chip not yet written to the pty (host not reading fast enough) */
    uint8_t tx[QG_UART_PTY_BUF];
    size_t tx_len;
    uint64_t tx_bytes, rx_bytes, tx_dropped, rx_dropped;
    uint64_t rx_delivered;    /* bytes handed to the chip's UART (which drops them while its receiver is off) */
    /* a flood of random bytes still to come, refilled as the chip drains the queue: the wire
       full at the chip's baud rate for as long as it lasts, the host's bytes in between */
    uint64_t flood_left, flood_state;
    /* opens of the slave by other programs (inotify IN_OPEN on slave_path): what a serial port's
       open does to DTR. -1: not watched. */
    int open_watch_fd;
    uint64_t opens;           /* counted by the pump; the owner reads and acts on it */
    char uart_name;
    avr_io_t reset_io;        /* a pseudo peripheral whose reset() re-arms us */
} qg_uart_pty_t;

/* Create the pty (raw mode), hook UART `uart_name` ('0'..'3'), turn off simavr's stdio echo.
 * Returns 0 or -1 (errno set, message on stderr). */
int qg_uart_pty_init(qg_uart_pty_t *u, avr_t *avr, char uart_name, const char *link_path);
/* Append every TX byte to `path` (truncated). Returns 0 or -1. */
int qg_uart_pty_set_capture(qg_uart_pty_t *u, const char *path);
/* Queue bytes for the chip's RX as if they came down the wire. Returns bytes queued. */
size_t qg_uart_pty_inject(qg_uart_pty_t *u, const uint8_t *data, size_t n);
/* Queue n random bytes (xorshift from seed), fed as the chip takes them. */
void qg_uart_pty_flood(qg_uart_pty_t *u, uint64_t n, uint64_t seed);
/* Count every later open of the slave path by any program in u->opens (inotify: see the .c).
 * Returns 0 or -1. */
int qg_uart_pty_watch_opens(qg_uart_pty_t *u);
/* Move pending bytes both ways now (also done by the cycle timer). */
void qg_uart_pty_pump(qg_uart_pty_t *u);
/* call after avr_reset(): re-arms the RX poll timer and the no-echo flag (simavr clears
 * cycle timers on reset); qg_uart_pty_init also registers this as a reset hook itself */
void qg_uart_pty_chip_reset(qg_uart_pty_t *u);
void qg_uart_pty_close(qg_uart_pty_t *u);

#endif
