/* quadgen firmware platform: fixed-rate loop, IMU, estimator, law, mixer/ESC, arming,
 * failsafes and telemetry scheduling. Entry points in qg_platform.h; configuration in
 * qg_platform_config.h; telemetry contract in docs/telemetry.md.
 *
 * Two contexts: the tick (tick(), run from the Timer1 compare interrupt with interrupts enabled
 * again) and the background (qg_platform_loop(): RX parsing, accelerometer angles, texts,
 * telemetry frames). The tick preempts the background, never the reverse, so: what the
 * background reads of the tick's state it copies with interrupts off (snapshot()); what it
 * hands to the tick it publishes with interrupts off; the tick never calls qg_tlm_* (the TX
 * ring is not re-entrant): it leaves texts and the arming ACK to the background. */
#include "qg_platform.h"
#include "qg_platform_config.h"
#include "qg_law.h"

#include "qg_esc.h"
#include "qg_estimator.h"
#include "qg_imu.h"
#include "qg_resetcause.h"
#include "qg_mav_gen.h"
#include "qg_mavparam.h"
#include "qg_motortest.h"
#include "qg_esccal.h"
#include "qg_spool.h"
#include "qg_store.h"
#include "qg_telemetry.h"
#include "qg_twi.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/wdt.h>
#include <math.h>
#include <string.h>
#include <util/atomic.h>

/* ---- loop timer (Timer1, CTC on OCR1A) ---- */
#define PERIOD_CYC (F_CPU / (QG_INNER_RATE_HZ))
#if PERIOD_CYC <= 65536UL
#define T1_PRESCALE 1UL
#define T1_CS (1 << CS10)
#elif PERIOD_CYC <= 8UL * 65536UL
#define T1_PRESCALE 8UL
#define T1_CS (1 << CS11)
#else
#define T1_PRESCALE 64UL
#define T1_CS ((1 << CS11) | (1 << CS10))
#endif
#define T1_TOP ((uint16_t)(PERIOD_CYC / T1_PRESCALE - 1))
#define OUTER_DIV ((QG_INNER_RATE_HZ) / (QG_OUTER_RATE_HZ) ? (QG_INNER_RATE_HZ) / (QG_OUTER_RATE_HZ) : 1)
#define CALIB_TICKS ((uint16_t)((uint32_t)(QG_CALIB_MS) * (QG_INNER_RATE_HZ) / 1000UL))
#define ticks_for_ms(ms) ((uint16_t)(((uint32_t)(ms) * (QG_INNER_RATE_HZ) + 999UL) / 1000UL))
#define IMU_FAIL_N (ticks_for_ms(QG_IMU_FAULT_MS) ? ticks_for_ms(QG_IMU_FAULT_MS) : 1)
#define IMU_FROZEN_N (ticks_for_ms(QG_IMU_FROZEN_MS) > 2 ? ticks_for_ms(QG_IMU_FROZEN_MS) : 3)
#define WHOAMI_DIV (ticks_for_ms(QG_WHOAMI_PERIOD_MS) ? ticks_for_ms(QG_WHOAMI_PERIOD_MS) : 1)
/* The IMU burst (3 address/register bytes + 14 data, 9 bits each) and, every WHOAMI_DIV ticks,
   the WHO_AM_I read (4 more bytes; started when the tick's work is done, so its interrupts fall
   outside the tick), at QG_TWI_HZ on a real wire. Compare B starts the burst this long (plus
   25 % and the interrupt latency) before the tick, so the tick finds a sample about one transfer
   old, not a whole period old, and the CPU never waits on the bus. */
#define IMU_BUS_CYC ((17UL + 4UL) * 9UL * (F_CPU / (QG_TWI_HZ)))
#define IMU_LEAD_CYC (IMU_BUS_CYC + IMU_BUS_CYC / 4UL + 800UL)
#define WHOAMI_CYC (2UL * 4UL * 9UL * (F_CPU / (QG_TWI_HZ)))   /* its 4 bytes on the wire, twice */
#define T1_COMPB ((uint16_t)(IMU_LEAD_CYC < PERIOD_CYC ? (PERIOD_CYC - IMU_LEAD_CYC) / T1_PRESCALE : 0))
#define CHECK_TICKS (ticks_for_ms(QG_RATE_CHECK_MS) > 10 ? ticks_for_ms(QG_RATE_CHECK_MS) : 10)
#define BG_QUIET_MAX ticks_for_ms(40)   /* background silent this long: stop feeding the watchdog */
#define DEG2RAD 0.0174532925f
/* lowest U1 the laws are built for: min_thrust_ratio x m g */
#ifdef QG_CTRL_MIN_THRUST_RATIO
#define U1_MIN ((QG_CTRL_MIN_THRUST_RATIO) * (QG_PARAM_m) * (QG_PARAM_g))
#else
#define U1_MIN 0.0f
#endif
/* accelerometer correction period in ticks (background job): [estimator] acc_rate_hz at the law's rate */
#define ACC_DIV QG_EST_ACC_DIV
/* the spool's ramps, one step a tick: 0 to 1 in at most QG_SPOOL_TIME_S (a constant, folded) */
#define SPOOL_STEP ((uint16_t)((float)QG_SPOOL_ONE / ((QG_SPOOL_TIME_S) * (float)(QG_INNER_RATE_HZ)) + 1.0f))
#define CMD_ARM_DISARM 400          /* MAV_CMD_COMPONENT_ARM_DISARM */
#define CMD_PREFLIGHT_CALIBRATION 241   /* param5 = 2: board level (the accelerometer's offset) */
#define CMD_PREFLIGHT_STORAGE 245       /* param1 = 2: erase the stored level calibration */
#define CMD_DO_MOTOR_TEST 209           /* one motor, disarmed, bounded (qg_motortest.c) */
#define RESULT_ACCEPTED 0           /* MAV_RESULT_ACCEPTED */
#define RESULT_REJECTED 1           /* MAV_RESULT_TEMPORARILY_REJECTED */

#define DISARM_MASK (QG_FAULT_IMU_TIMEOUT | QG_FAULT_IMU_NACK | QG_FAULT_WHOAMI | QG_FAULT_IMU_FROZEN | \
                     QG_FAULT_TILT | QG_FAULT_LAW_INVALID | QG_FAULT_HEARTBEAT | QG_FAULT_RATE_REFUSED | \
                     QG_FAULT_POSITION_LOST)

static volatile uint32_t g_tick;
volatile uint8_t qg_part;          /* part now running: 0 idle, 1 imu, 2 est, 3 law, 4 mix, 5 tlm (PIL profiler) */
static void tick(uint32_t tk);
static void start_imu_burst(void);
#if !QG_BENCH_MODE
static void advance_flight_inputs(uint32_t tk);
#endif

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

ISR(TIMER1_COMPB_vect) { start_imu_burst(); }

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
qg_memory_t qg_platform_memory;              /* the law's memory (named for fault injection) */
qg_spool_t qg_spool;                         /* the motors' spool state (named: PIL reads it) */
static uint8_t sp_takeoff;                   /* the latched setpoint asks for take-off (tick) */
static qg_command_t cmd;
static qg_estimator_t est;
static qg_imu_sample_t imu;

static uint8_t running;                       /* calibration done */
static uint8_t armed;
static uint32_t last_tick;
static uint32_t now_ms;                 /* chip time base of all telemetry; read by name (avr-nm + peek) in host tests */
static uint16_t ms_acc;
static uint16_t calib_n, calib_attempts;
static int32_t gsum[3];                 /* gyro counts: integer sums, no float in the tick */
static int16_t gmin[3], gmax[3];
static uint16_t imu_fail_n, frozen_n, whoami_bad_n, whoami_div, outer_div;
static uint8_t imu_last_err;
static uint16_t imu_errors;
static uint8_t imu_fresh;
static uint8_t whoami_next;               /* this period's WHO_AM_I read is due */
static volatile uint8_t whoami_bg;        /* ... and left to the background (see background()) */
static volatile uint8_t burst_started;    /* compare B came in this period */
/* accelerometer angles: the tick hands a sample to the background, which hands back angles */
static int16_t acc_copy[3];               /* raw counts */
static qg_est_acc_t acc_ang;
static volatile uint8_t acc_state;        /* 0 idle, 1 sample waiting, 2 angles ready */
static uint32_t mocap_last_clock;         /* the last ATT_POS_MOCAP's stamp (its period: mocap_gain) */
static uint8_t mocap_seen;
static uint32_t acc_tick, last_correction_tick;
static uint32_t faults_active, faults_latched, faults_reported, faults_boot;
static uint8_t law_valid = 1;
static uint32_t overruns;
/* The attitude reference: the background prepares it from the host's setpoint (clamped, thrust
   -> U1, converted to the law's format: four conversions, ~1k cycles, kept out of the tick) and
   the tick latches it at QG_OUTER_RATE_HZ; ref_* are its floats (telemetry). */
