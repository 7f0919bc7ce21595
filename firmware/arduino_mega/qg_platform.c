/* quadgen firmware platform: fixed-rate loop, IMU, estimator, law, mixer/ESC, arming,
 * failsafes and telemetry scheduling. Entry points in qg_platform.h; configuration in
 * qg_platform_config.h; telemetry contract in docs/telemetry.md. */
#include "qg_platform.h"
#include "qg_platform_config.h"
#include "qg_law.h"

#include "qg_esc.h"
#include "qg_estimator.h"
#include "qg_imu.h"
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
#define DEG2RAD 0.0174532925f
/* lowest U1 the laws are built for: min_thrust_ratio x m g */
#ifdef QG_CTRL_MIN_THRUST_RATIO
#define U1_MIN ((QG_CTRL_MIN_THRUST_RATIO) * (QG_PARAM_m) * (QG_PARAM_g))
#else
#define U1_MIN 0.0f
#endif
/* accelerometer correction period in ticks (background job): [estimator] acc_rate_hz at the law's rate */
#define ACC_DIV QG_EST_ACC_DIV
#define CMD_ARM_DISARM 400          /* MAV_CMD_COMPONENT_ARM_DISARM */
#define RESULT_ACCEPTED 0           /* MAV_RESULT_ACCEPTED */
#define RESULT_REJECTED 1           /* MAV_RESULT_TEMPORARILY_REJECTED */

#define DISARM_MASK (QG_FAULT_IMU_TIMEOUT | QG_FAULT_IMU_NACK | QG_FAULT_WHOAMI | QG_FAULT_IMU_FROZEN | \
                     QG_FAULT_TILT | QG_FAULT_LAW_INVALID | QG_FAULT_HEARTBEAT | QG_FAULT_RATE_REFUSED)

static inline float absf(float x) { return x < 0.0f ? -x : x; }   /* avr-libc's fabsf is double */

static volatile uint32_t g_tick;
ISR(TIMER1_COMPA_vect) { g_tick++; }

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
static qg_command_t cmd;
static qg_estimator_t est;
static qg_imu_sample_t imu;

static uint8_t running;                       /* calibration done */
static uint8_t armed;
static uint32_t last_tick;
static uint32_t now_ms;                 /* chip time base of all telemetry; read by name (avr-nm + peek) in host tests */
static uint16_t ms_acc;
static uint16_t calib_n, calib_attempts;
static float gsum[3], gmin[3], gmax[3];
static uint16_t imu_fail_n, frozen_n, whoami_bad_n, whoami_div, outer_div;
static uint8_t imu_last_err;
static uint16_t imu_errors;
static uint8_t imu_fresh;
static uint8_t whoami_due;
/* accelerometer angles: the tick hands a sample to the background, which hands back angles */
static int16_t acc_copy[3];               /* raw counts */
static qg_est_acc_t acc_ang;
static uint8_t acc_state;                 /* 0 idle, 1 sample waiting, 2 angles ready */
static uint32_t acc_tick, last_correction_tick;
static uint32_t faults_active, faults_latched, faults_reported, faults_boot;
static uint8_t law_valid = 1;
static uint32_t overruns;
static float ref_phi, ref_theta, ref_psi, ref_u1 = U1_MIN;
static float u[QG_NU];

/* cycle budget per part: last and max over the current 1 s window */
enum { P_IMU, P_EST, P_LAW, P_MIX, P_TLM, P_LOOP, P_N };
static uint32_t part_max[P_N], part_report[P_N], loop_max_200ms, loop_report_200ms, calib_loop_max;
static uint32_t calib_overruns;
static uint16_t calib_starved;
static uint32_t calib_imu_max;
#define IMU_BUS_CYCLES (17UL * 9UL * (F_CPU / (QG_TWI_HZ)))
static uint16_t bg_starved_ticks;        /* ticks with a telemetry frame 200 ms overdue */

