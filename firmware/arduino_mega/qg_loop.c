/* The fixed-rate loop: see qg_loop.h. One tick: watchdog feed, time base, the IMU sample, the
 * estimator (gyro propagation, the accelerometer's or the host's correction), the calibrations
 * while they run, the setpoint latch at QG_OUTER_RATE_HZ, the law, the supervisor, the mixer,
 * the cycle budgets and the start-up rate check. */
#include "qg_loop.h"

#include "qg_calib.h"
#include "qg_esc.h"
#include "qg_hostin.h"
#include "qg_imuseq.h"
#include "qg_mixer.h"
#include "qg_ratecheck.h"
#include "qg_resetcause.h"
#include "qg_schedule.h"
#include "qg_supervisor.h"
#include "qg_telemetry.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <string.h>
#include <util/atomic.h>

/* ---- loop timer (Timer1, CTC on OCR1A) ---- */
#if T1_PRESCALE == 1UL
#define T1_CS (1 << CS10)
#elif T1_PRESCALE == 8UL
#define T1_CS (1 << CS11)
#else
#define T1_CS ((1 << CS11) | (1 << CS10))
#endif
#define OUTER_DIV ((QG_INNER_RATE_HZ) / (QG_OUTER_RATE_HZ) ? (QG_INNER_RATE_HZ) / (QG_OUTER_RATE_HZ) : 1)
#define BG_QUIET_MAX ticks_for_ms(40)   /* background silent this long: stop feeding the watchdog */
/* accelerometer correction period in ticks (background job): [estimator] acc_rate_hz at the law's rate */
#define ACC_DIV QG_EST_ACC_DIV
/* the spool's ramps, one step a tick: 0 to 1 in at most QG_SPOOL_TIME_S (a constant, folded) */
#define SPOOL_STEP ((uint16_t)((float)QG_SPOOL_ONE / ((QG_SPOOL_TIME_S) * (float)(QG_INNER_RATE_HZ)) + 1.0f))

static volatile uint32_t g_tick;
volatile uint8_t qg_part;
static void tick(uint32_t tk);

/* The tick runs inside the compare interrupt with interrupts enabled again: the UART and TWI
 * interrupts keep their latency and the background is preempted. A tick still running at the
 * next compare (an overrun) is not re-entered; the next tick counts the ticks missed. */
ISR(TIMER1_COMPA_vect)
{
    static uint8_t in_tick;
    uint8_t part;
    uint32_t tk = g_tick + 1;
    g_tick = tk;
    if (in_tick)
        return;
    in_tick = 1;
    part = qg_part;
    sei();
    tick(tk);                 /* this tick's number, read here with interrupts still off */
    cli();
    qg_part = part;
    in_tick = 0;
}

/* MCUSR is read before anything else (it says whether the watchdog reset us) */
uint8_t qg_mcusr __attribute__((section(".noinit")));
void qg_platform_early(void) __attribute__((naked, used, section(".init3")));
void qg_platform_early(void)
{
    qg_mcusr = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

/* ---- state ---- */
qg_memory_t qg_platform_memory;
qg_command_t qg_cmd;
qg_estimator_t qg_est;
uint8_t qg_law_valid = 1;
static uint32_t last_tick;
uint32_t qg_now_ms;
static uint16_t ms_acc;
static uint16_t outer_div;
static int16_t acc_copy[3];               /* raw counts */
qg_est_acc_t qg_acc_ang;
volatile uint8_t qg_acc_state;
static uint32_t acc_tick, last_correction_tick;
uint32_t qg_overruns;

/* cycle budget per part: max over the current 1 s window, and the last window's */
static uint32_t part_max[P_N], loop_max_200ms;
uint32_t qg_part_report[P_N], qg_loop_report_200ms;
/* the tick's four parts in Timer1 counts (16 bits: a part is shorter than a period); only
   the tick writes them, so no ATOMIC block; part_max[] gets them once a second */
static uint16_t part_max_t1[P_TLM];
static uint16_t ms_to_200, ms_to_1000;
uint16_t qg_bg_starved_ticks;
static volatile uint32_t tick_busy;      /* cycles spent in ticks since boot */
static volatile uint32_t idle_cycles;    /* cycles the background found nothing to do */
static volatile uint8_t bg_alive;        /* set by every background pass, cleared by the tick */
static uint16_t bg_quiet;

uint32_t qg_cycles_since(uint32_t t0)
{
    uint16_t c;
    uint32_t tk;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        c = TCNT1;
        tk = g_tick;
        if (TIFR1 & (1 << OCF1A)) {      /* match pending, not yet counted */
            c = TCNT1;
            tk++;
        }
    }
    if (tk == t0)                        /* the usual case in a tick: no multiply */
        return (uint32_t)c * T1_PRESCALE;
    return (tk - t0) * PERIOD_CYC + (uint32_t)c * T1_PRESCALE;
}

uint32_t qg_tlm_clock(void) { return qg_cycles_since(0); }
uint32_t qg_loop_since_tick(void) { return qg_cycles_since(last_tick); }

