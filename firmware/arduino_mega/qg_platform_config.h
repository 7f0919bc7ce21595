/* Platform configuration: defaults for every tunable of the firmware platform.
 * Override with -DNAME=value or by defining NAME in qg_params.h. The generated qg_params.h defines
 * the config file's [firmware] keys (QG_OUTER_RATE_HZ, QG_ESC_US_MIN/MAX, QG_HEARTBEAT_TIMEOUT_MS,
 * QG_ARM_LEVEL_DEG, QG_IDLE_US, QG_TAKEOFF_THRUST, QG_SPOOL_TIME_S) and [estimator] keys, so for a quadgen build these defaults are fallbacks. */
#ifndef QG_PLATFORM_CONFIG_H
#define QG_PLATFORM_CONFIG_H

#include "qg_params.h"

/* Inner (attitude) loop rate: the law's controller rate. */
#ifndef QG_INNER_RATE_HZ
#define QG_INNER_RATE_HZ QG_CTRL_RATE_HZ   /* an integer constant expression (e.g. 1000UL) */
#endif
/* Outer rate: setpoints from the host are latched into the attitude reference at this rate. */
#ifndef QG_OUTER_RATE_HZ
#define QG_OUTER_RATE_HZ 100UL
#endif
/* Start-up rate check over two windows of QG_RATE_CHECK_MS of full ticks (from the first tick,
 * and after the calibration): the longest tick (+10 %) must fit in QG_LOOP_BUDGET_PCT of the
 * period, and the background (preempted by the tick, so it needs CPU on average, not a gap in
 * every period) must leave QG_IDLE_MIN_PCT of it idle. */
#ifndef QG_LOOP_BUDGET_PCT
#define QG_LOOP_BUDGET_PCT 90
#endif
#ifndef QG_RATE_CHECK_MS
#define QG_RATE_CHECK_MS 150
#endif
#ifndef QG_IDLE_MIN_PCT
#define QG_IDLE_MIN_PCT 10
#endif
/* an idle share short of QG_IDLE_MIN_PCT repeats the second window up to this many times
   (20 x 150 ms: a busy link for 3 s) before the rate is refused */
#ifndef QG_IDLE_RETRIES
#define QG_IDLE_RETRIES 20
#endif

/* MPU-6050 */
#ifndef QG_MPU_ADDR
#define QG_MPU_ADDR 0x68
#endif
#ifndef QG_MPU_DLPF
#define QG_MPU_DLPF 2           /* CONFIG.DLPF_CFG: 2 = 94/98 Hz, 1 kHz gyro output rate */
#endif
#ifndef QG_MPU_GYRO_FS
#define QG_MPU_GYRO_FS 2        /* 0..3 = 250/500/1000/2000 deg/s ([estimator] gyro_fs_dps in qg_params.h) */
#endif
#ifndef QG_MPU_ACCEL_FS
#define QG_MPU_ACCEL_FS 2       /* 0..3 = 2/4/8/16 g ([estimator] accel_fs_g in qg_params.h) */
#endif
#ifndef QG_TWI_HZ
#define QG_TWI_HZ 400000UL
#endif
#ifndef QG_TWI_TIMEOUT_US
#define QG_TWI_TIMEOUT_US 200   /* per bus event (start, byte, stop) */
#endif
#ifndef QG_IMU_FAULT_MS
#define QG_IMU_FAULT_MS 5       /* consecutive failed reads for this long -> IMU fault */
#endif
#ifndef QG_IMU_FROZEN_MS
#define QG_IMU_FROZEN_MS 10     /* bit-identical samples for this long -> frozen data */
#endif
#ifndef QG_WHOAMI_PERIOD_MS
#define QG_WHOAMI_PERIOD_MS 2   /* WHO_AM_I re-read period in flight (two misses -> fault) */
#endif
#ifndef QG_CALIB_MS
#define QG_CALIB_MS 1000        /* gyro bias calibration, vehicle still */
#endif
#ifndef QG_CALIB_MAX_GYRO_SPREAD
#define QG_CALIB_MAX_GYRO_SPREAD 0.05f   /* rad/s max-min during calibration: else "not still" */
#endif

/* Estimator (complementary filter): its gains are config keys ([estimator] tau_s, acc_rate_hz,
 * acc_gate, in qg_params.h as QG_EST_*), built into the generated qg_est_gen.c. */

