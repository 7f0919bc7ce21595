/* qg_pil: processor-in-the-loop harness for quadgen's Arduino MEGA 2560 firmware.
 *
 * Loads an .elf into simavr as an atmega2560 at 16 MHz, attaches a simulated MPU-6050 on the
 * TWI bus (qg_mpu6050.c), bridges UART0 to a pty (qg_uart_pty.c) and measures the four ESC
 * pulse widths (Timer3 OC3A/OC3B/OC3C = D5/D2/D3 and Timer4 OC4A = D6) from the timer
 * registers. The plant lives on the Python side (quadgen.pil.driver); the two advance in lock
 * step over a line protocol on a socket/pipe fd (default 3):
 *
 *   step <us> <ax> <ay> <az> <gx> <gy> <gz>   true specific force (m/s^2) and body rates (rad/s)
 *        -> pwm <t_us> <pw1> <pw2> <pw3> <pw4> <period_us> <cpu_state>
 *   set <name> <value>      acc_noise gyro_noise acc_bias_{x,y,z} gyro_bias_{x,y,z} temp
 *                           chip <WHO_AM_I> (the MPU family member, at power-up)
 *        -> ok
 *   fault nack|sda|freeze <0|1>, fault glitch, fault whoami <v>, fault rxflood <n bytes>,
 *   fault wdreset, fault uart_slow <baud|0>        -> ok
 *   stats -> stats <key=value ...>
 *   regs -> data <hex>      the MPU-6050's 14 data registers 0x3B..0x48 as they are now
 *   eeprom peek <offset> <n> -> data <hex>      eeprom save -> ok (also done at quit)
 *   quit  -> bye
 * Any other line -> err <text>. Everything simavr prints goes to stderr.
 *
 * usage: qg_pil --elf FILE [--bootloader HEX] [--no-auto-reset] [--ctl-fd N] [--pty-file PATH]
 *               [--pty-link PATH] [--uart-capture PATH] [--seed N] [--eeprom PATH]
 *
 * --bootloader HEX: a stock board. The HEX (the MEGA's stk500v2 bootloader) goes into flash at its
 * own address beside the application, and the reset vector points at it (BOOTRST programmed, as
 * the MEGA's fuses ship): every reset, power-on, watchdog or external, runs the bootloader, which
 * starts the application when it times out (about 1 s with no byte on UART0), at once after a
 * watchdog reset, or when a programmer leaves programming mode. Without it the chip starts at
 * the application's own reset vector (an ISP-flashed chip with BOOTRST unprogrammed).
 * Auto-reset: every open of the pty by another program resets the chip (EXTRF), as the DTR edge
 * of a host's open does through the MEGA's USB chip and its 100 nF capacitor; --no-auto-reset is
 * the board with that reset disabled (the 10 uF capacitor from RESET to GND). How an open is seen:
 * qg_uart_pty_watch_opens().
 *
 * --eeprom PATH: the chip's EEPROM lives in that file, as a real board's survives a power cycle:
 * loaded before the first instruction (a missing file: a new chip, all 0xFF), saved at quit, at
 * the end of the control stream and on `eeprom save`. A reset (fault wdreset) keeps it too:
 * simavr's reset leaves the EEPROM's bytes alone. simavr stores a byte and clears EEPE at once;
 * the harness keeps EEPE set for the chip's write time after each byte (ee_write_hook()).
 */
#define _GNU_SOURCE
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_hex.h"
#include "sim_io.h"
#include "avr_eeprom.h"
#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "avr_watchdog.h"

#include "qg_mpu6050.h"
#include "qg_uart_pty.h"

#define F_CPU_HZ 16000000UL
#define EEPROM_BYTES 4096             /* atmega2560 */

/* atmega2560 data-space addresses */
#define A_MCUSR 0x54
#define MCUSR_EXTRF (1 << 1)
#define MCUSR_WDRF (1 << 3)
#define A_EECR 0x3F
#define A_EIMSK 0x3D                 /* external interrupt mask: 0x1D (0x3D) in the datasheet */
#define EECR_EEPE 0x02
#define EECR_EEMPE 0x04
#define EE_WRITE_US 3400                  /* a byte's erase + write: 26,368 cycles of the 8 MHz RC oscillator */
#define A_DDRE 0x2D
#define A_DDRH 0x101
#define A_TCCR3A 0x90
#define A_TCCR3B 0x91
#define A_ICR3 0x96
#define A_OCR3A 0x98
#define A_TCCR4A 0xA0
#define A_TCCR4B 0xA1
#define A_ICR4 0xA6
#define A_OCR4A 0xA8

