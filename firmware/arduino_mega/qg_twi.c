/* TWI master: polled transfers with bounded waits, interrupt-driven reads. See qg_twi.h. */
#include "qg_twi.h"
#include "qg_platform_config.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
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

/* bus idle: both lines high (checked only before the first START: during a transfer the TWI
   itself holds SCL low while TWINT is set); else clock the slave free. 0: still stuck */
static uint8_t bus_idle_or_recovered(void)
{
    if ((PIND & ((1 << SCL_BIT) | (1 << SDA_BIT))) == ((1 << SCL_BIT) | (1 << SDA_BIT)))
        return 1;
    return qg_twi_recover();
}

static qg_twi_status_t start(uint8_t sla, uint8_t idle)
{
    uint8_t st;
    if (idle && !bus_idle_or_recovered())
        return QG_TWI_BUS_STUCK;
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

/* ---- interrupt-driven reads ----
 * One state per bus event; each interrupt checks the status the TWI reports against the one
 * the state expects, so a NACK ends the transfer (QG_TWI_NACK) and anything else unexpected
 * (arbitration lost, bus error) ends it with QG_TWI_ERROR. Either way a STOP is sent and the
 * interrupt is switched off. */
enum { A_IDLE, A_START, A_SLAW, A_REG, A_RSTART, A_SLAR, A_DATA };
static volatile uint8_t a_state = A_IDLE;
static volatile qg_twi_status_t a_status = QG_TWI_TIMEOUT;   /* nothing read yet */
static const qg_twi_read_t *a_next;       /* the read after this one, if any */
static uint8_t a_left, a_reg, a_sla;      /* bytes still to read, register, SLA+W */
static uint8_t *a_ptr;                    /* where the next byte goes */
extern volatile uint8_t qg_part;          /* the PIL profiler's tag of the running part (qg_platform.c) */

#define GO(extra) (TWCR = (uint8_t)((1 << TWINT) | (1 << TWEN) | (1 << TWIE) | (extra)))

static void a_load(const qg_twi_read_t *r, const qg_twi_read_t *next)
{
    a_reg = r->reg;
    a_left = r->n;
    a_ptr = r->buf;
    a_next = next;
}

/* The ~20 interrupts of a burst land inside the 1 kHz tick, so their cost counts. 13 of the 14
 * data bytes (acknowledged, not the last) take a hand-written path that saves 3 registers
 * (~30 cycles instead of ~110; the profiler counts it in the part it interrupts); every other
 * event jumps to the C handler below with the registers as they were at the interrupt. */
void __vector_twi_slow(void) __attribute__((signal, used, externally_visible));
ISR(TWI_vect, ISR_NAKED)
{
    asm volatile(
        "push r24\n\t"
        "in r24, __SREG__\n\t"
        "push r24\n\t"
        "lds r24, %[state]\n\t"
        "cpi r24, %[data]\n\t"
        "brne 1f\n\t"
        "lds r24, %[left]\n\t"
        "cpi r24, 2\n\t"                 /* >= 2 left: this byte was ACKed, it is not the last */
        "brlo 1f\n\t"
        "lds r24, %[twsr]\n\t"
        "andi r24, 0xF8\n\t"
        "cpi r24, %[ack]\n\t"
        "brne 1f\n\t"
        "push r30\n\t"
        "push r31\n\t"
        "lds r30, %[ptr]\n\t"
        "lds r31, %[ptr]+1\n\t"
        "lds r24, %[twdr]\n\t"
        "st Z+, r24\n\t"
        "sts %[ptr], r30\n\t"
        "sts %[ptr]+1, r31\n\t"
        "pop r31\n\t"
        "pop r30\n\t"
        "lds r24, %[left]\n\t"
        "dec r24\n\t"
        "sts %[left], r24\n\t"
        "cpi r24, 2\n\t"
        "ldi r24, %[go_ack]\n\t"         /* >= 2 left: the next byte is ACKed too */
        "brsh 2f\n\t"
        "ldi r24, %[go_nack]\n"           /* the next one is the last: NACK it */
        "2:\n\t"
        "sts %[twcr], r24\n\t"
        "pop r24\n\t"
        "out __SREG__, r24\n\t"
        "pop r24\n\t"
        "reti\n"
        "1:\n\t"
        "pop r24\n\t"
        "out __SREG__, r24\n\t"
        "pop r24\n\t"
        "jmp __vector_twi_slow\n\t"
        :
        : [state] "i"(&a_state), [data] "M"(A_DATA), [left] "i"(&a_left), [twsr] "n"(_SFR_MEM_ADDR(TWSR)),
          [ack] "M"(TW_MR_DATA_ACK), [ptr] "i"(&a_ptr), [twdr] "n"(_SFR_MEM_ADDR(TWDR)),
          [go_ack] "M"((1 << TWINT) | (1 << TWEN) | (1 << TWIE) | (1 << TWEA)),
          [go_nack] "M"((1 << TWINT) | (1 << TWEN) | (1 << TWIE)), [twcr] "n"(_SFR_MEM_ADDR(TWCR)));
}

void __vector_twi_slow(void)
{
    uint8_t st = TW_STATUS, state = a_state, part = qg_part;
    qg_part = 1;
    if (state == A_DATA && st == (a_left > 1 ? TW_MR_DATA_ACK : TW_MR_DATA_NACK)) {
        *a_ptr++ = TWDR;
        if (--a_left) {
            GO(a_left > 1 ? (1 << TWEA) : 0);      /* ACK every byte but the last */
        } else if (a_next) {
            a_load(a_next, 0);
            GO(1 << TWSTA);                         /* next read: repeated START */
            a_state = A_START;
        } else {
            a_status = QG_TWI_OK;
            goto stop;
        }
        goto out;
    }
    switch (state) {
    case A_START:                                   /* START or repeated START sent */
    case A_RSTART:
        if (st != TW_START && st != TW_REP_START) break;
        TWDR = state == A_START ? a_sla : (uint8_t)(a_sla | 1);
        GO(0);
        a_state = state == A_START ? A_SLAW : A_SLAR;
        goto out;
    case A_SLAW:   /* simavr 1.6 reports SLA+W like a data byte (0x28/0x30): see start() */
    case A_REG:
        if (st == TW_MT_SLA_NACK || st == TW_MT_DATA_NACK) { a_status = QG_TWI_NACK; goto stop; }
        if (st != TW_MT_DATA_ACK && (state == A_REG || st != TW_MT_SLA_ACK)) break;
        if (state == A_SLAW) {
            TWDR = a_reg;
            GO(0);
            a_state = A_REG;
        } else {
            GO(1 << TWSTA);                         /* repeated START */
            a_state = A_RSTART;
        }
        goto out;
    case A_SLAR:
        if (st == TW_MR_SLA_NACK) { a_status = QG_TWI_NACK; goto stop; }
        if (st != TW_MR_SLA_ACK) break;
        GO(a_left > 1 ? (1 << TWEA) : 0);
        a_state = A_DATA;
        goto out;
    }
    a_status = QG_TWI_ERROR;                        /* arbitration lost, bus error, stale status */
stop:
    a_state = A_IDLE;
    TWCR = (1 << TWINT) | (1 << TWEN) | (1 << TWSTO);   /* STOP, interrupt off */
out:
    qg_part = part;
}

qg_twi_status_t qg_twi_async_start(uint8_t addr7, const qg_twi_read_t *reads, uint8_t count)
{
    qg_twi_async_finish();                          /* never two at once */
    if ((PIND & ((1 << SCL_BIT) | (1 << SDA_BIT))) != ((1 << SCL_BIT) | (1 << SDA_BIT))) {
        a_status = QG_TWI_BUS_STUCK;
        return QG_TWI_BUS_STUCK;
    }
    a_load(&reads[0], count > 1 ? &reads[1] : 0);
    a_sla = (uint8_t)(addr7 << 1);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        a_state = A_START;
        GO(1 << TWSTA);
    }
    return QG_TWI_OK;
}

qg_twi_status_t qg_twi_async_finish(void)
{
    qg_twi_status_t s;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (a_state != A_IDLE) {                    /* past its deadline: abort, lines released */
            TWCR = 0;
            TWCR = (1 << TWEN);
            a_state = A_IDLE;
            a_status = QG_TWI_TIMEOUT;
        }
        s = a_status;
    }
    return s;
}

uint8_t qg_twi_async_then(uint8_t addr7, const qg_twi_read_t *r, qg_twi_status_t *prev)
{
    uint8_t chained = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (a_state != A_IDLE && !a_next) {   /* the ISR picks it up after the last byte */
            a_next = r;
            chained = 1;
        }
        *prev = a_status;
    }
    if (!chained)
        qg_twi_async_start(addr7, r, 1);
    return chained;
}