/* ESC outputs: w2 (rad^2/s^2) -> pulse width, linear: QG_ESC_US_MIN at 0, QG_ESC_US_MAX at QG_ESC_W2_FULL */
#ifndef QG_ESC_US_MIN
#define QG_ESC_US_MIN 1000
#endif
#ifndef QG_ESC_US_MAX
#define QG_ESC_US_MAX 2000
#endif
#ifndef QG_ESC_W2_FULL
#define QG_ESC_W2_FULL ((QG_PARAM_omega_max) * (QG_PARAM_omega_max))
#endif
#ifndef QG_ESC_HZ
#define QG_ESC_HZ 400
#endif
/* Bring-up motor test (qg_motortest.c; quadgen motor-test reads these too) */
#ifndef QG_MOTOR_TEST_MAX_PCT
#define QG_MOTOR_TEST_MAX_PCT 30.0f   /* highest throttle a test may ask, % of the ESC range */
#endif
#ifndef QG_MOTOR_TEST_MAX_MS
#define QG_MOTOR_TEST_MAX_MS 5000UL   /* longest test */
#endif
/* ESC calibration (qg_esccal.c; quadgen esc-calibrate reads these too) */
#ifndef QG_ESC_CAL_WAIT_MS
#define QG_ESC_CAL_WAIT_MS 15000UL    /* the highest pulse waits this long for the confirmation */
#endif
#ifndef QG_ESC_CAL_LOW_MS
#define QG_ESC_CAL_LOW_MS 3000UL      /* then the lowest pulse, held while the ESCs store it */
#endif

/* Safety ([firmware] tilt_limit_deg in qg_params.h) */
#ifndef QG_TILT_LIMIT_DEG
#ifdef QG_CTRL_MAX_TILT_DEG
#define QG_TILT_LIMIT_DEG (QG_CTRL_MAX_TILT_DEG)
#else
#define QG_TILT_LIMIT_DEG 35.0f
#endif
#endif
#ifndef QG_ARM_LEVEL_DEG
#define QG_ARM_LEVEL_DEG 5.0f   /* arming only while |roll|, |pitch| below this */
#endif
#ifndef QG_HEARTBEAT_TIMEOUT_MS
#define QG_HEARTBEAT_TIMEOUT_MS 1500   /* ground-station heartbeat loss -> disarm; 0 = off (the default of
                                          the FW_HB_TIMEOUT parameter, qg_mav_gen.h) */
#endif

/* [firmware] mode. Bench mode (1): attitude loops only (qg_attitude_step); thrust from
 * SET_ATTITUDE_TARGET.thrust in [0, 1] times the full thrust 4 b omega_max^2. Flight mode (0): the
 * full cascade (qg_law_step) every tick on the host's position fix (LOCAL_POSITION_NED, as a
 * motion-capture system sends it) and trajectory (SET_POSITION_TARGET_LOCAL_NED), both carried
 * forward to the tick's time by their derivatives. */
#ifndef QG_BENCH_MODE
#define QG_BENCH_MODE 1
#endif
#ifndef QG_POSITION_TIMEOUT_MS
#define QG_POSITION_TIMEOUT_MS 100   /* flight mode: no position fix for this long -> disarm */
#endif

/* Spool (qg_spool.h; [firmware] idle_us, takeoff_thrust, spool_time_s): armed with the host's
 * thrust setpoint below QG_TAKEOFF_THRUST the motors sit at QG_IDLE_US (after a spin-up from the
 * minimum over QG_SPOOL_TIME_S) and the law's integrators are held at zero; from the threshold on
 * the law's authority is ramped in over QG_SPOOL_TIME_S (and out again below it). */
#ifndef QG_IDLE_US
#define QG_IDLE_US 1100
#endif
#ifndef QG_TAKEOFF_THRUST
#define QG_TAKEOFF_THRUST 0.05f
#endif
#ifndef QG_SPOOL_TIME_S
#define QG_SPOOL_TIME_S 0.5f
#endif

/* MAVLink identity */
#ifndef QG_MAV_SYSID
#define QG_MAV_SYSID 1
#endif
#ifndef QG_MAV_COMPID
#define QG_MAV_COMPID 1
#endif
/* [firmware] gcs_sysids: the ground stations whose commands, setpoints, position and heartbeats
 * the board takes (QG_GCS_SYSIDS_N 0: any system's); the others may read (parameters, mission
 * count), their commands are answered MAV_RESULT_DENIED */
#ifndef QG_GCS_SYSIDS_N
#define QG_GCS_SYSIDS_N 0
#define QG_GCS_SYSIDS {0}
#endif
#ifndef QG_UART_BAUD
#define QG_UART_BAUD 115200UL
#endif
#ifndef QG_RX_GAP_MS
#define QG_RX_GAP_MS 3          /* RX silence that ends any half-parsed frame */
#endif
#ifndef QG_TX_RING
#define QG_TX_RING 512          /* power of two */
#endif
#ifndef QG_RX_RING
#define QG_RX_RING 256          /* power of two, at most 256 (uint8_t indices); holds the longest frame accepted (145 bytes) to rescan it */
#endif

/* fault bits (NAMED_VALUE_INT "faults", sent after each HEARTBEAT) */
#define QG_FAULT_IMU_TIMEOUT 1u
#define QG_FAULT_IMU_NACK 2u
#define QG_FAULT_WHOAMI 4u
#define QG_FAULT_IMU_FROZEN 8u
#define QG_FAULT_TILT 16u
#define QG_FAULT_LAW_INVALID 32u
#define QG_FAULT_HEARTBEAT 64u
#define QG_FAULT_RATE_REFUSED 128u
#define QG_FAULT_WATCHDOG_RESET 256u
#define QG_FAULT_POSITION_LOST 512u   /* flight mode: no host position fix within QG_POSITION_TIMEOUT_MS */
#define QG_N_FAULTS 10

#endif
