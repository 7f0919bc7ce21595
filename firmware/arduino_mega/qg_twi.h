/* Polled TWI (I2C) master for the ATmega2560 with bounded waits, NACK detection and bus
 * recovery (9 SCL clocks + STOP when SDA is held low). Does not use the Arduino Wire library. */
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

#endif