static avr_t *avr;
static qg_mpu6050_t mpu;
static qg_uart_pty_t uart;
static FILE *ctl_in, *ctl_out;
static uint64_t forced_resets, external_resets;
static int auto_reset = 1;
static int ee_busy;                   /* an EEPROM byte is being written (ee_write_hook) */
static uint64_t opens_seen;
static uint32_t boot_addr;            /* 0: no bootloader */
static avr_cycle_count_t app_entry_cycle;   /* the last time the PC entered the application area */
static avr_cycle_count_t reset_cycle;       /* the last reset */
static int in_app;
static uint32_t *prof_hist;           /* PC histogram (byte address / 2), sampled every 61 cycles */
static int prof_on;
static long prof_byte_addr = -1;      /* prof on ADDR: also histogram the value of that SRAM byte */
static uint64_t prof_byte_hist[256];

static avr_cycle_count_t prof_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (!prof_on)
        return 0;
    if (prof_hist && a->pc / 2 < 128 * 1024)
        prof_hist[a->pc / 2]++;
    if (prof_byte_addr >= 0)
        prof_byte_hist[a->data[prof_byte_addr]]++;
    return when + 61;
}

static void logger(avr_t *a, const int level, const char *fmt, va_list ap)
{
    (void)a;
    if (level <= LOG_WARNING)
        vfprintf(stderr, fmt, ap);
}

static void no_sleep(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a; (void)how_long;   /* lock step: never wait for the wall clock */
}

static uint16_t rd16(uint16_t addr)
{
    return (uint16_t)(avr->data[addr] | (avr->data[addr + 1] << 8));
}

static const unsigned prescale[8] = {0, 1, 8, 64, 256, 1024, 0, 0};

/* Pulse width in us of output compare channel ch (0=A,1=B,2=C) of a 16-bit timer in fast
 * PWM with ICR as TOP (WGM 14), non-inverting; 0 if the pin is not driven by the timer. */
static double pwm_width(uint16_t tccra, uint16_t tccrb, uint16_t icr, uint16_t ocr0, int ch,
                        uint16_t ddr, int ddr_bit, double *period_us)
{
    uint8_t a = avr->data[tccra], b = avr->data[tccrb];
    unsigned ps = prescale[b & 7];
    int wgm = (a & 3) | ((b >> 1) & 0x0C);
    int com = (a >> (6 - 2 * ch)) & 3;
    if (!ps || wgm != 14 || com != 2 || !(avr->data[ddr] & (1 << ddr_bit)))
        return 0.0;
    double tick_us = ps * 1e6 / F_CPU_HZ;
    uint16_t top = rd16(icr), ocr = rd16(ocr0 + 2 * ch);
    if (period_us)
        *period_us = (top + 1) * tick_us;
    if (ocr >= top)
        return (top + 1) * tick_us;
    return (ocr + 1) * tick_us;   /* high from BOTTOM through the compare match */
}

static void reply(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfprintf(ctl_out, fmt, ap);
    va_end(ap);
    fputc('\n', ctl_out);
    fflush(ctl_out);
}

/* "data <hex>" of n bytes (n <= 256): the answer of both peeks, SRAM and EEPROM */
static void reply_hex(const uint8_t *p, unsigned long n)
{
    char out[2 * 256 + 1] = "";
    for (unsigned long i = 0; i < n; i++)
        sprintf(out + 2 * i, "%02x", p[i]);
    reply("data %s", out);
}

/* what the chip's reset does, and the flag it leaves in MCUSR */
static void chip_reset(uint8_t mcusr_flag)
{
    avr_reset(avr);                 /* the MPU model and the bridge re-arm (reset hooks) */
    ee_busy = 0;                    /* the reset cleared EECR */
    avr->data[A_MCUSR] |= mcusr_flag;
    in_app = 0;
    reset_cycle = avr->cycle;
    if (mcusr_flag == MCUSR_EXTRF)
        external_resets++;
}

static avr_watchdog_t *watchdog_module(void)
{
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (io->kind && !strcmp(io->kind, "watchdog"))
            return (avr_watchdog_t *)io;
    return NULL;
}

