/* flash_harness: the real Arduino MEGA 2560 stk500v2 bootloader running in simavr, UART0 on a
 * pty, so that the real avrdude (-c wiring -p m2560) can flash a HEX into the simulated chip.
 *
 * Part of quadgen's host tests (tests/test_host_flash.py); build: make -C pil -f Makefile.flash
 *
 *   flash_harness BOOTLOADER.hex [--link PATH] [--dump FLASH.bin] [--max-seconds S] [--speed X]
 *                 [--watch-pc ADDR]
 *
 * - atmega2560 at 16 MHz, flash erased (0xFF), the bootloader HEX loaded at its own address
 *   (0x3E000 for Debian's stk500boot_v2_mega2560.hex) and the PC (and reset PC) set there: the
 *   BOOTRST fuse programmed, as on a real board.
 * - UART0 <-> pty via pil/qg_uart_pty.c (the PIL harness's bridge). The slave path is printed
 *   on stdout as "pty /dev/pts/N" (and symlinked to --link PATH if given).
 * - Runs until SIGTERM/SIGINT or --max-seconds of wall time, then writes the whole simulated
 *   flash (256 KiB) to --dump and prints "exit cycles=... app_entries=..." on stderr.
 * - --speed X paces simulated time to at most X times real time (default 4; 0 = unpaced), so
 *   an idle bootloader does not burn a whole core.
 * - --watch-pc ADDR (byte address, e.g. the application's main from avr-nm): "pc reached" is
 *   printed on stderr the first time the PC gets there.
 * - When the PC leaves the boot section for the first time after the application area was
 *   written, "app started" is printed on stderr.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "sim_avr.h"
#include "sim_core.h"
#include "sim_hex.h"
#include "avr_uart.h"
#include "qg_uart_pty.h"

static volatile sig_atomic_t stop_flag = 0;
static void on_signal(int s) { (void)s; stop_flag = 1; }

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int app_written(const avr_t *avr, uint32_t boot)
{
    for (uint32_t i = 0; i < boot; i += 2)
        if (avr->flash[i] != 0xFF || avr->flash[i + 1] != 0xFF)
            return 1;
    return 0;
}

int main(int argc, char **argv)
{
    const char *boot_hex = NULL, *link = NULL, *dump = NULL;
    double max_s = 60.0, speed = 4.0;
    uint32_t watch_pc = 0xFFFFFFFF;  /* byte address, e.g. the application's main() */
    int watch_hit = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--link") && i + 1 < argc) link = argv[++i];
        else if (!strcmp(argv[i], "--dump") && i + 1 < argc) dump = argv[++i];
        else if (!strcmp(argv[i], "--max-seconds") && i + 1 < argc) max_s = atof(argv[++i]);
        else if (!strcmp(argv[i], "--speed") && i + 1 < argc) speed = atof(argv[++i]);
        else if (!strcmp(argv[i], "--watch-pc") && i + 1 < argc) watch_pc = (uint32_t)strtoul(argv[++i], NULL, 0);
        else if (argv[i][0] != '-' && !boot_hex) boot_hex = argv[i];
        else { fprintf(stderr, "flash_harness: unknown argument %s\n", argv[i]); return 2; }
    }
    if (!boot_hex) {
        fprintf(stderr, "usage: flash_harness BOOTLOADER.hex [--link PATH] [--dump FLASH.bin] "
                        "[--max-seconds S] [--speed X]\n");
        return 2;
    }

    avr_t *avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) { fprintf(stderr, "flash_harness: simavr has no atmega2560\n"); return 1; }
    avr_init(avr);
    avr->frequency = 16000000;
    memset(avr->flash, 0xFF, avr->flashend + 1);

    ihex_chunk_p chunks = NULL;
    int n = read_ihex_chunks(boot_hex, &chunks);
    if (n <= 0) { fprintf(stderr, "flash_harness: cannot read %s\n", boot_hex); return 1; }
    uint32_t boot = 0xFFFFFFFF;
    for (int i = 0; i < n; i++) {
        if (chunks[i].baseaddr + chunks[i].size > avr->flashend + 1) {
            fprintf(stderr, "flash_harness: %s chunk at 0x%x does not fit\n", boot_hex, chunks[i].baseaddr);
            return 1;
        }
        memcpy(avr->flash + chunks[i].baseaddr, chunks[i].data, chunks[i].size);
        if (chunks[i].baseaddr < boot) boot = chunks[i].baseaddr;
    }
    free_ihex_chunks(chunks);
    /* BOOTRST programmed: reset vector = start of the boot section */
    avr->reset_pc = boot;
    avr->pc = boot;
    avr->codeend = avr->flashend;
    fprintf(stderr, "flash_harness: bootloader %s at 0x%05x\n", boot_hex, boot);

    qg_uart_pty_t u;
    if (qg_uart_pty_init(&u, avr, '0', link) != 0) return 1;
    /* simavr usleep()s on every poll of an empty RX flag (AVR_UART_FLAG_POLL_SLEEP): the
     * bootloader polls UCSR0A in a tight loop, which then runs at well under 1 MHz and misses
     * avrdude's timeouts. Turn it off; --speed paces instead. */
    uint32_t uflags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &uflags);
    uflags &= ~AVR_UART_FLAG_POLL_SLEEP;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &uflags);
    printf("pty %s\n", u.slave_path);
    fflush(stdout);

    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);

    double t0 = now_s();
    int app_started = 0;
    unsigned long app_entries = 0;
    int in_app = 0;
    int state = cpu_Running;
    uint64_t next_check = 0;
    uint32_t prev_pc = avr->pc;
    const int trace = getenv("QG_FLASH_TRACE") != NULL;
    while (!stop_flag) {
        prev_pc = avr->pc;
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) break;
        /* only once the code there is written: before that, erased flash (0xFFFF, a skip
         * instruction) runs through every address back to the bootloader */
        if (avr->pc == watch_pc && !watch_hit && (avr->flash[watch_pc] != 0xFF || avr->flash[watch_pc + 1] != 0xFF)) {
            watch_hit = 1;
            fprintf(stderr, "flash_harness: pc reached 0x%05x at cycle %llu\n", watch_pc, (unsigned long long)avr->cycle);
        }
        int now_in_app = avr->pc < boot;
        if (now_in_app && !in_app) {
            app_entries++;
            if (trace)
                fprintf(stderr, "flash_harness: enter app pc=0x%05x from 0x%05x cycle %llu\n", avr->pc, prev_pc,
                        (unsigned long long)avr->cycle);
            if (!app_started && app_written(avr, boot)) {
                app_started = 1;
                fprintf(stderr, "flash_harness: app started at cycle %llu\n", (unsigned long long)avr->cycle);
            }
        }
        in_app = now_in_app;
        if (avr->cycle >= next_check) {
            next_check = avr->cycle + 16000; /* every simulated ms */
            if (trace && (avr->cycle / 16000) % 500 == 0)
                fprintf(stderr, "flash_harness: cycle %llu pc=0x%05x rx=%llu tx=%llu rx_dropped=%llu\n",
                        (unsigned long long)avr->cycle, avr->pc, (unsigned long long)u.rx_bytes,
                        (unsigned long long)u.tx_bytes, (unsigned long long)u.rx_dropped);
            double real = now_s() - t0;
            if (real > max_s) { fprintf(stderr, "flash_harness: --max-seconds reached\n"); break; }
            if (speed > 0) {
                double sim = (double)avr->cycle / avr->frequency;
                double ahead = sim / speed - real;
                if (ahead > 0.002) usleep((useconds_t)(ahead * 1e6));
            }
        }
    }
    qg_uart_pty_pump(&u);
    if (dump) {
        FILE *f = fopen(dump, "wb");
        if (!f || fwrite(avr->flash, 1, avr->flashend + 1, f) != avr->flashend + 1) {
            fprintf(stderr, "flash_harness: cannot write %s: %s\n", dump, strerror(errno));
            return 1;
        }
        fclose(f);
    }
    fprintf(stderr, "flash_harness: exit state=%d cycles=%llu app_entries=%lu app_started=%d pc=0x%05x\n", state,
            (unsigned long long)avr->cycle, app_entries, app_started, avr->pc);
    qg_uart_pty_close(&u);
    return state == cpu_Crashed ? 1 : 0;
}