typedef struct {
    float f[4];                           /* phi_d, theta_d, psi_d, U1 */
    qg_attitude_reference_t a;
    uint8_t takeoff;                      /* thrust >= [firmware] takeoff_thrust: spool up */
} setpoint_t;
static setpoint_t sp_next;                /* background-written, published with sp_ready */
static volatile uint8_t sp_ready, sp_wanted;
static qg_attitude_reference_t aref;      /* what the law flies (tick) */
static float ref_phi, ref_theta, ref_psi, ref_u1 = U1_MIN;
static volatile uint8_t ack_pending;      /* COMMAND_ACK result + 1, sent by the background */
static volatile uint16_t ack_command;     /* ... of this command */
/* Level calibration (MAV_CMD_PREFLIGHT_CALIBRATION, param5 = 2): disarmed and still, the mean
   accelerometer over QG_CALIB_MS less 1 g on z is the board's offset; applied at once, sent
   to the host (NAMED_VALUE_FLOAT acc_off_x/y/z, m/s^2) and stored in EEPROM (qg_store.h), which
   the next boots apply over the config's [estimator] acc_offset */
enum { LV_IDLE, LV_MEASURING, LV_DONE, LV_FAILED };
static volatile uint8_t level_state;
static uint16_t level_n;
static int32_t level_sum[3];
static int16_t level_off[3];
static volatile uint8_t ee_erase_wanted;  /* tick -> background: MAV_CMD_PREFLIGHT_STORAGE accepted */
static uint8_t ee_done_text;              /* what to say when the write under way ends */
static uint8_t ee_loaded;                 /* the offset came from EEPROM: say so once the host is there */
#if !QG_BENCH_MODE
/* Flight mode: the law's position/velocity state and its reference at each tick's own time,
   without float in the tick. For each new host fix (100 Hz) or trajectory point (10 Hz) the
   background carries it to the next tick's compare match by its derivatives and converts the
   values and their per-tick increments to the law's format once; the tick latches the newest and
   then steps it by the increments (raw adds: the increments share their element's format). */
typedef struct {
    qg_state_t x, dx;                     /* x 0..5 at tick `at`; dx 0..2: per tick (velocity x period) */
    float f[6];                           /* the floats at `at` (telemetry) */
    uint32_t at;
} fix_in_t;
typedef struct {
    qg_reference_t r, dr, ddr;            /* r at tick `at`; dr 0..7 per tick; ddr 0..2: dr's per tick */
    float rf[12];
    uint32_t at;
} ref_in_t;
static fix_in_t fix_next, fix_cur;        /* next: background-written, published with its flag */
static ref_in_t ref_next, ref_cur;        /* cur: what the law flies (tick only) */
static volatile uint8_t fix_ready, ref_ready;
static volatile uint32_t fix_ms;          /* now_ms of the last fix (the tick's freshness check) */
static volatile uint8_t have_fix;
static uint8_t have_target;
#define FIX_HOLD_TICKS ticks_for_ms(QG_POSITION_TIMEOUT_MS)   /* then fault 512 disarms */
#define REF_HOLD_TICKS ticks_for_ms(500)  /* no trajectory point for 0.5 s: hold the last point */
#endif

/* cycle budget per part: max over the current 1 s window, and the last window's */
enum { P_IMU, P_EST, P_LAW, P_MIX, P_TLM, P_LOOP, P_N };
static uint32_t part_max[P_N], part_report[P_N], loop_max_200ms, loop_report_200ms;
/* the tick's four parts in Timer1 counts (16 bits: a part is shorter than a period); only
   the tick writes them, so no ATOMIC block; part_max[] gets them once a second */
static uint16_t part_max_t1[P_TLM];
static uint16_t ms_to_200, ms_to_1000;
static uint16_t bg_starved_ticks;        /* ticks with a telemetry frame 200 ms overdue */
static volatile uint32_t tick_busy;      /* cycles spent in ticks since boot */
static volatile uint32_t idle_cycles;    /* cycles the background found nothing to do */
static volatile uint8_t bg_alive;        /* set by every background pass, cleared by the tick */
static uint16_t bg_quiet;
/* start-up rate check (check_rate()): two measuring windows, the second after the calibration */
enum { CK_WAIT1, CK_WINDOW1, CK_WAIT2, CK_WINDOW2, CK_DONE };
#define CHECK_WINDOW() (check_state == CK_WINDOW1 || check_state == CK_WINDOW2)
static uint8_t check_state;
static uint16_t check_n;
static uint32_t check_max, check_ovr, check_c0, check_idle0;
static uint8_t check_retries;           /* second windows repeated for a busy background */

/* telemetry schedule (background only) */
enum { M_HB, M_ATT, M_ATT_T, M_SERVO, M_U234, M_U1, M_LOOP, M_OVR, M_SYS, M_CYC, M_POS, M_TGT, M_SPOOL, M_N };
#if QG_BENCH_MODE
#define FLIGHT_MS 60000U                 /* M_POS, M_TGT: flight mode only (a no-op here) */
#define ATT_T_MS 40U
#else
#define FLIGHT_MS 100U
#define ATT_T_MS 100U                    /* a new attitude target every frame: its trig costs ~25k cycles */
#endif
static const uint16_t m_default_ms[M_N] = {1000, 20, ATT_T_MS, 40, 40, 40, 200, 200, 500, 1000, FLIGHT_MS, FLIGHT_MS, 100};
static uint16_t m_period_ms[M_N];        /* SET_MESSAGE_INTERVAL: 0 is off */
/* each stream's MAVLink message (the ids of common.xml) */
static const uint16_t m_msgid[M_N] = {0 /* HEARTBEAT */, 30 /* ATTITUDE */, 83 /* ATTITUDE_TARGET */,
                                      36 /* SERVO_OUTPUT_RAW */, 250 /* DEBUG_VECT */, 251, 251, 251 /* NAMED_VALUE_FLOAT */,
                                      1 /* SYS_STATUS */, 251, 32 /* LOCAL_POSITION_NED */, 85 /* POSITION_TARGET_LOCAL_NED */,
                                      251 /* NAMED_VALUE_FLOAT spool */};
static uint32_t m_due[M_N];
static volatile uint32_t oldest_due;     /* earliest m_due[], published for the tick's starvation count */
uint32_t qg_tlm_cycles[M_N];             /* max cycles per message type (read by the PIL harness) */
static uint8_t cyc_index;
static uint8_t text_pending[8];
static volatile uint8_t text_head, text_len;

static const char t_imu_timeout[] PROGMEM = "FAULT imu timeout/bus stuck";
static const char t_imu_nack[] PROGMEM = "FAULT imu nack";
static const char t_whoami[] PROGMEM = "FAULT imu WHO_AM_I mismatch";
static const char t_frozen[] PROGMEM = "FAULT imu frozen data";
static const char t_tilt[] PROGMEM = "FAULT tilt limit";
static const char t_law[] PROGMEM = "FAULT law output invalid";
static const char t_hb[] PROGMEM = "FAULT host heartbeat lost";
static const char t_rate[] PROGMEM = "FAULT loop rate refused";
static const char t_wdt[] PROGMEM = "reset by watchdog";
static const char t_pos[] PROGMEM = "FAULT host position lost";
static const char t_armed[] PROGMEM = "armed";
static const char t_disarmed[] PROGMEM = "disarmed";
static const char t_deny[] PROGMEM = "arm denied: not level/throttle/faults";
static const char t_calib[] PROGMEM = "gyro calibrated";
static const char t_notstill[] PROGMEM = "calibration: not still, retrying";
static const char t_boot[] PROGMEM = "quadgen " QG_LAW_NAME " boot";
static const char t_level[] PROGMEM = "level calibrated: acc_offset sent";
static const char t_level_fail[] PROGMEM = "level calibration: not still or not level, not applied";
static const char t_ee_loaded[] PROGMEM = "level: acc_offset from EEPROM";
static const char t_ee_stored[] PROGMEM = "level: acc_offset stored in EEPROM";
static const char t_ee_erased[] PROGMEM = "level: EEPROM record erased, config acc_offset after reset";
static const char t_rate_busy[] PROGMEM = "rate check: background busy (link?), repeating";
static const char t_who_unknown[] PROGMEM = "imu WHO_AM_I 0x?? unknown: not MPU-6050/6500/92x0";   /* ?? = the byte */
static const char t_mount[] PROGMEM = "imu mount: gravity not down, check [imu] rotation";
static const char *const texts[] PROGMEM = {t_imu_timeout, t_imu_nack, t_whoami, t_frozen, t_tilt, t_law, t_hb,
                                            t_rate, t_wdt, t_pos, t_armed, t_disarmed, t_deny, t_calib, t_notstill, t_boot, t_level, t_level_fail,
                                            t_ee_loaded, t_ee_stored, t_ee_erased, t_rate_busy, t_mount, t_who_unknown};
