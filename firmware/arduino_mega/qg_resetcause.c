/* qg_resetcause: see qg_resetcause.h. */
#include "qg_resetcause.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#define QG_WDT_HALF WDTO_30MS
/* 32 bits: SRAM after power-on holds arbitrary values; a false "watchdog" needs these exact 4 bytes */
#define WD_MARK 0x57444F47UL

static volatile uint32_t wd_mark __attribute__((section(".noinit")));

ISR(WDT_vect)
{
    wd_mark = WD_MARK;          /* hardware has cleared WDIE: the next time-out resets */
}

void qg_resetcause_wdt_start(void)
{
    wdt_enable(QG_WDT_HALF);
    WDTCSR |= (1 << WDIE);      /* WDIE needs no timed sequence; WDE and the prescaler stay */
}

void qg_resetcause_feed(void)
{
    wdt_reset();
    if (!(WDTCSR & (1 << WDIE))) {
        wd_mark = 0;
        WDTCSR |= (1 << WDIE);
    }
}

uint8_t qg_resetcause_watchdog(uint8_t mcusr)
{
    uint8_t wd = (mcusr & (1 << WDRF)) || wd_mark == WD_MARK;
    wd_mark = 0;
    return wd;
}