uint32_t qg_loop_next_tick(void)
{
    uint32_t tk;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { tk = g_tick + 1; }
    return tk;
}

/* Timer1 now, inside the tick: a plain read (no ATOMIC block; no interrupt reads a 16-bit
   Timer1 register, so its TEMP byte is not shared). From a to b within one period: a part that
   spans a compare match is an overrun (counted, refused by the rate check) and reads modulo
   the period. */
static inline uint16_t t1_now(void) { return TCNT1; }
static inline uint16_t t1_span(uint16_t a, uint16_t b)
{
    return b >= a ? (uint16_t)(b - a) : (uint16_t)(b + (T1_TOP + 1U) - a);
}

uint32_t qg_rd32(const volatile uint32_t *p)
{
    uint32_t v;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { v = *p; }
    return v;
}

uint32_t qg_loop_busy(void) { return qg_rd32(&tick_busy); }

/* a tick counts from its compare match, which may come a few cycles before c0 was read */
uint32_t qg_own_cycles(uint32_t c0, uint32_t b0)
{
    int32_t c = (int32_t)((qg_cycles_since(0) - c0) - (qg_rd32(&tick_busy) - b0));
    return c > 0 ? (uint32_t)c : 0;
}

void qg_loop_note_tlm(uint32_t c)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (c > part_max[P_TLM]) part_max[P_TLM] = c;
    }
}

/* the idle passes are timed for the start-up rate check */
void qg_loop_bg_pass(uint8_t worked, uint32_t c0, uint32_t b0)
{
    if (!worked) {
        uint32_t c = qg_own_cycles(c0, b0);
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { idle_cycles += c; }
    }
    bg_alive = 1;
}

/* tick context: the background never runs inside a tick, so no tearing */
uint32_t qg_loop_idle_cycles(void) { return idle_cycles; }

uint8_t qg_acc_job(void)
{
    if (qg_acc_state != 1)
        return 0;
    /* the tick reads the angles only once qg_acc_state is 2, stored after them */
    qg_part = 2;
    qg_acc_state = qg_estimator_accel_angles(acc_copy, &qg_acc_ang) ? 2 : 0;
    qg_part = 0;
    return 1;
}

void qg_loop_start(void)
{
    ms_to_200 = 200;
    ms_to_1000 = 1000;
    /* the wire cannot bring a sample each period (plus margin) at this rate: refused */
    if (IMU_LEAD_CYC >= PERIOD_CYC)
        qg_faults_boot |= QG_FAULT_RATE_REFUSED;
    /* loop timer: compare A = the tick, compare B = the IMU burst ahead of it */
    TCCR1A = 0;
    TCCR1B = 0;
    TCNT1 = 0;
    OCR1A = T1_TOP;
    OCR1B = T1_COMPB;
    TIFR1 = (1 << OCF1A) | (1 << OCF1B);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { last_tick = g_tick; }
    qg_imuseq_start_burst();           /* the first tick's sample */
    qg_resetcause_wdt_start();
    TIMSK1 = (1 << OCIE1A) | (1 << OCIE1B);
    TCCR1B = (1 << WGM12) | T1_CS;
}

static void run_law(void)
{
    if (qg_faults_boot & QG_FAULT_RATE_REFUSED) {   /* never armed: free the CPU for telemetry */
        memset(&qg_cmd, 0, sizeof qg_cmd);
        qg_law_valid = 1;
        return;
    }
    qg_state_t x;
    uint8_t clamped;
#if QG_BENCH_MODE
    /* position and velocity are not measured on the bench: 0 (all-zero bits in both back ends);
       the attitude comes from the estimator in the law's own format (no conversion for a fixed law) */
    memset(&x, 0, sizeof x);
    clamped = qg_estimator_to_state(&qg_est, &x);
    qg_attitude_step(&x, &qg_aref, &qg_platform_memory, &qg_cmd);
#else
    qg_hostin_advance(last_tick);
    x = qg_fix_cur.x;
    clamped = qg_estimator_to_state(&qg_est, &x);
    qg_law_step(&x, &qg_ref_cur.r, &qg_platform_memory, &qg_cmd);
#endif
    qg_law_valid = (uint8_t)(qg_command_is_valid(&qg_cmd) != 0 && !clamped);
    /* cmd: w2_1..w2_4 (6..9) go to the ESCs (qg_mix()), U1..U4 to telemetry (converted by the
       background); phi_d, theta_d (4, 5) are not used */
    /* no integrator wind-up on the ground (disarmed, ground idle, spooling up: qg_spool.h);
       during the rate check they run as in flight (the outputs stay off) so that the check
       times flight-like arithmetic */
    qg_spool_update(&qg_spool, qg_armed, qg_sp_takeoff, SPOOL_STEP);
    if (qg_spool_holds_law(&qg_spool) && !CHECK_WINDOW())
        qg_law_init(&qg_platform_memory);
}