/* The watchdog times out now, as it does when the firmware stops feeding it. In the datasheet's
   interrupt and system reset mode (WDE and WDIE set) the first time-out runs the WDT interrupt
   (hardware clears WDIE as the vector executes) and the next one resets; the harness runs the
   interrupt (at most 1 ms of chip time for it to be taken and return) and then applies the reset at once,
   without the second period. Plain system reset mode: the reset at once. */
static void watchdog_timeout(void)
{
    avr_watchdog_t *wd = watchdog_module();
    if (wd && avr_regbit_get(avr, wd->wde) && avr_regbit_get(avr, wd->watchdog.enable)) {
        avr_raise_interrupt(avr, &wd->watchdog);
        avr_cycle_count_t until = avr->cycle + F_CPU_HZ / 1000;
        int taken = 0;                  /* simavr clears WDIE as it takes the vector (I cleared) */
        while (avr->cycle < until && !(taken && avr->sreg[S_I])) {   /* until its RETI */
            int st = avr_run(avr);
            if (st == cpu_Done || st == cpu_Crashed)
                break;
            taken = taken || !avr_regbit_get(avr, wd->watchdog.enable);
        }
    }
    chip_reset(MCUSR_WDRF);
}

/* simavr polls a pin whose INTn is in low-level mode every cycle while the pin is low, through
   a walk of every peripheral (strict level triggering: on by default and again after every
   reset), whether the interrupt is enabled or not. With ISC at its reset value (low level) that
   is the low part of every ESC pulse on PE4/PE5 (INT4/INT5): three quarters of the harness's
   time (a 15 s bench flight: 30 s of CPU with it, 8 s without). Only an enabled interrupt can
   be triggered by the polling, so it is kept on only while EIMSK enables one (the firmware
   enables none); checked at every step, after any reset. */
static void level_trigger_polling(void)
{
    uint8_t strict = avr->data[A_EIMSK] != 0;
    for (uint8_t i = 0; i < 8; i++)
        avr_extint_set_strict_lvl_trig(avr, i, strict);
}

static void do_step(char *args)
{
    double us, v[6];
    if (sscanf(args, "%lf %lf %lf %lf %lf %lf %lf", &us, &v[0], &v[1], &v[2], &v[3], &v[4], &v[5]) != 7) {
        reply("err step needs 7 numbers");
        return;
    }
    for (int i = 0; i < 3; i++) {
        mpu.true_acc[i] = v[i];
        mpu.true_gyro[i] = v[3 + i];
    }
    avr_cycle_count_t target = avr->cycle + (avr_cycle_count_t)(us * (F_CPU_HZ / 1e6) + 0.5);
    int state = avr->state;
    level_trigger_polling();
    while (avr->cycle < target) {
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed)
            break;
        if (uart.opens != opens_seen) {
            opens_seen = uart.opens;
            if (auto_reset)
                chip_reset(MCUSR_EXTRF);
        }
        if (boot_addr) {
            int now_in_app = avr->pc < boot_addr;
            if (now_in_app && !in_app)
                app_entry_cycle = avr->cycle;
            in_app = now_in_app;
        }
    }
    qg_uart_pty_pump(&uart);
    double period = 0.0, p4 = 0.0;
    double w1 = pwm_width(A_TCCR3A, A_TCCR3B, A_ICR3, A_OCR3A, 0, A_DDRE, 3, &period);
    double w2 = pwm_width(A_TCCR3A, A_TCCR3B, A_ICR3, A_OCR3A, 1, A_DDRE, 4, NULL);
    double w3 = pwm_width(A_TCCR3A, A_TCCR3B, A_ICR3, A_OCR3A, 2, A_DDRE, 5, NULL);
    double w4 = pwm_width(A_TCCR4A, A_TCCR4B, A_ICR4, A_OCR4A, 0, A_DDRH, 3, &p4);
    reply("pwm %.1f %.2f %.2f %.2f %.2f %.2f %d", avr->cycle / (F_CPU_HZ / 1e6), w1, w2, w3, w4,
          period, state);
}