enum { TX_ARMED = QG_N_FAULTS, TX_DISARMED, TX_DENY, TX_CALIB, TX_NOTSTILL, TX_BOOT, TX_LEVEL, TX_LEVEL_FAIL,
       TX_EE_LOADED, TX_EE_STORED, TX_EE_ERASED, TX_RATE_BUSY, TX_MOUNT, TX_WHO_UNKNOWN };
static uint8_t who_unknown;               /* the WHO_AM_I byte that was not one of the family */

static void say(uint8_t id)   /* tick (or set-up) context: the background sends it */
{
    if (text_len < sizeof text_pending) {
        text_pending[(text_head + text_len) % sizeof text_pending] = id;
        text_len++;
    }
}

/* cycles since the start of tick t0 */
static uint32_t cycles_since(uint32_t t0)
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

/* Timer1 now, inside the tick: a plain read (no ATOMIC block; no interrupt reads a 16-bit
   Timer1 register, so its TEMP byte is not shared). From a to b within one period: a part that
   spans a compare match is an overrun (counted, refused by the rate check) and reads modulo
   the period. */
static inline uint16_t t1_now(void) { return TCNT1; }
static inline uint16_t t1_span(uint16_t a, uint16_t b)
{
    return b >= a ? (uint16_t)(b - a) : (uint16_t)(b + (T1_TOP + 1U) - a);
}

static uint32_t rd32(const volatile uint32_t *p)   /* a tick-written word, read whole */
{
    uint32_t v;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { v = *p; }
    return v;
}

static void disarm(void)
{
    if (armed)
        say(TX_DISARMED);
    armed = 0;
    qg_esc_off();
}

static void update_faults(void)
{
    uint32_t a = faults_boot;
    uint8_t i;
    if (imu_fail_n >= IMU_FAIL_N)
        a |= imu_last_err == QG_TWI_NACK ? QG_FAULT_IMU_NACK : QG_FAULT_IMU_TIMEOUT;
    if (frozen_n >= IMU_FROZEN_N) a |= QG_FAULT_IMU_FROZEN;
    if (whoami_bad_n >= 2) a |= QG_FAULT_WHOAMI;
    if (running && qg_estimator_beyond_limit(&est, &qg_settings.tilt))
        a |= QG_FAULT_TILT;
    if (!law_valid) a |= QG_FAULT_LAW_INVALID;
    if (qg_settings.hb_timeout_ms && qg_tlm.hb_seen && (now_ms - qg_tlm.hb_last_ms) > qg_settings.hb_timeout_ms)
        a |= QG_FAULT_HEARTBEAT;
#if !QG_BENCH_MODE
    if (!have_fix || (now_ms - fix_ms) > QG_POSITION_TIMEOUT_MS)
        a |= QG_FAULT_POSITION_LOST;
#endif
    faults_active = a;
    faults_latched |= a;
    if (a & ~faults_reported) {               /* a new fault: name it once */
        for (i = 0; i < QG_N_FAULTS; i++) {
            uint32_t bit = 1UL << i;
            if ((a & bit) && !(faults_reported & bit))
                say(i);
        }
    }
    faults_reported = a;
    if (armed && (a & DISARM_MASK))
        disarm();
}

/* One still window of CALIB_TICKS fresh samples, shared by the gyro calibration (sums the gyro,
 * first word 4) and the level calibration (sums the accelerometer, word 0): sum[] of the three
 * words from word k0 on, and the gyro's spread. *n counts the samples (0 starts a window). */
enum { WIN_OPEN, WIN_STILL, WIN_MOVED };
static uint8_t still_window_add(uint16_t *n, int32_t sum[3], uint8_t k0)
{
    uint8_t i;
    for (i = 0; i < 3; i++) {
        int16_t g = qg_imu_raw(&imu, (uint8_t)(4 + i));
        if (*n == 0) {
            sum[i] = 0;
            gmin[i] = gmax[i] = g;
        }
        sum[i] += qg_imu_raw(&imu, (uint8_t)(k0 + i));
        if (g < gmin[i]) gmin[i] = g;
        if (g > gmax[i]) gmax[i] = g;
    }
    if (++*n < CALIB_TICKS)
        return WIN_OPEN;
    for (i = 0; i < 3; i++)
        if ((float)(gmax[i] - gmin[i]) * qg_imu_gyro_scale() > QG_CALIB_MAX_GYRO_SPREAD)
            return WIN_MOVED;
    return WIN_STILL;
}

static void queue_ack(uint16_t command, uint8_t result)   /* tick: the background sends it */
{
    ack_command = command;
    ack_pending = (uint8_t)(result + 1);
}

/* tick: a level calibration may start when calibrated, disarmed and not already measuring */
static void handle_level_request(void)
{
    qg_tlm.level_request = 0;
    if (!running || armed || level_state == LV_MEASURING) {
        queue_ack(CMD_PREFLIGHT_CALIBRATION, RESULT_REJECTED);
        return;
    }
    level_n = 0;
    level_state = LV_MEASURING;
    queue_ack(CMD_PREFLIGHT_CALIBRATION, RESULT_ACCEPTED);
}

/* tick, with a fresh sample: sum the raw accelerometer, watch the gyro for stillness */
static void level_step(void)
{
    uint8_t i, w = still_window_add(&level_n, level_sum, 0);
    if (w == WIN_OPEN)
        return;
    if (w == WIN_MOVED) {
        level_state = LV_FAILED;
        return;
    }
    for (i = 0; i < 3; i++) {   /* rounded mean; 1 g on z: 16384 counts at 2 g full scale */
        int32_t s = level_sum[i] - (i == 2 ? (int32_t)(16384L >> QG_MPU_ACCEL_FS) * (int32_t)CALIB_TICKS : 0);
        s = (s + (s >= 0 ? (int32_t)CALIB_TICKS / 2 : -(int32_t)CALIB_TICKS / 2)) / (int32_t)CALIB_TICKS;
        if (s > QG_LEVEL_MAX_COUNTS || s < -QG_LEVEL_MAX_COUNTS) {   /* beyond 1/8 g: not level */
            level_state = LV_FAILED;
            return;
        }
        level_off[i] = (int16_t)s;
    }
    level_state = LV_DONE;
}

/* tick: erasing the stored calibration is refused armed (the same rule as measuring it) */
static void handle_storage_request(void)
{
    qg_tlm.storage_request = 0;
    if (armed) {
        queue_ack(CMD_PREFLIGHT_STORAGE, RESULT_REJECTED);
        return;
    }
    ee_erase_wanted = 1;
    queue_ack(CMD_PREFLIGHT_STORAGE, RESULT_ACCEPTED);
}

/* arming would be accepted now (tick, or the background with interrupts off): calibrated, the
   rate check passed, level, thrust 0, no level calibration under way, no fault that disarms, a
   ground station's heartbeat (unless its timeout is off), flight mode: a trajectory point */
static uint8_t armable(void)
{
    uint8_t ok = running && check_state == CK_DONE && qg_tlm_available && qg_tlm.thrust == 0.0f &&
                 !qg_estimator_beyond_limit(&est, &qg_settings.arm_level) && level_state != LV_MEASURING &&
                 !(faults_active & DISARM_MASK) && qg_esccal_state(now_ms) == QG_ESCCAL_OFF;
    if (qg_settings.hb_timeout_ms)
        ok = ok && qg_tlm.hb_seen;
#if !QG_BENCH_MODE
    ok = ok && have_target;               /* a fix too: no fix is fault 512 */
#endif
    return ok;
}

