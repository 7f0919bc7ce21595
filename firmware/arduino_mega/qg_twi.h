/* TWI (I2C) master for the ATmega2560: polled transfers with bounded waits (set-up, WHO_AM_I at
 * init) and interrupt-driven reads (the loop), NACK detection and bus recovery (9 SCL clocks +
 * STOP when SDA is held low). Does not use the Arduino Wire library. */
#ifndef QG_TWI_H
#define QG_TWI_H

#include <stdint.h>

typedef enum {
    QG_TWI_OK = 0,
    QG_TWI_TIMEOUT,     /* TWINT did not come within QG_TWI_TIMEOUT_US */
    QG_TWI_NACK,        /* address or data not acknowledged */
    QG_TWI_BUS_STUCK,   /* SDA/SCL low while the bus should be idle, recovery failed */
    QG_TWI_ERROR        /* unexpected status (arbitration lost, bus error) */
} qg_twi_status_t;

void qg_twi_init(void);
qg_twi_status_t qg_twi_write_reg(uint8_t addr7, uint8_t reg, uint8_t value);
qg_twi_status_t qg_twi_read_regs(uint8_t addr7, uint8_t reg, uint8_t *buf, uint8_t n);
/* clock SCL 9 times and send STOP; returns 1 if SDA is high afterwards */
uint8_t qg_twi_recover(void);
extern uint16_t qg_twi_recoveries;

/* Interrupt-driven reads (the loop's IMU sample), so the CPU does not wait on the bus:
 * qg_twi_async_start() sends START and returns; TWI_vect walks SLA+W, register, repeated START,
 * SLA+R, the bytes, then the second read if any (repeated START) or STOP. One or two reads per
 * transfer; `reads` and the buffers must stay valid until the transfer is over.
 * Bounded: the caller gives every transfer a deadline (the loop: one tick) and calls
 * qg_twi_async_finish(), which aborts a transfer still running (QG_TWI_TIMEOUT). */
typedef struct {
    uint8_t reg, n;
    uint8_t *buf;
} qg_twi_read_t;
/* QG_TWI_OK when started; QG_TWI_BUS_STUCK if the lines are not idle (no recovery: this may
 * run in an interrupt; the caller runs qg_twi_recover() from the loop) */
qg_twi_status_t qg_twi_async_start(uint8_t addr7, const qg_twi_read_t *reads, uint8_t count);
/* status of the transfer started last; aborts it (QG_TWI_TIMEOUT) if it is still running */
qg_twi_status_t qg_twi_async_finish(void);
/* one more read: chained to the transfer in flight (returns 1: one status for both), or started
 * as a transfer of its own (returns 0; *prev = the status of the one that finished before) */
uint8_t qg_twi_async_then(uint8_t addr7, const qg_twi_read_t *r, qg_twi_status_t *prev);

#endif