/* telemetry schedule */
enum { M_HB, M_ATT, M_ATT_T, M_SERVO, M_U234, M_U1, M_LOOP, M_OVR, M_SYS, M_CYC, M_N };
static const uint16_t m_period_ms[M_N] = {1000, 20, 40, 40, 40, 40, 200, 200, 500, 1000};
static uint32_t m_due[M_N];
uint32_t qg_tlm_cycles[M_N];
volatile uint8_t qg_part;          /* part now running: 0 idle, 1 imu, 2 est, 3 law, 4 mix, 5 tlm (PIL profiler) */      /* max cycles per message type (read by the PIL harness) */
static uint8_t cyc_index;
static uint8_t text_pending[8];
static uint8_t text_head, text_len;

static const char t_imu_timeout[] PROGMEM = "FAULT imu timeout/bus stuck";
static const char t_imu_nack[] PROGMEM = "FAULT imu nack";
static const char t_whoami[] PROGMEM = "FAULT imu WHO_AM_I mismatch";
static const char t_frozen[] PROGMEM = "FAULT imu frozen data";
static const char t_tilt[] PROGMEM = "FAULT tilt limit";
static const char t_law[] PROGMEM = "FAULT law output invalid";
static const char t_hb[] PROGMEM = "FAULT host heartbeat lost";
static const char t_rate[] PROGMEM = "FAULT loop rate refused";
static const char t_wdt[] PROGMEM = "reset by watchdog";
static const char t_armed[] PROGMEM = "armed";
static const char t_disarmed[] PROGMEM = "disarmed";
static const char t_deny[] PROGMEM = "arm denied: not level/throttle/faults";
static const char t_calib[] PROGMEM = "gyro calibrated";
static const char t_notstill[] PROGMEM = "calibration: not still, retrying";
static const char t_boot[] PROGMEM = "quadgen " QG_LAW_NAME " boot";
static const char *const texts[] PROGMEM = {t_imu_timeout, t_imu_nack, t_whoami, t_frozen, t_tilt, t_law, t_hb,
                                            t_rate, t_wdt, t_armed, t_disarmed, t_deny, t_calib, t_notstill, t_boot};
enum { TX_ARMED = 9, TX_DISARMED, TX_DENY, TX_CALIB, TX_NOTSTILL, TX_BOOT };

static void say(uint8_t id)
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
    return (tk - t0) * PERIOD_CYC + (uint32_t)c * T1_PRESCALE;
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
    if (running && (absf(est.phi) > QG_TILT_LIMIT_DEG * DEG2RAD || absf(est.theta) > QG_TILT_LIMIT_DEG * DEG2RAD))
        a |= QG_FAULT_TILT;
    if (!law_valid) a |= QG_FAULT_LAW_INVALID;
#if QG_HEARTBEAT_TIMEOUT_MS > 0
    if (qg_tlm.hb_seen && (now_ms - qg_tlm.hb_last_ms) > QG_HEARTBEAT_TIMEOUT_MS)
        a |= QG_FAULT_HEARTBEAT;
#endif
    faults_active = a;
    faults_latched |= a;
    for (i = 0; i < 9; i++) {
        uint32_t bit = 1UL << i;
        if ((a & bit) && !(faults_reported & bit))
            say(i);
    }
    faults_reported = (faults_reported & a) | a;
    if (armed && (a & DISARM_MASK))
        disarm();
}

static void handle_arm_request(void)
{
    uint8_t req = qg_tlm.arm_request;
    qg_tlm.arm_request = 0;
    if (req == 2) {
        disarm();
        qg_tlm_command_ack(CMD_ARM_DISARM, RESULT_ACCEPTED);
        return;
    }
    if (req != 1)
        return;
    if (armed) {
        qg_tlm_command_ack(CMD_ARM_DISARM, RESULT_ACCEPTED);
        return;
    }
    {
        uint8_t level = absf(est.phi) < QG_ARM_LEVEL_DEG * DEG2RAD && absf(est.theta) < QG_ARM_LEVEL_DEG * DEG2RAD;
        uint8_t ok = running && qg_tlm_available && level && qg_tlm.thrust == 0.0f && !(faults_active & DISARM_MASK);
#if QG_HEARTBEAT_TIMEOUT_MS > 0
        ok = ok && qg_tlm.hb_seen;
#endif
        if (ok) {
            faults_latched = faults_active;
            qg_law_init(&qg_platform_memory);
            law_valid = 1;
            ref_phi = ref_theta = 0.0f;
            ref_psi = qg_tlm.psi_d;
            armed = 1;
            say(TX_ARMED);
            qg_tlm_command_ack(CMD_ARM_DISARM, RESULT_ACCEPTED);
        } else {
            say(TX_DENY);
            qg_tlm_command_ack(CMD_ARM_DISARM, RESULT_REJECTED);
        }
    }
}