static void do_set(char *args)
{
    char name[32];
    double val;
    if (sscanf(args, "%31s %lf", name, &val) != 2) {
        reply("err set needs a name and a value");
        return;
    }
    static const char *axes = "xyz";
    if (!strcmp(name, "acc_noise")) mpu.acc_noise = val;
    else if (!strcmp(name, "gyro_noise")) mpu.gyro_noise = val;
    else if (!strcmp(name, "temp")) mpu.temp_c = val;
    else if (!strcmp(name, "chip") && val >= 0 && val <= 255) qg_mpu6050_set_chip(&mpu, (uint8_t)val);
    else if (!strncmp(name, "acc_bias_", 9) && name[9] && strchr(axes, name[9]) && !name[10])
        mpu.acc_bias[strchr(axes, name[9]) - axes] = val;
    else if (!strncmp(name, "gyro_bias_", 10) && name[10] && strchr(axes, name[10]) && !name[11])
        mpu.gyro_bias[strchr(axes, name[10]) - axes] = val;
    else {
        reply("err unknown setting %s", name);
        return;
    }
    reply("ok");
}

/* UART0's io module: its cycles_per_byte is how fast the chip's transmitter drains */
static avr_uart_t *uart0_module(void)
{
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (io->kind && !strcmp(io->kind, "uart") && ((avr_uart_t *)io)->name == '0')
            return (avr_uart_t *)io;
    return NULL;
}

/* A slow link (fault uart_slow <baud>): the transmitter drains at <baud> (10 bits a byte) while the
   firmware still believes it runs at 115200, so its TX ring fills and it must drop frames without
   stalling the loop. 0 restores the firmware's own rate. A chip reset (firmware writes UBRR0 again)
   also restores it. */
static int uart_slow(long baud)
{
    static avr_cycle_count_t own;
    avr_uart_t *u = uart0_module();
    if (!u || baud < 0)
        return -1;
    if (!own)
        own = u->cycles_per_byte;
    u->cycles_per_byte = baud ? (avr_cycle_count_t)(F_CPU_HZ * 10UL / (unsigned long)baud) : own;
    return 0;
}

/* The chip's EEPROM write time. simavr writes the byte and clears EEPE within the same
   instruction; the chip keeps EEPE set for EE_WRITE_US after EEMPE-then-EEPE (the datasheet's
   timed sequence, at most 4 cycles apart). This second EECR writer, run after simavr's, sets EEPE
   again for that long, so a firmware that waits for the EEPROM is seen to wait here too. */
static avr_cycle_count_t ee_mpe_at;

static avr_cycle_count_t ee_write_done(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)when; (void)param;
    ee_busy = 0;
    a->data[A_EECR] &= (uint8_t)~EECR_EEPE;
    return 0;
}

static void ee_write_hook(avr_t *a, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)addr; (void)param;
    if (!ee_busy && (v & EECR_EEPE) && (v & EECR_EEMPE) && a->cycle - ee_mpe_at <= 4) {
        ee_busy = 1;                        /* simavr has just programmed the byte */
        avr_cycle_timer_register_usec(a, EE_WRITE_US, ee_write_done, NULL);
    } else if (v & EECR_EEMPE) {
        ee_mpe_at = a->cycle;
    }
    if (ee_busy)
        a->data[A_EECR] |= EECR_EEPE;       /* simavr cleared it: still busy */
}

/* the file's bytes into the chip's EEPROM (at most EEPROM_BYTES, from offset 0) */
static int eeprom_load(const char *path)
{
    uint8_t buf[EEPROM_BYTES + 1];
    FILE *f = fopen(path, "rb");
    if (!f)
        return errno == ENOENT ? 0 : -1;   /* none yet: the new chip's 0xFF stay */
    size_t n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    if (n > EEPROM_BYTES) {
        fprintf(stderr, "qg_pil: %s is larger than the %d-byte EEPROM\n", path, EEPROM_BYTES);
        return -1;
    }
    if (n == 0)
        return 0;
    avr_eeprom_desc_t d = {.ee = buf, .offset = 0, .size = (uint32_t)n};
    return avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d) == -2 ? -1 : 0;   /* -2: refused; success is -1 */
}

/* the whole EEPROM into the file, replaced atomically (a crash never leaves half an image) */
static int eeprom_save(const char *path)
{
    uint8_t buf[EEPROM_BYTES];
    char tmp[512];
    avr_eeprom_desc_t d = {.ee = buf, .offset = 0, .size = EEPROM_BYTES};
    if (avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &d) == -2)
        return -1;
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "wb");
    if (!f)
        return -1;
    if (fwrite(buf, 1, sizeof buf, f) != sizeof buf || fclose(f) != 0 || rename(tmp, path) != 0) {
        unlink(tmp);
        return -1;
    }
    return 0;
}

