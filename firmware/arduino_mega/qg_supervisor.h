/* Arming and fault supervision (qg_supervisor.c): the faults' bits (qg_platform_config.h's
 * QG_FAULT_*) from the IMU, the estimator, the law, the host's heartbeat and position; arming and
 * disarming on MAV_CMD_COMPONENT_ARM_DISARM; the commands the tick takes from the parser and the
 * COMMAND_ACKs it leaves to the background. Every fault that disarms turns the motors off. */
#ifndef QG_SUPERVISOR_H
#define QG_SUPERVISOR_H

#include "qg_platform_config.h"

#include <stdint.h>

#define DISARM_MASK (QG_FAULT_IMU_TIMEOUT | QG_FAULT_IMU_NACK | QG_FAULT_WHOAMI | QG_FAULT_IMU_FROZEN | \
                     QG_FAULT_TILT | QG_FAULT_LAW_INVALID | QG_FAULT_HEARTBEAT | QG_FAULT_RATE_REFUSED | \
                     QG_FAULT_POSITION_LOST)
#define RESULT_ACCEPTED 0           /* MAV_RESULT_ACCEPTED */
#define RESULT_REJECTED 1           /* MAV_RESULT_TEMPORARILY_REJECTED */

extern uint8_t qg_armed;
extern uint32_t qg_faults_active, qg_faults_latched;
extern uint32_t qg_faults_boot;           /* set once: at boot, or by the rate check */

void qg_disarm(void);                     /* tick: motors off, say so if armed */
uint8_t qg_armable(void);                 /* arming would be accepted now (tick, or interrupts off) */
void qg_queue_ack(uint16_t command, uint8_t result);   /* tick: the background sends the ACK */
void qg_supervisor_commands(void);        /* tick: the parser's arm, level, storage, motor test requests */
void qg_supervisor_update(void);          /* tick: the faults now; a new one named, disarm on one that disarms */
uint8_t qg_supervisor_ack_job(void);      /* background: a queued COMMAND_ACK; 0 when none */

#endif /* QG_SUPERVISOR_H */