static void read_imu(void)
{
    qg_twi_status_t st = qg_imu_read(&imu);
    imu_fresh = 0;
    if (st == QG_TWI_OK) {
        imu_fail_n = 0;
        if (qg_imu_same_as_last(&imu)) {
            if (frozen_n < 0xFFFF) frozen_n++;
        } else {
            frozen_n = 0;
        }
        imu_fresh = frozen_n < IMU_FROZEN_N;
    } else {
        imu_last_err = (uint8_t)st;
        imu_errors++;
        if (imu_fail_n < 0xFFFF) imu_fail_n++;
    }
    if (running && ++whoami_div >= WHOAMI_DIV) {
        whoami_div = 0;
        whoami_due = 1;                   /* checked in the background */
    }
}

static uint32_t bg_need(void);

static void calibrate(void)
{
    uint8_t i;
    if (!imu_fresh) {
        calib_n = 0;               /* needs an unbroken still window */
        return;
    }
    if (calib_n == 0) {
        for (i = 0; i < 3; i++) {
            gsum[i] = 0.0f;
            gmin[i] = gmax[i] = imu.gyro[i];
        }
        calib_loop_max = 0;
        calib_imu_max = 0;
        calib_overruns = overruns;
        calib_starved = bg_starved_ticks;
    }
    for (i = 0; i < 3; i++) {
        gsum[i] += imu.gyro[i];
        if (imu.gyro[i] < gmin[i]) gmin[i] = imu.gyro[i];
        if (imu.gyro[i] > gmax[i]) gmax[i] = imu.gyro[i];
    }
    if (++calib_n < CALIB_TICKS)
        return;
    for (i = 0; i < 3; i++) {
        if (gmax[i] - gmin[i] > QG_CALIB_MAX_GYRO_SPREAD) {
            calib_n = 0;
            calib_attempts++;
            say(TX_NOTSTILL);
            return;
        }
    }
    for (i = 0; i < 3; i++)
        est.gyro_bias[i] = gsum[i] / (float)CALIB_TICKS;
    qg_estimator_reset(&est, &imu);
    /* start-up rate check: the measured loop (calibration ran the whole pipeline) must fit */
    /* a simulator may move the TWI faster than the wire: never count less than the bus time
       of the 17-byte burst transaction (2 addresses + register + 14 data, 9 bits each) */
    if (calib_imu_max < IMU_BUS_CYCLES)
        calib_loop_max += IMU_BUS_CYCLES - calib_imu_max;
    if (calib_loop_max > PERIOD_CYC / 100UL * QG_LOOP_BUDGET_PCT || overruns != calib_overruns ||
        bg_starved_ticks != calib_starved ||
        calib_loop_max + calib_loop_max / 10UL + bg_need() > PERIOD_CYC)   /* 10 %: armed costs more */
        faults_boot |= QG_FAULT_RATE_REFUSED;
    running = 1;
    say(TX_CALIB);
}

static void run_law(void)
{
    uint8_t i;
    if (faults_boot & QG_FAULT_RATE_REFUSED) {   /* never armed: free the CPU for telemetry */
        memset(u, 0, sizeof u);
        law_valid = 1;
        return;
    }
    qg_state_t x;
    qg_attitude_reference_t a;
    uint8_t clamped;
    /* position and velocity are not estimated here: 0 (all-zero bits in both back ends); the
       attitude comes from the estimator in the law's own format (no conversion for a fixed law) */
    memset(&x, 0, sizeof x);
    clamped = qg_estimator_to_state(&est, &x);
    qg_attitude_reference_elem_from_float(&a, 0, ref_phi);
    qg_attitude_reference_elem_from_float(&a, 1, ref_theta);
    qg_attitude_reference_elem_from_float(&a, 2, ref_psi);
    qg_attitude_reference_elem_from_float(&a, 3, ref_u1);
    qg_attitude_step(&x, &a, &qg_platform_memory, &cmd);
    law_valid = (uint8_t)(qg_command_is_valid(&cmd) != 0 && !clamped);
    /* u: U1..U4 (telemetry) and w2_1..w2_4 (the ESCs); phi_d, theta_d (4, 5) are not used */
    for (i = 0; i < 4; i++) {
        u[i] = qg_command_elem_to_float(&cmd, i);
        u[6 + i] = qg_command_elem_to_float(&cmd, (uint8_t)(6 + i));
    }
    if (!armed)
        qg_law_init(&qg_platform_memory);   /* no integrator wind-up on the ground */
}