static void handle_arm_request(void)
{
    uint8_t req = qg_tlm.arm_request;
    qg_tlm.arm_request = 0;
    if (req == 2) {
        disarm();
        queue_ack(CMD_ARM_DISARM, RESULT_ACCEPTED);
        return;
    }
    if (req != 1)
        return;
    if (armed) {
        queue_ack(CMD_ARM_DISARM, RESULT_ACCEPTED);
        return;
    }
    {
        if (armable()) {
            faults_latched = faults_active;
            qg_law_init(&qg_platform_memory);
            law_valid = 1;
            ref_phi = ref_theta = 0.0f;
            ref_psi = qg_tlm.psi_d;
            qg_attitude_reference_elem_from_float(&aref, 0, ref_phi);
            qg_attitude_reference_elem_from_float(&aref, 1, ref_theta);
            qg_attitude_reference_elem_from_float(&aref, 2, ref_psi);
            sp_wanted = 1;                /* the host's setpoint again at the next latch */
            qg_motortest_stop();          /* arming ends a motor test */
            armed = 1;
            say(TX_ARMED);
            queue_ack(CMD_ARM_DISARM, RESULT_ACCEPTED);
        } else {
            say(TX_DENY);
            queue_ack(CMD_ARM_DISARM, RESULT_REJECTED);
        }
    }
}

/* compare B, IMU_LEAD_CYC before the tick: the burst runs on TWI interrupts from here */
static void start_imu_burst(void)
{
    qg_imu_request();
    burst_started = 1;
}

/* the sample the burst started by compare B read (see IMU_LEAD_CYC) */
static void read_imu(void)
{
    int16_t who;
    qg_twi_status_t st = qg_imu_collect(&imu, &who);
    burst_started = 0;
    imu_fresh = 0;
    if (st == QG_TWI_OK) {
        imu_fail_n = 0;
        if (qg_imu_same_as_last(&imu)) {
            if (frozen_n < 0xFFFF) frozen_n++;
        } else {
            frozen_n = 0;
        }
        imu_fresh = frozen_n < IMU_FROZEN_N;
        if (who >= 0)
            whoami_bad_n = who == qg_imu_who_accepted() ? 0 : (uint16_t)(whoami_bad_n + 1);
    } else {
        imu_last_err = (uint8_t)st;
        imu_errors++;
        if (imu_fail_n < 0xFFFF) imu_fail_n++;
        if (st == QG_TWI_BUS_STUCK)
            qg_twi_recover();             /* here, not in compare B: it takes ~100 us */
    }
    whoami_next = 0;
    if (++whoami_div >= WHOAMI_DIV) {     /* from the start: the rate check sees its bus load */
        whoami_div = 0;
        whoami_next = 1;
    }
}

static void calibrate(void)
{
    uint8_t i, w;
    if (!imu_fresh) {
        calib_n = 0;               /* needs an unbroken still window */
        return;
    }
    if (!qg_imu_gravity_down(&imu)) {   /* chip mounted otherwise than [imu] rotation: never arms */
        static uint8_t mount_said;
        calib_n = 0;
        if (!mount_said) {
            mount_said = 1;
            say(TX_MOUNT);
        }
        return;
    }
    w = still_window_add(&calib_n, gsum, 4);
    if (w == WIN_OPEN)
        return;
    if (w == WIN_MOVED) {
        calib_n = 0;
        calib_attempts++;
        say(TX_NOTSTILL);
        return;
    }
    for (i = 0; i < 3; i++)
        est.gyro_bias[i] = (float)gsum[i] * (qg_imu_gyro_scale() / (float)CALIB_TICKS);
    qg_estimator_reset(&est, &imu);
    running = 1;
    say(TX_CALIB);
}

/* Start-up rate check, in two windows of CHECK_TICKS full ticks (QG_RATE_CHECK_MS): the first
 * from the first full tick (IMU sample, estimator, law, ESC map) on, so an impossible rate is
 * refused long before the 1 s calibration ends; the second right after the calibration, with
 * the estimator's flight path (corrections, the real state) that the calibration ticks do not
 * run. In each: the longest tick plus 10 % (flight moves the float arithmetic's operands, the
 * rig sits still here) within QG_LOOP_BUDGET_PCT of the period and no tick missed (the first
 * overrun refuses at once); in the second also at least QG_IDLE_MIN_PCT of the CPU left idle by
 * the background (telemetry, RX: its average load, measured in the steady state, not in the
 * boot's backlog of texts and frames). Else the rate is refused (fault 128, never arms). Arming
 * waits for both. The idle share alone falling short repeats the second window, up to
 * QG_IDLE_RETRIES times: the background's load includes the link's, which the host sets (a wire
 * full of bytes takes ~15 % of the CPU at 115200 baud), and a burst of it at boot is no reason
 * to refuse the loop's rate for the whole power cycle; a load that lasts still refuses. In a
 * window the disarmed tick does an armed tick's work (setpoint latch, the law with its
 * integrators running, the ESC values); only the pins stay off. */
static void check_rate(uint32_t loop_cycles)
{
    if (check_state == CK_DONE || !imu_fresh)
        return;
    /* the second window opens two ticks after the calibration's last one, which may overrun
       once (its estimator reset) while disarmed: that is not the loop's steady state */
    if (check_state == CK_WAIT1 || (check_state == CK_WAIT2 && running && ++check_n > 2)) {
        check_state++;
        check_n = 0;
        check_max = 0;
        check_ovr = overruns;
        check_c0 = cycles_since(0);
        check_idle0 = idle_cycles;
        return;
    }
    if (check_state == CK_WAIT2)
        return;
    if (loop_cycles > check_max)
        check_max = loop_cycles;
    if (++check_n < CHECK_TICKS && overruns == check_ovr)
        return;
    {
        uint32_t window = cycles_since(0) - check_c0, idle = idle_cycles - check_idle0;
        uint8_t slow = overruns != check_ovr || check_max + check_max / 10UL > PERIOD_CYC / 100UL * QG_LOOP_BUDGET_PCT;
        uint8_t busy = check_state == CK_WINDOW2 && idle < window / 100UL * QG_IDLE_MIN_PCT;
        if (busy && !slow && check_retries < QG_IDLE_RETRIES) {
            if (check_retries++ == 0)
                say(TX_RATE_BUSY);
            check_state = CK_WAIT2;    /* the next tick opens the window again (++check_n > 2) */
            check_n = 2;
            return;
        }
        if (slow || busy) {
            faults_boot |= QG_FAULT_RATE_REFUSED;
            check_state = CK_DONE;
            return;
        }
    }
    check_state++;
    check_n = 0;
}

static void run_law(void)
{
    if (faults_boot & QG_FAULT_RATE_REFUSED) {   /* never armed: free the CPU for telemetry */
        memset(&cmd, 0, sizeof cmd);
        law_valid = 1;
        return;
    }
    qg_state_t x;
    uint8_t clamped;
#if QG_BENCH_MODE
    /* position and velocity are not measured on the bench: 0 (all-zero bits in both back ends);
       the attitude comes from the estimator in the law's own format (no conversion for a fixed law) */
    memset(&x, 0, sizeof x);
    clamped = qg_estimator_to_state(&est, &x);
    qg_attitude_step(&x, &aref, &qg_platform_memory, &cmd);
#else
    advance_flight_inputs(last_tick);
    x = fix_cur.x;
    clamped = qg_estimator_to_state(&est, &x);
    qg_law_step(&x, &ref_cur.r, &qg_platform_memory, &cmd);
#endif
    law_valid = (uint8_t)(qg_command_is_valid(&cmd) != 0 && !clamped);
    /* cmd: w2_1..w2_4 (6..9) go to the ESCs (mix()), U1..U4 to telemetry (converted by the
       background); phi_d, theta_d (4, 5) are not used */
    /* no integrator wind-up on the ground (disarmed, ground idle, spooling up: qg_spool.h);
       during the rate check they run as in flight (the outputs stay off) so that the check
       times flight-like arithmetic */
    qg_spool_update(&qg_spool, armed, sp_takeoff, SPOOL_STEP);
    if (qg_spool_holds_law(&qg_spool) && !CHECK_WINDOW())
        qg_law_init(&qg_platform_memory);
}

