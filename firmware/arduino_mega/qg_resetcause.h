/* qg_resetcause: a watchdog reset that is still known behind the MEGA's stk500v2 bootloader.
 *
 * The stock bootloader reads MCUSR, clears it and jumps to the application at once after a
 * watchdog reset, so the application's own MCUSR read sees 0. The watchdog runs in the
 * datasheet's interrupt and system reset mode: its first time-out (QG_WDT_HALF, 32 ms typical)
 * runs WDT_vect, which writes a marker into .noinit SRAM (kept through a reset while powered),
 * and hardware clears WDIE as the vector executes, so the next time-out resets the chip (64 ms
 * from the last feed, the same as the plain 60 ms reset mode). If the interrupt cannot run
 * (interrupts off), the datasheet resets the chip at the next time-out all the same: that reset
 * is then not recognised (no marker), only MCUSR's WDRF on a chip without the bootloader.
 * A feed after a late first time-out (the firmware was slow, not hung) re-arms the interrupt
 * and clears the marker, so a later reset by the button or DTR is not taken for the watchdog.
 */
#ifndef QG_RESETCAUSE_H
#define QG_RESETCAUSE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* start the watchdog: interrupt after the first period, reset after the second */
void qg_resetcause_wdt_start(void);
/* wdt_reset(), re-arming the interrupt (and clearing the marker) after a first time-out */
void qg_resetcause_feed(void);
/* at boot, once: did the watchdog reset the chip? mcusr: MCUSR as read in .init3. Clears the
   marker. */
uint8_t qg_resetcause_watchdog(uint8_t mcusr);

#ifdef __cplusplus
}
#endif

#endif /* QG_RESETCAUSE_H */