static void latch_setpoints(void)
{
    const float lim = 0.8f * QG_TILT_LIMIT_DEG * DEG2RAD;
    float p = qg_tlm.phi_d, t = qg_tlm.theta_d;
    if (p > lim) p = lim;
    if (p < -lim) p = -lim;
    if (t > lim) t = lim;
    if (t < -lim) t = -lim;
    ref_phi = p;
    ref_theta = t;
    ref_psi = qg_tlm.psi_d;
    ref_u1 = qg_tlm.thrust * 4.0f * QG_PARAM_b * QG_PARAM_omega_max * QG_PARAM_omega_max;
    if (ref_u1 < U1_MIN)
        ref_u1 = U1_MIN;     /* the law's declared envelope (the fixed back end clamps below it) */
}

static void mix(void)
{
    uint16_t us[4];
    uint8_t i;
    if (!armed || !law_valid) {
        if (armed)
            disarm();
        qg_esc_off();
        return;
    }
    for (i = 0; i < 4; i++)
        us[i] = qg_esc_us_from_w2(u[6 + i]);
    qg_esc_write_us(us);
}

static uint8_t send_one(uint8_t m)
{
    static const char *const cyc_names[P_N] = {"c_imu", "c_est", "c_law", "c_mix", "c_tlm", "c_loop"};
    float att[6];
    switch (m) {
    case M_HB: return qg_tlm_heartbeat(armed, faults_latched | faults_active);
    case M_ATT:
        qg_estimator_floats(&est, att);
        return qg_tlm_attitude(now_ms, att);
    case M_ATT_T: return qg_tlm_attitude_target(now_ms, ref_phi, ref_theta, ref_psi, qg_tlm.thrust);
    case M_SERVO: return qg_tlm_servo(now_ms, qg_esc_us);
    case M_U234: return qg_tlm_debug_vect(now_ms, "U234", u[1], u[2], u[3]);
    case M_U1: return qg_tlm_named_float(now_ms, "U1", u[0]);
    case M_LOOP: {
        uint8_t r = qg_tlm_named_float(now_ms, "loop_us", (float)loop_report_200ms * (1e6f / (float)F_CPU));
        return r;
    }
    case M_OVR: return qg_tlm_named_float(now_ms, "ovr", (float)overruns);
    case M_SYS: {
        uint32_t load = part_report[P_LOOP] * 1000UL / PERIOD_CYC;
        return qg_tlm_sys_status((uint16_t)(load > 1000 ? 1000 : load), qg_tlm.frames_dropped,
                                 (uint16_t)(qg_tlm.rx_frames_bad + qg_tlm.rx_overflow), bg_starved_ticks,
                                 faults_latched | faults_active);
    }
    case M_CYC: {
        uint8_t i = cyc_index;
        cyc_index = (uint8_t)((cyc_index + 1) % P_N);
        if (cyc_index != 0)
            m_due[M_CYC] -= m_period_ms[M_CYC] - 10;   /* the six values 10 ms apart, once a second */
        return qg_tlm_named_float(now_ms, cyc_names[i], (float)part_report[i]);
    }
    }
    return 0;
}

/* ---- background: runs between ticks, each job only if it fits before the next tick ---- */
enum { J_RX, J_TEXT, J_ACC, J_WHO, J_FRAME, J_N };
static uint32_t job_max[J_N] = {2500, 5000, 5000, 2000, 6000};   /* learnt: max cycles seen */
uint16_t qg_bg_skipped;                   /* jobs postponed because they did not fit */
#define BG_GUARD 600UL                    /* cycles kept free before the tick */

/* what one period must leave free for the background: an RX pass and one telemetry frame */
static uint32_t bg_need(void)
{
    return job_max[J_RX] + job_max[J_FRAME] + 2UL * BG_GUARD;
}