/* background (and set-up): the host's setpoint as the law's reference */
static void prepare_setpoint(void)
{
    const float lim = 0.8f * qg_settings.tilt_limit_rad;
    setpoint_t n;
    uint8_t i;
    float p = qg_tlm.phi_d, t = qg_tlm.theta_d;
    if (p > lim) p = lim;
    if (p < -lim) p = -lim;
    if (t > lim) t = lim;
    if (t < -lim) t = -lim;
    n.f[0] = p;
    n.f[1] = t;
    n.f[2] = qg_tlm.psi_d;
    n.f[3] = qg_tlm.thrust * 4.0f * QG_PARAM_b * QG_PARAM_omega_max * QG_PARAM_omega_max;
    if (n.f[3] < U1_MIN)
        n.f[3] = U1_MIN;     /* the law's declared envelope (the fixed back end clamps below it) */
    n.takeoff = qg_tlm.thrust >= QG_TAKEOFF_THRUST;
    for (i = 0; i < 4; i++)
        qg_attitude_reference_elem_from_float(&n.a, i, n.f[i]);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        sp_next = n;
        sp_ready = 1;
    }
}

uint32_t qg_tlm_clock(void) { return cycles_since(0); }

#if !QG_BENCH_MODE
#define TICK_S (1.0f / (float)(QG_INNER_RATE_HZ))

/* the blend weight a motion-capture sample of `period` s asks for, min(1, period / tau_s), over the
   generated blend's own (the accelerometer's period over tau_s); periods outside (0, 0.25] s (a
   first sample, a gap) count as one accelerometer period */
static float mocap_gain(float period)
{
    float k = period * (float)(1.0 / QG_EST_TAU_S);   /* constants folded: no division at run time */
    if (!(period > 0.0f && period <= 0.25f))
        return 1.0f;
    return (k < 1.0f ? k : 1.0f) * (float)(1.0 / QG_EST_BLEND_K);
}

/* seconds from the clock stamp c to the compare match of tick tk (cycles_since(0)'s clock) */
static float seconds_to_tick(uint32_t tk, uint32_t c)
{
    return (float)(int32_t)(tk * PERIOD_CYC - c) * (1.0f / (float)F_CPU);
}

/* background, after the parser: a new fix or trajectory point, prepared for the next tick */
static void take_host_samples(void)
{
    uint32_t tk;
    uint8_t i;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { tk = g_tick + 1; }
    if (qg_tlm.fix_new) {
        fix_in_t *n = &fix_next;
        const float *h = qg_tlm.fix;
        float dt = seconds_to_tick(tk, qg_tlm.fix_clock);
        qg_tlm.fix_new = 0;
        fix_ready = 0;                    /* (one not latched yet is replaced by this newer one) */
        for (i = 0; i < 3; i++) {
            n->f[i] = h[i] + h[3 + i] * dt;
            n->f[3 + i] = h[3 + i];
            qg_state_elem_from_float(&n->dx, i, h[3 + i] * TICK_S);
        }
        for (i = 0; i < 6; i++)
            qg_state_elem_from_float(&n->x, i, n->f[i]);
        n->at = tk;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            fix_ready = 1;
            fix_ms = now_ms;
            have_fix = 1;
        }
    }
    if (qg_tlm.mocap_new) {
        /* armed, the host's attitude takes the accelerometer's place in the estimator's blend,
           carried from its sample time to the next tick. The blend's weight QG_EST_BLEND_K is
           the accelerometer's correction period over tau_s; a motion-capture sample stands for
           its own period (the time since the last one), so its innovation is scaled by that
           period over the accelerometer's: the same time constant tau_s at any host rate */
        qg_est_acc_t a;
        qg_estimator_t e;
        float att[6], m[2], dt = seconds_to_tick(tk, qg_tlm.mocap_clock);
        float period = (float)(int32_t)(qg_tlm.mocap_clock - mocap_last_clock) * (1.0f / (float)F_CPU);
        float gain = mocap_seen ? mocap_gain(period) : 1.0f;
        qg_tlm.mocap_new = 0;
        mocap_last_clock = qg_tlm.mocap_clock;
        mocap_seen = 1;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { e = est; }
        qg_estimator_floats(&e, att);      /* carried to the tick by the estimate's own rates */
        for (i = 0; i < 2; i++) {
            float x = att[i] + att[3 + i] * TICK_S;   /* the estimate at that tick */
            m[i] = x + gain * (qg_tlm.mocap_att[i] + att[3 + i] * dt - x);
        }
        if (armed && qg_estimator_angles_from_float(m[0], m[1], &a)) {
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
                if (acc_state == 0) {
                    acc_ang = a;
                    acc_state = 2;
                }
            }
        }
    }
    if (qg_tlm.target_new) {
        ref_in_t *n = &ref_next;
        const float *h = qg_tlm.target;   /* x y z psi, dx dy dz dpsi, ddx ddy ddz ddpsi */
        float dt = seconds_to_tick(tk, qg_tlm.target_clock);
        qg_tlm.target_new = 0;
        ref_ready = 0;
        for (i = 0; i < 3; i++) {
            float v = h[4 + i] + h[8 + i] * dt, a = h[8 + i];
            n->rf[i] = h[i] + (h[4 + i] + 0.5f * a * dt) * dt;
            n->rf[4 + i] = v;
            n->rf[8 + i] = a;
            /* p(k+1) = p(k) + v(k) T + a T^2/2, v(k+1) = v(k) + a T: exact for a constant a */
            qg_reference_elem_from_float(&n->dr, i, (v + 0.5f * a * TICK_S) * TICK_S);
            qg_reference_elem_from_float(&n->ddr, i, a * TICK_S * TICK_S);
            qg_reference_elem_from_float(&n->dr, (uint8_t)(4 + i), a * TICK_S);
        }
        n->rf[3] = h[3] + h[7] * dt;
        n->rf[7] = h[7];
        n->rf[11] = h[11];
        qg_reference_elem_from_float(&n->dr, 3, h[7] * TICK_S);
        qg_reference_elem_from_float(&n->dr, 7, h[11] * TICK_S);
        for (i = 0; i < 12; i++)
            qg_reference_elem_from_float(&n->r, i, n->rf[i]);
        n->at = tk;
        have_target = 1;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { ref_ready = 1; }
    }
}

/* tick: the newest prepared fix and trajectory point, stepped to tick tk (one step normally, more
   after an overrun; the fix holds after FIX_HOLD_TICKS, the trajectory stops at its last point
   after REF_HOLD_TICKS) */
static void advance_flight_inputs(uint32_t tk)
{
    uint8_t i, n;
    if (fix_ready) {                      /* the background never preempts the tick: no tearing */
        fix_cur = fix_next;
        fix_ready = 0;
    }
    if (ref_ready) {
        ref_cur = ref_next;
        ref_ready = 0;
    }
    for (n = 0; (int32_t)(tk - fix_cur.at) > 0 && n < 8; n++) {
        if (tk - fix_cur.at > FIX_HOLD_TICKS)
            break;
        for (i = 0; i < 3; i++)
            fix_cur.x.v[i] += fix_cur.dx.v[i];
        fix_cur.at++;
    }
    for (n = 0; (int32_t)(tk - ref_cur.at) > 0 && n < 8; n++) {
        if (tk - ref_cur.at > REF_HOLD_TICKS) {
            memset(&ref_cur.r.v[4], 0, 8 * sizeof ref_cur.r.v[0]);   /* hold: no velocity, no acceleration */
            memset(&ref_cur.dr, 0, sizeof ref_cur.dr);
            memset(&ref_cur.ddr, 0, sizeof ref_cur.ddr);
            break;
        }
        for (i = 0; i < 8; i++)
            ref_cur.r.v[i] += ref_cur.dr.v[i];
        for (i = 0; i < 3; i++)
            ref_cur.dr.v[i] += ref_cur.ddr.v[i];
        ref_cur.at++;
    }
}
#endif

/* tick: take the prepared reference, if there is a new one */
static void latch_setpoints(void)
{
    if (!sp_ready)
        return;
    ref_phi = sp_next.f[0];
    ref_theta = sp_next.f[1];
    ref_psi = sp_next.f[2];
    ref_u1 = sp_next.f[3];
    aref = sp_next.a;
    sp_takeoff = sp_next.takeoff;
    sp_ready = 0;
}

