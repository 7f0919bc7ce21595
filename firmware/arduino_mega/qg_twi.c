/* Polled TWI master with bounded waits. See qg_twi.h. */
#include "qg_twi.h"
#include "qg_platform_config.h"

#include <avr/io.h>
#include <util/delay.h>
#include <util/twi.h>

/* one poll iteration of wait_twint() is about 8 cycles */
#define TWI_POLL_LIMIT ((uint16_t)((F_CPU / 1000000UL) * QG_TWI_TIMEOUT_US / 8))

uint16_t qg_twi_recoveries;

/* SCL = PD0, SDA = PD1 on the MEGA 2560 */
#define SCL_BIT 0
#define SDA_BIT 1

void qg_twi_init(void)
{
    DDRD &= ~((1 << SCL_BIT) | (1 << SDA_BIT));
    PORTD |= (1 << SCL_BIT) | (1 << SDA_BIT);   /* weak internal pull-ups (boards add 4.7k) */
    TWSR = 0;                                   /* prescaler 1 */
    TWBR = (uint8_t)(((F_CPU / QG_TWI_HZ) - 16) / 2);
    TWCR = (1 << TWEN);
}

/* Wait (bounded) until TWINT is set with one of the two expected status codes; returns the
 * status, or 0xFF when TWINT never came. Waiting for the expected code, not just TWINT, is
 * what a real TWI needs anyway and also copes with simavr 1.6, where TWINT is not cleared
 * by writing a one to it and the old status stays visible until the new one is due. */
static uint8_t wait_for4(uint8_t a, uint8_t b, uint8_t c, uint8_t d)
{
    uint16_t n = TWI_POLL_LIMIT;
    uint8_t st = 0xFF;
    while (n--) {
        if (TWCR & (1 << TWINT)) {
            st = TW_STATUS;
            if (st == a || st == b || st == c || st == d)
                return st;
        }
    }
    return st;   /* 0xFF: no TWINT; else an unexpected (stale or error) status */
}
#define wait_for(a, b) wait_for4((a), (b), (b), (b))

uint8_t qg_twi_recover(void)
{
    uint8_t i;
    qg_twi_recoveries++;
    TWCR = 0;                                    /* release the pins to the port */
    DDRD &= ~(1 << SDA_BIT);
    PORTD &= ~(1 << SCL_BIT);
    for (i = 0; i < 9 && !(PIND & (1 << SDA_BIT)); i++) {
        DDRD |= (1 << SCL_BIT);                  /* SCL low */
        _delay_us(5);
        DDRD &= ~(1 << SCL_BIT);                 /* SCL released high */
        _delay_us(5);
    }
    /* STOP: SDA low -> high while SCL is high */
    PORTD &= ~(1 << SDA_BIT);
    DDRD |= (1 << SDA_BIT);
    _delay_us(5);
    DDRD &= ~(1 << SDA_BIT);
    PORTD |= (1 << SCL_BIT) | (1 << SDA_BIT);
    _delay_us(5);
    TWCR = (1 << TWEN);
    return (PIND & (1 << SDA_BIT)) ? 1 : 0;
}

static void stop(void)
{
    uint16_t n = TWI_POLL_LIMIT;
    TWCR = (1 << TWINT) | (1 << TWEN) | (1 << TWSTO);
    while ((TWCR & (1 << TWSTO)) && --n)
        ;
}

static qg_twi_status_t start(uint8_t sla, uint8_t idle)
{
    uint8_t st;
    /* bus idle: both lines high (only before the first START: during a transfer the
       TWI itself holds SCL low while TWINT is set) */
    if (idle && (PIND & ((1 << SCL_BIT) | (1 << SDA_BIT))) != ((1 << SCL_BIT) | (1 << SDA_BIT))) {
        if (!qg_twi_recover())
            return QG_TWI_BUS_STUCK;
    }
    TWCR = (1 << TWINT) | (1 << TWSTA) | (1 << TWEN);
    st = wait_for(idle ? TW_START : TW_REP_START, TW_START);
    if (st == 0xFF) {
        TWCR = (1 << TWEN);
        return QG_TWI_TIMEOUT;
    }
    if (st != TW_START && st != TW_REP_START)
        return QG_TWI_ERROR;
    TWDR = sla;
    TWCR = (1 << TWINT) | (1 << TWEN);
    if (sla & 1) {
        st = wait_for(TW_MR_SLA_ACK, TW_MR_SLA_NACK);
    } else {
        /* simavr 1.6 reports SLA+W like a data byte (0x28/0x30); a real TWI never does
           after SLA+W, so accepting both codes changes nothing on hardware */
        st = wait_for4(TW_MT_SLA_ACK, TW_MT_SLA_NACK, TW_MT_DATA_ACK, TW_MT_DATA_NACK);
        if (st == TW_MT_DATA_ACK) st = TW_MT_SLA_ACK;
        if (st == TW_MT_DATA_NACK) st = TW_MT_SLA_NACK;
    }
    if (st == 0xFF)
        return QG_TWI_TIMEOUT;
    if (st == TW_MT_SLA_ACK || st == TW_MR_SLA_ACK)
        return QG_TWI_OK;
    if (st == TW_MT_SLA_NACK || st == TW_MR_SLA_NACK)
        return QG_TWI_NACK;
    return QG_TWI_ERROR;
}

static qg_twi_status_t write_byte(uint8_t b)
{
    uint8_t st;
    TWDR = b;
    TWCR = (1 << TWINT) | (1 << TWEN);
    st = wait_for(TW_MT_DATA_ACK, TW_MT_DATA_NACK);
    if (st == TW_MT_DATA_ACK)
        return QG_TWI_OK;
    if (st == 0xFF)
        return QG_TWI_TIMEOUT;
    return st == TW_MT_DATA_NACK ? QG_TWI_NACK : QG_TWI_ERROR;
}

qg_twi_status_t qg_twi_write_reg(uint8_t addr7, uint8_t reg, uint8_t value)
{
    qg_twi_status_t s = start((uint8_t)(addr7 << 1), 1);
    if (s == QG_TWI_OK)
        s = write_byte(reg);
    if (s == QG_TWI_OK)
        s = write_byte(value);
    if (s != QG_TWI_BUS_STUCK)
        stop();
    return s;
}

qg_twi_status_t qg_twi_read_regs(uint8_t addr7, uint8_t reg, uint8_t *buf, uint8_t n)
{
    qg_twi_status_t s = start((uint8_t)(addr7 << 1), 1);
    uint8_t i;
    if (s == QG_TWI_OK)
        s = write_byte(reg);
    if (s == QG_TWI_OK)
        s = start((uint8_t)((addr7 << 1) | 1), 0);   /* repeated start */
    for (i = 0; s == QG_TWI_OK && i < n; i++) {
        uint8_t last = (uint8_t)(i + 1 == n);
        uint8_t want = last ? TW_MR_DATA_NACK : TW_MR_DATA_ACK, st;
        TWCR = (uint8_t)((1 << TWINT) | (1 << TWEN) | (last ? 0 : (1 << TWEA)));
        st = wait_for(want, want);
        if (st != want) {
            s = st == 0xFF ? QG_TWI_TIMEOUT : QG_TWI_ERROR;
            break;
        }
        buf[i] = TWDR;
    }
    if (s != QG_TWI_BUS_STUCK)
        stop();
    return s;
}