static void tick(uint32_t tk)
{
    uint32_t elapsed;
    uint16_t t0, t1, t2, t3, t4;
    uint8_t i;
    elapsed = tk - last_tick;
    if (elapsed > 1)
        qg_overruns += elapsed - 1;
    last_tick = tk;
    /* the watchdog wants both contexts alive: a background silent for 40 ms stops feeding it */
    if (bg_alive) {
        bg_alive = 0;
        bg_quiet = 0;
    } else if (bg_quiet < 0xFFFF) {
        bg_quiet++;
    }
    if (bg_quiet < BG_QUIET_MAX)
        qg_resetcause_feed();
    for (i = 0; i < elapsed && i < 100; i++) {
        ms_acc += 1000;
        while (ms_acc >= QG_INNER_RATE_HZ) {
            ms_acc -= QG_INNER_RATE_HZ;
            qg_now_ms++;
            ms_to_200--;
            ms_to_1000--;
        }
    }

    t0 = t1_now();
    qg_part = 1;
    qg_imuseq_read();
    t1 = t1_now();
    qg_part = 2;
    if (qg_imu_fresh) {
        /* during the calibration the estimator runs on a scratch copy, so the calibration
           window measures the whole pipeline for the start-up rate check */
        static qg_estimator_t scratch;
        uint8_t was_running = qg_running;
        qg_estimator_t *e = was_running ? &qg_est : &scratch;
        qg_estimator_update(e, &qg_imu_sample, (uint8_t)(elapsed > 255 ? 255 : elapsed));
        if (qg_acc_state == 2) {
            qg_estimator_correct(e, &qg_acc_ang);
            if (was_running) last_correction_tick = acc_tick;
            qg_acc_state = 0;
        }
        /* in free flight the accelerometer measures the thrust, not gravity: corrections only on the
           bench and, in flight mode, while disarmed (on the ground); armed the gyro alone (and
           ATT_POS_MOCAP). A rate check window times the loop as in flight: no accelerometer job
           there either (with a float law it is ~7 % of the CPU: it refused 160 Hz that flies) */
        if (qg_acc_state == 0 && tk - last_correction_tick >= ACC_DIV && (QG_BENCH_MODE || (!qg_armed && !CHECK_WINDOW()))) {
            qg_estimator_acc_counts(&qg_imu_sample, acc_copy);
            if (was_running) acc_tick = tk;
            qg_acc_state = 1;
        }
        if (qg_level_state == LV_MEASURING)
            qg_calib_level_step();
        if (!was_running) {
            qg_calib_gyro();
            if (qg_acc_state == 1) last_correction_tick = tk;
        }
    }
    t2 = t1_now();
    qg_part = 3;
    if (++outer_div >= OUTER_DIV) {
        outer_div = 0;
        if (qg_armed || CHECK_WINDOW())        /* timed by the rate check as in flight */
            qg_setpoint_latch();
    }
    run_law();
    t3 = t1_now();
    qg_part = 4;
    if ((int32_t)(qg_now_ms - qg_oldest_due) > 200 && qg_bg_starved_ticks < 0xFFFF)
        qg_bg_starved_ticks++;
    qg_supervisor_commands();
    qg_supervisor_update();
    qg_mix();
    t4 = t1_now();
    qg_imuseq_tick_done();

    {
        uint16_t d;
        d = t1_span(t0, t1); if (d > part_max_t1[P_IMU]) part_max_t1[P_IMU] = d;
        d = t1_span(t1, t2); if (d > part_max_t1[P_EST]) part_max_t1[P_EST] = d;
        d = t1_span(t2, t3); if (d > part_max_t1[P_LAW]) part_max_t1[P_LAW] = d;
        d = t1_span(t3, t4); if (d > part_max_t1[P_MIX]) part_max_t1[P_MIX] = d;
    }
    {
        /* from the compare match: entry and bookkeeping too; the one read with an ATOMIC block
           (it must see a tick that spans a compare match, the overrun the check refuses) */
        uint32_t whole = qg_cycles_since(tk);
        uint32_t loop = whole - (uint32_t)t0 * T1_PRESCALE;   /* c_loop: from the sample on */
        if (loop > part_max[P_LOOP]) part_max[P_LOOP] = loop;
        if (loop > loop_max_200ms) loop_max_200ms = loop;
        if ((int16_t)ms_to_200 <= 0) {
            ms_to_200 += 200;
            qg_loop_report_200ms = loop_max_200ms;
            loop_max_200ms = 0;
        }
        if ((int16_t)ms_to_1000 <= 0) {
            ms_to_1000 += 1000;
            for (i = 0; i < P_TLM; i++) {
                part_max[i] = (uint32_t)part_max_t1[i] * T1_PRESCALE;
                part_max_t1[i] = 0;
            }
            memcpy(qg_part_report, part_max, sizeof qg_part_report);
            memset(part_max, 0, sizeof part_max);
        }
        switch (qg_ratecheck_step(whole, qg_imu_fresh, qg_running, qg_overruns)) {
        case QG_RC_BUSY: qg_say(TX_RATE_BUSY); break;
        case QG_RC_REFUSED: qg_faults_boot |= QG_FAULT_RATE_REFUSED; break;
        }
        tick_busy += whole;
    }
}