#if QG_NUMERIC_FIXED
static qg_esc_q_t esc_q[4];                  /* the ESC map on the law's raw w2 (no float) */
static void mix_init(void)
{
    qg_esc_q_init(&esc_q[0], QG_COMMAND_FRAC_BITS_6);
    qg_esc_q_init(&esc_q[1], QG_COMMAND_FRAC_BITS_7);
    qg_esc_q_init(&esc_q[2], QG_COMMAND_FRAC_BITS_8);
    qg_esc_q_init(&esc_q[3], QG_COMMAND_FRAC_BITS_9);
}
#define ESC_US(i) qg_esc_us_from_w2_q(&esc_q[i], cmd.v[6 + (i)])
#else
static void mix_init(void) {}
#define ESC_US(i) qg_esc_us_from_w2(cmd.v[6 + (i)])
#endif

static void mix(void)
{
    uint16_t us[4];
    uint8_t i;
    for (i = 0; i < 4; i++)             /* also disarmed: the rate check times an armed tick */
        us[i] = ESC_US(i);
    if (!armed || !law_valid) {
        if (armed)
            disarm();
        if (!armed && !(faults_active & DISARM_MASK) &&
            (qg_esccal_outputs(us, now_ms) || qg_motortest_outputs(us, now_ms))) {
            qg_esc_write_us(us);          /* an ESC calibration, or a motor test: bounded */
            return;
        }
        qg_esccal_stop();                 /* a fault ends them */
        qg_motortest_stop();
        qg_esc_off();
        return;
    }
    qg_spool_pulses(&qg_spool, us, QG_ESC_US_MIN, QG_IDLE_US);   /* ground idle, or the ramp */
    qg_esc_write_us(us);
}

/* ---- background (qg_platform_loop): preempted by the tick, so no job has to fit between
 * two ticks; a pass runs one job and returns ---- */

/* what a frame reads of the tick's state, copied with interrupts off: a frame never mixes two
   ticks and never sees a half-written word */
static struct {
    qg_estimator_t est;
    qg_command_t cmd;
    float ref[3];
    uint16_t esc[4];
#if !QG_BENCH_MODE
    float f[6], rf[12];
#endif
    uint32_t faults, loop_cyc, ovr, part[P_N], now, mode;
    int16_t gyro[3];
    uint16_t starved;
    uint8_t armed, armable, spool;
} snap;

/* only what message m reads: the interrupts-off time delays the next tick (and counts in it) */
static void snapshot(uint8_t m)
{
    uint8_t i;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        snap.now = now_ms;
        snap.faults = faults_latched | faults_active;
        snap.armed = armed;
        if (m == M_HB)
            snap.mode = (faults_active & DISARM_MASK) ? QG_MODE_FAILSAFE :
                        (!running || level_state == LV_MEASURING) ? QG_MODE_CALIBRATING :
                        QG_BENCH_MODE ? QG_MODE_BENCH : QG_MODE_FLIGHT;
        if (m == M_SYS)
            snap.armable = armable();
        switch (m) {
        case M_ATT:
            snap.est = est;
            for (i = 0; i < 3; i++)       /* the gyro's counts: their rates outside (interrupts on) */
                snap.gyro[i] = qg_imu_raw(&imu, (uint8_t)(4 + i));
            break;
#if QG_BENCH_MODE
        case M_ATT_T: snap.ref[0] = ref_phi; snap.ref[1] = ref_theta; snap.ref[2] = ref_psi; break;
#else
        case M_ATT_T: snap.cmd = cmd; snap.ref[2] = ref_cur.rf[3]; break;   /* phi_d, theta_d of the position loop */
        case M_POS: memcpy(snap.f, fix_cur.f, sizeof snap.f); break;         /* the fix as latched */
        case M_TGT: memcpy(snap.rf, ref_cur.rf, sizeof snap.rf); break;
#endif
        case M_SERVO: memcpy(snap.esc, qg_esc_us, sizeof snap.esc); break;
        case M_U234: case M_U1: snap.cmd = cmd; break;
        case M_LOOP: snap.loop_cyc = loop_report_200ms; break;
        case M_OVR: snap.ovr = overruns; break;
        case M_SYS: snap.part[P_LOOP] = part_report[P_LOOP]; snap.starved = bg_starved_ticks; break;
        case M_CYC: memcpy(snap.part, part_report, sizeof snap.part); break;
        case M_SPOOL: snap.spool = qg_spool.state; break;
        }
    }
}

static uint8_t send_one(uint8_t m)
{
    static const char *const cyc_names[P_N] = {"c_imu", "c_est", "c_law", "c_mix", "c_tlm", "c_loop"};
    float att[6];
    const uint32_t ms = snap.now;
    switch (m) {
    case M_HB: return qg_tlm_heartbeat(snap.armed, snap.mode, snap.faults, ms);
    case M_ATT: {
        float rates[3];                   /* the gyro's body rates, bias taken out */
        uint8_t i;
        for (i = 0; i < 3; i++)
            rates[i] = (float)snap.gyro[i] * qg_imu_gyro_scale() - snap.est.gyro_bias[i];
        qg_estimator_floats(&snap.est, att);
        return qg_tlm_attitude(ms, att, rates);
    }
#if QG_BENCH_MODE
    case M_ATT_T: return qg_tlm_attitude_target(ms, snap.ref[0], snap.ref[1], snap.ref[2], qg_tlm.thrust);
    case M_POS: case M_TGT: return 0;
#else
    case M_ATT_T:
        return qg_tlm_attitude_target(ms, qg_command_elem_to_float(&snap.cmd, 4), qg_command_elem_to_float(&snap.cmd, 5),
                                      snap.ref[2], qg_command_elem_to_float(&snap.cmd, 0) *
                                      (1.0f / (4.0f * QG_PARAM_b * QG_PARAM_omega_max * QG_PARAM_omega_max)));
    case M_POS: return qg_tlm_local_position(ms, snap.f);
    case M_TGT: return qg_tlm_position_target(ms, snap.rf);
#endif
    case M_SERVO: return qg_tlm_servo(ms, snap.esc);
    case M_U234:
        return qg_tlm_debug_vect(ms, "U234", qg_command_elem_to_float(&snap.cmd, 1),
                                 qg_command_elem_to_float(&snap.cmd, 2), qg_command_elem_to_float(&snap.cmd, 3));
    case M_U1: return qg_tlm_named_float(ms, "U1", qg_command_elem_to_float(&snap.cmd, 0));
    case M_LOOP: return qg_tlm_named_float(ms, "loop_us", (float)snap.loop_cyc * (1e6f / (float)F_CPU));
    case M_OVR: return qg_tlm_named_float(ms, "ovr", (float)snap.ovr);
    case M_SPOOL: return qg_tlm_named_float(ms, "spool", (float)snap.spool);
    case M_SYS: {
        uint32_t load = snap.part[P_LOOP] * 1000UL / PERIOD_CYC;
        return qg_tlm_sys_status((uint16_t)(load > 1000 ? 1000 : load), snap.starved, snap.faults,
                                 (uint8_t)((snap.armed ? QG_SYS_ARMED : 0) | (snap.armable ? QG_SYS_ARMABLE : 0)));
    }
    case M_CYC: {
        uint8_t i = cyc_index;
        cyc_index = (uint8_t)((cyc_index + 1) % P_N);
        if (cyc_index != 0)
            m_due[M_CYC] -= m_period_ms[M_CYC] - 10;   /* the six values 10 ms apart, once a second */
        return qg_tlm_named_float(ms, cyc_names[i], (float)snap.part[i]);
    }
    }
    return 0;
}

static uint8_t frame_due(uint32_t now)   /* 1 + the most overdue message, or 0 */
{
    uint8_t m, best = 0;
    int32_t late = -1;
    for (m = 0; m < M_N; m++) {
        int32_t d = (int32_t)(now - m_due[m]);
        if (!m_period_ms[m])
            continue;                     /* off */
        if (d >= 0 && d > late) {
            late = d;
            best = (uint8_t)(m + 1);
        }
    }
    return best;
}

static void publish_oldest_due(void)
{
    uint32_t o = m_due[0];                /* the heartbeat, never off */
    uint8_t m;
    for (m = 1; m < M_N; m++)
        if (m_period_ms[m] && (int32_t)(m_due[m] - o) < 0)
            o = m_due[m];
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { oldest_due = o; }
}