static void do_eeprom(char *args, const char *path)
{
    unsigned long off = 0, n = 0;
    if (!strcmp(args, "save")) {
        if (!path || eeprom_save(path) != 0)
            reply("err eeprom save: no --eeprom file, or it cannot be written");
        else
            reply("ok");
        return;
    }
    if (sscanf(args, "peek %lu %lu", &off, &n) != 2 || n == 0 || n > 256 || off + n > EEPROM_BYTES) {
        reply("err eeprom peek OFFSET N (N <= 256) | eeprom save");
        return;
    }
    uint8_t buf[256];
    avr_eeprom_desc_t d = {.ee = buf, .offset = (uint16_t)off, .size = (uint32_t)n};
    if (avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &d) == -2) {
        reply("err eeprom: no EEPROM module");
        return;
    }
    reply_hex(buf, n);
}

static void do_fault(char *args)
{
    char name[32];
    long val = 0;
    int n = sscanf(args, "%31s %li", name, &val);
    if (n < 1) {
        reply("err fault needs a name");
        return;
    }
    if (!strcmp(name, "nack")) mpu.nack = (int)val;
    else if (!strcmp(name, "sda")) qg_mpu6050_set_sda_low(&mpu, (int)val);
    else if (!strcmp(name, "freeze")) mpu.freeze = (int)val;
    else if (!strcmp(name, "glitch")) mpu.glitch_nack = 1;
    else if (!strcmp(name, "whoami") && n == 2) mpu.whoami = (uint8_t)val;
    else if (!strcmp(name, "rxflood") && n == 2)
        qg_uart_pty_flood(&uart, val > 0 ? (uint64_t)val : 0, 0x243F6A8885A308D3ULL ^ (uint64_t)avr->cycle);
    else if (!strcmp(name, "uart_slow") && n == 2) {
        if (uart_slow(val) != 0) {
            reply("err uart_slow: no UART0 module or negative baud");
            return;
        }
    } else if (!strcmp(name, "wdreset")) {
        watchdog_timeout();             /* reset, WDRF set in MCUSR */
        forced_resets++;
    } else if (!strcmp(name, "extreset")) {
        chip_reset(MCUSR_EXTRF);        /* the RESET pin pulled low: the button, or DTR */
    } else {
        reply("err unknown fault %s", name);
        return;
    }
    reply("ok");
}

/* the bootloader's HEX into flash at its own address; BOOTRST programmed: the reset vector is the
   start of the boot section */