static uint32_t cycles_left(void)
{
    uint32_t used = cycles_since(last_tick);
    return used >= PERIOD_CYC ? 0 : PERIOD_CYC - used;
}

static uint8_t fits(uint8_t j)
{
    if (cycles_left() > job_max[j] + BG_GUARD)
        return 1;
    qg_bg_skipped++;
    return 0;
}

static void job_done(uint8_t j, uint32_t c0)
{
    uint32_t c = cycles_since(last_tick) - c0;
    if (c > job_max[j] || job_max[j] > 2UL * c + 8000UL)   /* first measurement replaces the guess */
        job_max[j] = c;
    if ((j == J_FRAME || j == J_TEXT) && c > part_max[P_TLM])
        part_max[P_TLM] = c;
}

static uint8_t frame_due(void)   /* 1 + the most overdue message, or 0 */
{
    uint8_t m, best = 0;
    int32_t late = -1;
    for (m = 0; m < M_N; m++) {
        int32_t d = (int32_t)(now_ms - m_due[m]);
        if (d >= 0 && d > late) {
            late = d;
            best = (uint8_t)(m + 1);
        }
    }
    return best;
}

static void background(void)
{
    uint32_t c0;
    uint8_t m;
    if (qg_tlm_rx_pending() && fits(J_RX)) {
        c0 = cycles_since(last_tick);
        qg_part = 5;
        qg_tlm_poll_rx(16, now_ms);
        qg_part = 0;
        job_done(J_RX, c0);
    }
    if (acc_state == 1 && fits(J_ACC)) {
        c0 = cycles_since(last_tick);
        qg_part = 2;
        acc_state = qg_estimator_accel_angles(acc_copy, &acc_ang) ? 2 : 0;
        qg_part = 0;
        job_done(J_ACC, c0);
    }
    if (whoami_due && fits(J_WHO)) {
        uint8_t who = 0;
        c0 = cycles_since(last_tick);
        qg_part = 1;
        whoami_due = 0;
        if (imu_fail_n == 0 && qg_imu_whoami(&who) == QG_TWI_OK)
            whoami_bad_n = who == 0x68 ? 0 : (uint16_t)(whoami_bad_n + 1);
        qg_part = 0;
        job_done(J_WHO, c0);
    }
    if (text_len && fits(J_TEXT)) {
        char buf[50];
        uint8_t id = text_pending[text_head];
        c0 = cycles_since(last_tick);
        qg_part = 5;
        strncpy_P(buf, (const char *)pgm_read_word(&texts[id]), sizeof buf - 1);
        buf[sizeof buf - 1] = 0;
        text_head = (uint8_t)((text_head + 1) % sizeof text_pending);
        text_len--;
        qg_tlm_statustext(id < 9 ? 2 : 6, buf);   /* MAV_SEVERITY_CRITICAL / INFO */
        qg_part = 0;
        job_done(J_TEXT, c0);
        return;
    }
    m = frame_due();
    if (m && fits(J_FRAME)) {
        m--;
        c0 = cycles_since(last_tick);
        qg_part = 5;
        m_due[m] += m_period_ms[m];
        if ((int32_t)(now_ms - m_due[m]) > 0)
            m_due[m] = now_ms + m_period_ms[m];    /* fell behind: no burst catch-up */
        send_one(m);
        qg_part = 0;
        {
            uint32_t c1 = cycles_since(last_tick) - c0;
            if (c1 > qg_tlm_cycles[m]) qg_tlm_cycles[m] = c1;
        }
        job_done(J_FRAME, c0);
    }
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
    if (qg_mcusr & (1 << WDRF)) {
        faults_boot |= QG_FAULT_WATCHDOG_RESET;
    }
    say(TX_BOOT);
    for (i = 0; i < 3; i++) {          /* bounded: three attempts */
        st = qg_imu_init((uint16_t)QG_INNER_RATE_HZ, &who);
        if (st == QG_TWI_OK)
            break;
    }
    if (st != QG_TWI_OK) {
        if (st == QG_TWI_ERROR && who != 0x68)
            whoami_bad_n = 2;
        else {
            imu_fail_n = IMU_FAIL_N;
            imu_last_err = (uint8_t)st;
        }
    }
    qg_law_init(&qg_platform_memory);
    for (i = 0; i < M_N; i++)
        m_due[i] = 5UL * i;            /* staggered */
    /* loop timer */
    TCCR1A = 0;
    TCCR1B = 0;
    TCNT1 = 0;
    OCR1A = T1_TOP;
    TIFR1 = (1 << OCF1A);
    TIMSK1 = (1 << OCIE1A);
    TCCR1B = (1 << WGM12) | T1_CS;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { last_tick = g_tick; }
    wdt_enable(WDTO_60MS);
}