/* cycles of the background's own work since (c0, b0): wall time minus the ticks within (a
   tick counts from its compare match, which may come a few cycles before c0 was read) */
static uint32_t own_cycles(uint32_t c0, uint32_t b0)
{
    int32_t c = (int32_t)((cycles_since(0) - c0) - (rd32(&tick_busy) - b0));
    return c > 0 ? (uint32_t)c : 0;
}

static void send_text(void)
{
    char buf[50];
    uint8_t id;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        id = text_pending[text_head];
        text_head = (uint8_t)((text_head + 1) % sizeof text_pending);
        text_len--;
    }
    strncpy_P(buf, (const char *)pgm_read_word(&texts[id]), sizeof buf - 1);
    buf[sizeof buf - 1] = 0;
    if (id == TX_WHO_UNKNOWN) {           /* the byte read, in hex, at the "??" */
        static const char hex[] = "0123456789ABCDEF";
        char *at = strchr(buf, '?');
        if (at) {
            at[0] = hex[who_unknown >> 4];
            at[1] = hex[who_unknown & 15];
        }
    }
    qg_tlm_statustext(id < QG_N_FAULTS || id == TX_MOUNT || id == TX_WHO_UNKNOWN ? 2 : 6,
                      buf);                            /* MAV_SEVERITY_CRITICAL / INFO */
}

static void send_frame(uint8_t m, uint32_t now)
{
    m_due[m] += m_period_ms[m];
    if ((int32_t)(now - m_due[m]) > 0)
        m_due[m] = now + m_period_ms[m];    /* fell behind: no burst catch-up */
    snapshot(m);
    send_one(m);
    publish_oldest_due();
}

static void say_now(uint8_t id)   /* background: say() with the tick kept out */
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { say(id); }
}

/* background: the offset in use as NAMED_VALUE_FLOAT acc_off_x/y/z, m/s^2 */
static void send_acc_offset(const int16_t off[3])
{
    static const char *const names[3] = {"acc_off_x", "acc_off_y", "acc_off_z"};
    const float ms2_per_count = 9.80665f / (float)(16384L >> QG_MPU_ACCEL_FS);
    uint8_t i;
    for (i = 0; i < 3; i++)
        qg_tlm_named_float(rd32(&now_ms), names[i], (float)off[i] * ms2_per_count);
}

/* background: apply the level calibration's offset, send it and start storing it (or say it failed) */
static void report_level(void)
{
    qg_part = 5;
    if (level_state == LV_DONE) {
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { qg_estimator_set_acc_offset(level_off); }
        send_acc_offset(level_off);
        qg_store_save(level_off);
        ee_done_text = TX_EE_STORED;
    }
    say_now(level_state == LV_DONE ? TX_LEVEL : TX_LEVEL_FAIL);
    level_state = LV_IDLE;
    qg_part = 0;
}

/* background: the EEPROM record's work, one step a pass: the boot's report (once the host's
   heartbeat says the link is up, so a host that opens the port late still hears it), an erase
   to start, or one byte to write when the EEPROM is ready (~3.4 ms a byte on the chip: the
   passes between find it busy and go on). 0 when there was nothing to do. */
static uint8_t store_job(void)
{
    uint8_t r;
    if (ee_loaded && qg_tlm.hb_seen) {
        int16_t off[3];
        ee_loaded = 0;
        qg_part = 5;
        qg_estimator_get_acc_offset(off);
        send_acc_offset(off);
        say_now(TX_EE_LOADED);
        qg_part = 0;
        return 1;
    }
    if (ee_erase_wanted) {
        ee_erase_wanted = 0;
        qg_store_erase();
        ee_done_text = TX_EE_ERASED;
        return 1;
    }
    r = qg_store_step();
    if (r == QG_STORE_DONE)
        say_now(ee_done_text);
    return r != QG_STORE_IDLE;
}

/* one background job; 0 when there was nothing to do */
static uint8_t background(void)
{
    static uint32_t scanned_ms = 0xFFFFFFFFUL;
    uint32_t now = rd32(&now_ms), c0 = cycles_since(0), b0 = rd32(&tick_busy), c;
    uint8_t m, ack;
    if (whoami_bg) {
        /* WHO_AM_I from here, so its ~6 bus interrupts fall in the background, not in a tick:
           after this period's burst (chained if it is still on the bus), and only with the
           wire time left before the next tick (an abort mid-byte could leave SDA held low) */
        uint8_t go = 0;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            if (burst_started) {
                if (cycles_since(last_tick) + WHOAMI_CYC < PERIOD_CYC) {
                    qg_imu_request_whoami();
                    go = 1;
                }
                whoami_bg = 0;            /* read now, or too late: a later period reads it */
            }
        }
        if (go)
            return 1;
    }
#if QG_BENCH_MODE
    if (qg_tlm_rx_pending()) {
        qg_part = 5;
        qg_tlm_poll_rx(16, now);
#else
    if (qg_tlm_rx_due()) {                /* in batches (samples carry their own arrival stamps) */
        qg_part = 6;
        qg_tlm_poll_rx(32, now);
#endif
#if !QG_BENCH_MODE
        take_host_samples();
#endif
        qg_part = 0;
        return 1;
    }

    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        ack = ack_pending;
        ack_pending = 0;
    }
    if (ack) {
        qg_part = 5;
        qg_tlm_command_ack(ack_command, (uint8_t)(ack - 1));
        qg_part = 0;
        return 1;
    }
    if (level_state >= LV_DONE) {
        report_level();
        return 1;
    }
    if (store_job())
        return 1;
    if (qg_tlm_service()) {
        c = own_cycles(c0, b0);
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            if (c > part_max[P_TLM]) part_max[P_TLM] = c;
        }
        return 1;
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        m = (uint8_t)(sp_wanted | qg_tlm.setpoint_new);
        sp_wanted = 0;
        qg_tlm.setpoint_new = 0;
    }
    if (m) {
        qg_part = 3;
        prepare_setpoint();
        qg_part = 0;
        return 1;
    }
    if (acc_state == 1) {
        /* the tick reads the angles only once acc_state is 2, stored after them */
        qg_part = 2;
        acc_state = qg_estimator_accel_angles(acc_copy, &acc_ang) ? 2 : 0;
        qg_part = 0;
        return 1;
    }
    if (text_len) {
        qg_part = 5;
        send_text();
        qg_part = 0;
    } else if (now != scanned_ms && (m = frame_due(now)) != 0) {
        qg_part = 5;
        send_frame((uint8_t)(m - 1), now);
        qg_part = 0;
        c = own_cycles(c0, b0);
        if (c > qg_tlm_cycles[m - 1]) qg_tlm_cycles[m - 1] = c;
    } else {
        scanned_ms = now;                     /* nothing more due this millisecond */
        return 0;
    }
    c = own_cycles(c0, b0);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (c > part_max[P_TLM]) part_max[P_TLM] = c;
    }
    return 1;
}

void qg_platform_setup(void)
{
    uint8_t who = 0, i;
    qg_twi_status_t st;
    cli();
    qg_esc_init();                     /* motors safe first */
    qg_tlm_init();
    qg_twi_init();
    sei();
    if (qg_resetcause_watchdog(qg_mcusr)) {
        faults_boot |= QG_FAULT_WATCHDOG_RESET;
    }
    say(TX_BOOT);
    for (i = 0; i < 3; i++) {          /* bounded: three attempts */
        st = qg_imu_init((uint16_t)QG_INNER_RATE_HZ, &who);
        if (st == QG_TWI_OK)
            break;
    }
    if (st != QG_TWI_OK) {
        if (st == QG_TWI_ERROR && !qg_imu_family(who)) {
            whoami_bad_n = 2;
            who_unknown = who;
            say(TX_WHO_UNKNOWN);
        } else {
            imu_fail_n = IMU_FAIL_N;
            imu_last_err = (uint8_t)st;
        }
    }
    {
        int16_t off[3];                /* a stored level calibration beats the config's acc_offset */
        ee_loaded = qg_store_load(off);
        if (ee_loaded)
            qg_estimator_set_acc_offset(off);
    }
    qg_param_init();                   /* the settings: compiled, or the stored parameters */
    qg_law_init(&qg_platform_memory);
    mix_init();
    prepare_setpoint();                /* the first reference: level, U1 at the envelope's floor */
    latch_setpoints();
    for (i = 0; i < M_N; i++) {
        m_period_ms[i] = m_default_ms[i];
        m_due[i] = 5UL * i;            /* staggered */
    }
    publish_oldest_due();
    ms_to_200 = 200;
    ms_to_1000 = 1000;
    /* the wire cannot bring a sample each period (plus margin) at this rate: refused */
    if (IMU_LEAD_CYC >= PERIOD_CYC)
        faults_boot |= QG_FAULT_RATE_REFUSED;
    /* loop timer: compare A = the tick, compare B = the IMU burst ahead of it */
    TCCR1A = 0;
    TCCR1B = 0;
    TCNT1 = 0;
    OCR1A = T1_TOP;
    OCR1B = T1_COMPB;
    TIFR1 = (1 << OCF1A) | (1 << OCF1B);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { last_tick = g_tick; }
    start_imu_burst();                 /* the first tick's sample */
    qg_resetcause_wdt_start();
    TIMSK1 = (1 << OCIE1A) | (1 << OCIE1B);
    TCCR1B = (1 << WGM12) | T1_CS;
}