static int load_bootloader(const char *path)
{
    ihex_chunk_p chunks = NULL;
    int n = read_ihex_chunks(path, &chunks);
    uint32_t lo = 0xFFFFFFFF;
    if (n <= 0) {
        fprintf(stderr, "qg_pil: cannot read the bootloader %s\n", path);
        return -1;
    }
    for (int i = 0; i < n; i++) {
        if (chunks[i].baseaddr + chunks[i].size > avr->flashend + 1UL) {
            fprintf(stderr, "qg_pil: bootloader chunk at 0x%x does not fit the flash\n", chunks[i].baseaddr);
            free_ihex_chunks(chunks);
            return -1;
        }
        if (chunks[i].baseaddr < lo)
            lo = chunks[i].baseaddr;
    }
    for (int i = 0; i < n; i++) {
        for (uint32_t k = 0; k < chunks[i].size; k++)
            if (avr->flash[chunks[i].baseaddr + k] != 0xFF) {
                fprintf(stderr, "qg_pil: the application reaches into the bootloader at 0x%x\n",
                        chunks[i].baseaddr + k);
                free_ihex_chunks(chunks);
                return -1;
            }
        memcpy(avr->flash + chunks[i].baseaddr, chunks[i].data, chunks[i].size);
    }
    free_ihex_chunks(chunks);
    boot_addr = lo;
    avr->reset_pc = lo;
    avr->pc = lo;
    avr->codeend = avr->flashend;
    return 0;
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *boot_hex = NULL, *pty_file = NULL, *pty_link = NULL, *capture = NULL, *eeprom = NULL;
    int ctl_fd = 3;
    unsigned long long seed = 1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--elf") && i + 1 < argc) elf = argv[++i];
        else if (!strcmp(argv[i], "--ctl-fd") && i + 1 < argc) ctl_fd = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--pty-file") && i + 1 < argc) pty_file = argv[++i];
        else if (!strcmp(argv[i], "--pty-link") && i + 1 < argc) pty_link = argv[++i];
        else if (!strcmp(argv[i], "--uart-capture") && i + 1 < argc) capture = argv[++i];
        else if (!strcmp(argv[i], "--seed") && i + 1 < argc) seed = strtoull(argv[++i], NULL, 0);
        else if (!strcmp(argv[i], "--eeprom") && i + 1 < argc) eeprom = argv[++i];
        else if (!strcmp(argv[i], "--bootloader") && i + 1 < argc) boot_hex = argv[++i];
        else if (!strcmp(argv[i], "--no-auto-reset")) auto_reset = 0;
        else {
            fprintf(stderr, "usage: %s --elf FILE [--bootloader HEX] [--no-auto-reset] [--ctl-fd N] "
                    "[--pty-file PATH] [--pty-link PATH] [--uart-capture PATH] [--seed N] [--eeprom PATH]\n",
                    argv[0]);
            return 2;
        }
    }
    if (!elf) {
        fprintf(stderr, "qg_pil: --elf is required\n");
        return 2;
    }
    ctl_in = fdopen(ctl_fd, "r");
    ctl_out = fdopen(dup(ctl_fd), "w");
    if (!ctl_in || !ctl_out) {
        fprintf(stderr, "qg_pil: control fd %d: %s\n", ctl_fd, strerror(errno));
        return 2;
    }
    avr_global_logger_set(logger);

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "qg_pil: cannot read %s\n", elf);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) {
        fprintf(stderr, "qg_pil: simavr has no atmega2560\n");
        return 2;
    }
    avr_init(avr);
    avr->frequency = F_CPU_HZ;
    avr->log = LOG_WARNING;
    avr_load_firmware(avr, &fw);
    avr->frequency = F_CPU_HZ;
    if (boot_hex && load_bootloader(boot_hex) != 0)
        return 2;
    avr->sleep = no_sleep;
    avr_register_io_write(avr, A_EECR, ee_write_hook, NULL);
    if (eeprom && eeprom_load(eeprom) != 0) {
        fprintf(stderr, "qg_pil: cannot load the EEPROM image %s\n", eeprom);
        return 2;
    }

    qg_mpu6050_init(&mpu, avr, 0x68, seed);
    qg_mpu6050_attach(&mpu, '0');
    if (qg_uart_pty_init(&uart, avr, '0', pty_link) != 0 || qg_uart_pty_watch_opens(&uart) != 0)
        return 2;
    if (capture && qg_uart_pty_set_capture(&uart, capture) != 0)
        return 2;
    if (pty_file) {
        char tmp[512];
        snprintf(tmp, sizeof tmp, "%s.tmp", pty_file);
        FILE *f = fopen(tmp, "w");
        if (!f || fprintf(f, "%s\n", uart.slave_path) < 0 || fclose(f) != 0 || rename(tmp, pty_file) != 0) {
            fprintf(stderr, "qg_pil: cannot write %s: %s\n", pty_file, strerror(errno));
            return 2;
        }
    }
    reply("ready %s", uart.slave_path);

    char line[512];
    while (fgets(line, sizeof line, ctl_in)) {
        char *nl = strchr(line, '\n');
        if (nl) *nl = 0;
        char *sp = strchr(line, ' ');
        char *args = sp ? sp + 1 : line + strlen(line);
        if (sp) *sp = 0;
        if (!strcmp(line, "step")) do_step(args);
        else if (!strcmp(line, "set")) do_set(args);
        else if (!strcmp(line, "fault")) do_fault(args);
        else if (!strcmp(line, "eeprom")) do_eeprom(args, eeprom);
        else if (!strcmp(line, "stats"))
            reply("stats t_us=%.1f mpu_samples=%llu mpu_bursts=%llu mpu_nacks=%llu mpu_reads=%llu "
                  "mpu_writes=%llu uart_tx=%llu uart_rx=%llu uart_rx_chip=%llu uart_tx_dropped=%llu forced_resets=%llu "
                  "external_resets=%llu pty_opens=%llu app_entry_us=%.1f reset_us=%.1f pc=0x%05x "
                  "mpu_ptr=%u pwr=%02x config=%02x smplrt=%02x gyro_cfg=%02x accel_cfg=%02x accel_cfg2=%02x",
                  avr->cycle / (F_CPU_HZ / 1e6), (unsigned long long)mpu.samples,
                  (unsigned long long)mpu.bursts, (unsigned long long)mpu.nacks_sent,
                  (unsigned long long)mpu.reads, (unsigned long long)mpu.writes,
                  (unsigned long long)uart.tx_bytes, (unsigned long long)uart.rx_bytes,
                  (unsigned long long)uart.rx_delivered, (unsigned long long)uart.tx_dropped,
                  (unsigned long long)forced_resets, (unsigned long long)external_resets,
                  (unsigned long long)uart.opens, app_entry_cycle / (F_CPU_HZ / 1e6),
                  reset_cycle / (F_CPU_HZ / 1e6), avr->pc,
                  mpu.ptr, mpu.reg[0x6B], mpu.reg[0x1A], mpu.reg[0x19], mpu.reg[0x1B], mpu.reg[0x1C], mpu.reg[0x1D]);
        else if (!strcmp(line, "regs"))
            reply_hex(&mpu.reg[0x3B], 14);   /* the chip's data registers ACCEL_XOUT_H..GYRO_ZOUT_L now */
        else if (!strcmp(line, "peek")) {
            /* peek <data address> <n>: n bytes of SRAM as hex (a firmware variable by symbol) */
            unsigned long addr = 0, n = 0;
            if (sscanf(args, "%li %li", (long *)&addr, (long *)&n) != 2 || n == 0 || n > 256 ||
                addr + n > avr->ramend + 1UL) {
                reply("err peek ADDR N (N <= 256)");
                continue;
            }
            reply_hex(&avr->data[addr], n);
        } else if (!strcmp(line, "poke")) {
            /* poke <data address> <hex bytes>: overwrite SRAM (fault injection: memory upset) */
            unsigned long addr = 0;
            char hex[520];
            if (sscanf(args, "%li %519s", (long *)&addr, hex) != 2 || strlen(hex) % 2 ||
                addr + strlen(hex) / 2 > avr->ramend + 1UL) {
                reply("err poke ADDR HEX");
                continue;
            }
            for (size_t i = 0; i < strlen(hex) / 2; i++) {
                unsigned v;
                sscanf(hex + 2 * i, "%2x", &v);
                avr->data[addr + i] = (uint8_t)v;
            }
            reply("ok");
        } else if (!strcmp(line, "prof")) {
            /* prof on | prof off | prof dump PATH  (PC histogram for cycle attribution) */
            if (!strncmp(args, "on", 2)) {
                if (!prof_hist)
                    prof_hist = calloc(128 * 1024, sizeof *prof_hist);
                long addr = -1;
                if (sscanf(args + 2, "%li", &addr) == 1 && addr >= 0 && addr <= (long)avr->ramend)
                    prof_byte_addr = addr;
                if (!prof_on) {
                    prof_on = 1;
                    avr_cycle_timer_register(avr, 61, prof_timer, NULL);
                }
                reply("ok");
            } else if (!strncmp(args, "off", 3)) {
                prof_on = 0;
                reply("ok");
            } else if (!strncmp(args, "dump ", 5) && prof_hist) {
                FILE *pf = fopen(args + 5, "w");
                if (!pf) { reply("err cannot write %s", args + 5); continue; }
                for (uint32_t i = 0; i < 128 * 1024; i++)
                    if (prof_hist[i])
                        fprintf(pf, "%u %u\n", i * 2, prof_hist[i]);
                for (int i = 0; i < 256; i++)
                    if (prof_byte_hist[i])
                        fprintf(pf, "byte %d %llu\n", i, (unsigned long long)prof_byte_hist[i]);
                fclose(pf);
                reply("ok");
            } else
                reply("err prof on|off|dump PATH");
        } else if (!strcmp(line, "quit")) {
            reply("bye");
            break;
        } else
            reply("err unknown command %s", line);
    }
    if (eeprom && eeprom_save(eeprom) != 0)
        fprintf(stderr, "qg_pil: cannot save the EEPROM image %s: %s\n", eeprom, strerror(errno));
    qg_uart_pty_close(&uart);
    if (pty_file)
        unlink(pty_file);
    return 0;
}