void qg_platform_loop(void)
{
    uint32_t tk, t0, t1, t2, t3, t4, t5, elapsed;

    uint8_t i;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { tk = g_tick; }
    if (tk == last_tick) {
        background();
        return;
    }
    if (tk - last_tick > 1)
        overruns += tk - last_tick - 1;
    elapsed = tk - last_tick;
    last_tick = tk;
    wdt_reset();
    for (i = 0; i < elapsed && i < 100; i++) {
        ms_acc += 1000;
        while (ms_acc >= QG_INNER_RATE_HZ) {
            ms_acc -= QG_INNER_RATE_HZ;
            now_ms++;
        }
    }

    t0 = cycles_since(tk);
    qg_part = 1;
    read_imu();
    t1 = cycles_since(tk);
    qg_part = 2;
    if (imu_fresh) {
        if (running) {
            qg_estimator_update(&est, &imu, (uint8_t)(elapsed > 255 ? 255 : elapsed));
            if (acc_state == 2) {
                qg_estimator_correct(&est, &acc_ang);
                last_correction_tick = acc_tick;
                acc_state = 0;
            }
            if (acc_state == 0 && tk - last_correction_tick >= ACC_DIV) {
                qg_estimator_acc_counts(&imu, acc_copy);
                acc_tick = tk;
                acc_state = 1;
            }
        } else {
            /* the estimator runs on a scratch copy so the calibration window measures the
               whole pipeline for the start-up rate check */
            static qg_estimator_t scratch;
            qg_estimator_update(&scratch, &imu, (uint8_t)(elapsed > 255 ? 255 : elapsed));
            if (acc_state == 2) {
                qg_estimator_correct(&scratch, &acc_ang);
                acc_state = 0;
            }
            if (acc_state == 0 && tk - last_correction_tick >= ACC_DIV) {
                qg_estimator_acc_counts(&imu, acc_copy);
                acc_state = 1;
            }
            calibrate();
            if (acc_state == 1) last_correction_tick = tk;
        }
    }
    t2 = cycles_since(tk);
    qg_part = 3;
    if (++outer_div >= OUTER_DIV) {
        outer_div = 0;
        if (armed)
            latch_setpoints();
    }
    run_law();
    t3 = cycles_since(tk);
    qg_part = 4;
    {
        uint8_t m = frame_due();
        if (m && (int32_t)(now_ms - m_due[m - 1]) > 200 && bg_starved_ticks < 0xFFFF)
            bg_starved_ticks++;
    }
    if (qg_tlm.arm_request)
        handle_arm_request();
    update_faults();
    mix();
    t4 = cycles_since(tk);
    qg_part = 0;
    t5 = t4;

    {
        uint32_t p[P_N];
        p[P_IMU] = t1 - t0; p[P_EST] = t2 - t1; p[P_LAW] = t3 - t2;
        p[P_MIX] = t4 - t3; p[P_TLM] = 0; p[P_LOOP] = t5 - t0;
        for (i = 0; i < P_N; i++)
            if (p[i] > part_max[i]) part_max[i] = p[i];
        if (t5 - t0 > loop_max_200ms) loop_max_200ms = t5 - t0;
        if (!running && calib_n > 1 && t5 - t0 > calib_loop_max) calib_loop_max = t5 - t0;
        if (!running && calib_n > 1 && p[P_IMU] > calib_imu_max) calib_imu_max = p[P_IMU];
        if (now_ms % 200 == 0) {
            loop_report_200ms = loop_max_200ms;
            loop_max_200ms = 0;
        }
        if (now_ms % 1000 == 0) {
            memcpy(part_report, part_max, sizeof part_report);
            memset(part_max, 0, sizeof part_max);
        }
    }
}