/* background: one job per pass; the idle passes are timed for the start-up rate check */
void qg_platform_loop(void)
{
    uint32_t c0 = cycles_since(0), b0 = rd32(&tick_busy);
    uint8_t worked = background();
    if (!worked) {
        uint32_t c = own_cycles(c0, b0);
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { idle_cycles += c; }
    }
    bg_alive = 1;
}

static void tick(uint32_t tk)
{
    uint32_t elapsed;
    uint16_t t0, t1, t2, t3, t4;
    uint8_t i;
    elapsed = tk - last_tick;
    if (elapsed > 1)
        overruns += elapsed - 1;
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
            now_ms++;
            ms_to_200--;
            ms_to_1000--;
        }
    }

    t0 = t1_now();
    qg_part = 1;
    read_imu();
    t1 = t1_now();
    qg_part = 2;
    if (imu_fresh) {
        /* during the calibration the estimator runs on a scratch copy, so the calibration
           window measures the whole pipeline for the start-up rate check */
        static qg_estimator_t scratch;
        uint8_t was_running = running;
        qg_estimator_t *e = was_running ? &est : &scratch;
        qg_estimator_update(e, &imu, (uint8_t)(elapsed > 255 ? 255 : elapsed));
        if (acc_state == 2) {
            qg_estimator_correct(e, &acc_ang);
            if (was_running) last_correction_tick = acc_tick;
            acc_state = 0;
        }
        /* in free flight the accelerometer measures the thrust, not gravity: corrections only on the
           bench and, in flight mode, while disarmed (on the ground); armed the gyro alone (and
           ATT_POS_MOCAP). A rate check window times the loop as in flight: no accelerometer job
           there either (with a float law it is ~7 % of the CPU: it refused 160 Hz that flies) */
        if (acc_state == 0 && tk - last_correction_tick >= ACC_DIV && (QG_BENCH_MODE || (!armed && !CHECK_WINDOW()))) {
            qg_estimator_acc_counts(&imu, acc_copy);
            if (was_running) acc_tick = tk;
            acc_state = 1;
        }
        if (level_state == LV_MEASURING)
            level_step();
        if (!was_running) {
            calibrate();
            if (acc_state == 1) last_correction_tick = tk;
        }
    }
    t2 = t1_now();
    qg_part = 3;
    if (++outer_div >= OUTER_DIV) {
        outer_div = 0;
        if (armed || CHECK_WINDOW())        /* timed by the rate check as in flight */
            latch_setpoints();
    }
    run_law();
    t3 = t1_now();
    qg_part = 4;
    if ((int32_t)(now_ms - oldest_due) > 200 && bg_starved_ticks < 0xFFFF)
        bg_starved_ticks++;
    if (qg_tlm.arm_request)
        handle_arm_request();
    if (qg_tlm.level_request)
        handle_level_request();
    if (qg_tlm.storage_request)
        handle_storage_request();
    if (qg_tlm.motor_test_request) {
        qg_tlm.motor_test_request = 0;
        queue_ack(CMD_DO_MOTOR_TEST, qg_motortest_start(qg_tlm.motor_test[0], qg_tlm.motor_test[1],
                                                        qg_tlm.motor_test[2], qg_tlm.motor_test[3],
                                                        armed || !running ||
                                                        qg_esccal_state(now_ms) != QG_ESCCAL_OFF, now_ms));
    }
    if (qg_tlm.esc_cal_request) {
        uint8_t confirm = qg_tlm.esc_cal_request == 2;
        qg_tlm.esc_cal_request = 0;
        queue_ack(CMD_PREFLIGHT_CALIBRATION, qg_esccal_request(confirm, armed || !running, now_ms));
    }
    update_faults();
    mix();
    t4 = t1_now();
    whoami_bg = whoami_next;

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
        uint32_t whole = cycles_since(tk);
        uint32_t loop = whole - (uint32_t)t0 * T1_PRESCALE;   /* c_loop: from the sample on */
        if (loop > part_max[P_LOOP]) part_max[P_LOOP] = loop;
        if (loop > loop_max_200ms) loop_max_200ms = loop;
        if ((int16_t)ms_to_200 <= 0) {
            ms_to_200 += 200;
            loop_report_200ms = loop_max_200ms;
            loop_max_200ms = 0;
        }
        if ((int16_t)ms_to_1000 <= 0) {
            ms_to_1000 += 1000;
            for (i = 0; i < P_TLM; i++) {
                part_max[i] = (uint32_t)part_max_t1[i] * T1_PRESCALE;
                part_max_t1[i] = 0;
            }
            memcpy(part_report, part_max, sizeof part_report);
            memset(part_max, 0, sizeof part_max);
        }
        check_rate(whole);
        tick_busy += whole;
    }
}


/* ---- for the MAVLink services (qg_platform.h): background context ---- */
uint8_t qg_platform_armed(void) { return armed; }

/* the streams' periods: the defaults are what the loop's budget is measured with (the start-up
   rate check, `quadgen bench --loop`) and fit the 115200-baud link, so a stream may go slower
   (up to 60 s) or off, not faster; the heartbeat is never off (ground stations time the link by it) */
uint8_t qg_platform_set_interval(uint32_t msgid, float interval_us)
{
    uint8_t m, found = 0;
    uint32_t ms;
    if (!(interval_us == -1.0f || interval_us == 0.0f || (interval_us >= 1000.0f && interval_us <= 60e6f)))
        return 2;                         /* MAV_RESULT_DENIED: not an interval */
    for (m = 0; m < M_N; m++) {
        if (m_msgid[m] != msgid)
            continue;
        found = 1;
        if (interval_us == -1.0f && m == M_HB)
            return 2;
        ms = interval_us == 0.0f ? m_default_ms[m] : interval_us < 0.0f ? 0 : (uint32_t)(interval_us / 1000.0f + 0.5f);
        if (ms && ms < m_default_ms[m]) {
            qg_tlm_say_interval_refused();
            return 2;
        }
    }
    if (!found)
        return 3;                         /* MAV_RESULT_UNSUPPORTED: not a stream of this board */
    for (m = 0; m < M_N; m++) {
        if (m_msgid[m] != msgid)
            continue;
        m_period_ms[m] = (uint16_t)(interval_us == 0.0f ? m_default_ms[m] : interval_us < 0.0f ? 0 :
                                    (uint32_t)(interval_us / 1000.0f + 0.5f));
        m_due[m] = rd32(&now_ms) + 1;
    }
    publish_oldest_due();
    return 0;                             /* MAV_RESULT_ACCEPTED */
}

int32_t qg_platform_get_interval(uint32_t msgid)
{
    uint8_t m;
    for (m = 0; m < M_N; m++)
        if (m_msgid[m] == msgid)
            return m_period_ms[m] ? (int32_t)m_period_ms[m] * 1000L : -1;
    return 0;
}

uint8_t qg_platform_request_message(uint32_t msgid)
{
    uint8_t m, found = 0;
    uint32_t now = rd32(&now_ms);
    for (m = 0; m < M_N; m++)
        if (m_msgid[m] == msgid) {
            m_due[m] = now;               /* the scheduler sends it next */
            found = 1;
        }
    publish_oldest_due();
    return found ? 0 : 3;
}
