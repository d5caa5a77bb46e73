/*
 * abs_piezo_tables.h - board codec tables of abs_piezo.dbc. GENERATED, do not edit: python -m dbc.gen_c_tables
 *
 * One abs_codec_message_t per message (dbc/c/abs_codec.h) and the index of each signal in its
 * values array. Build with abs_codec.c (and abs_e2e.c for protected messages).
 */
#ifndef ABS_PIEZO_TABLES_H
#define ABS_PIEZO_TABLES_H

#include "abs_codec.h"

#ifdef __cplusplus
extern "C" {
#endif

#define ABS_PIEZO_N_MESSAGES (13u)

/* ABS_PiezoCmd: 0x010, 8 bytes, 11 signals, E2E P11 Data ID 0x1A1 */
extern const abs_codec_message_t abs_piezo_abs_piezocmd;
#define ABS_PIEZO_ABS_PIEZOCMD_N_SIGNALS (11u)
#define ABS_PIEZO_ABS_PIEZOCMD_ABS_PIEZOCMD_CRC (0u)
#define ABS_PIEZO_ABS_PIEZOCMD_ABS_PIEZOCMD_CNT (1u)
#define ABS_PIEZO_ABS_PIEZOCMD_ABS_PIEZOCMD_DATAIDNIB (2u)
#define ABS_PIEZO_ABS_PIEZOCMD_PZCMDVOLT_FL (3u)
#define ABS_PIEZO_ABS_PIEZOCMD_PZCMDVOLT_FR (4u)
#define ABS_PIEZO_ABS_PIEZOCMD_PZCMDVOLT_RL (5u)
#define ABS_PIEZO_ABS_PIEZOCMD_PZCMDVOLT_RR (6u)
#define ABS_PIEZO_ABS_PIEZOCMD_VLVMODE_FL (7u)
#define ABS_PIEZO_ABS_PIEZOCMD_VLVMODE_FR (8u)
#define ABS_PIEZO_ABS_PIEZOCMD_VLVMODE_RL (9u)
#define ABS_PIEZO_ABS_PIEZOCMD_VLVMODE_RR (10u)

/* PIEZO_BrakePressure: 0x020, 8 bytes, 7 signals, E2E P11 Data ID 0x2A2 */
extern const abs_codec_message_t abs_piezo_piezo_brakepressure;
#define ABS_PIEZO_PIEZO_BRAKEPRESSURE_N_SIGNALS (7u)
#define ABS_PIEZO_PIEZO_BRAKEPRESSURE_PIEZO_BRAKEPRESSURE_CRC (0u)
#define ABS_PIEZO_PIEZO_BRAKEPRESSURE_PIEZO_BRAKEPRESSURE_CNT (1u)
#define ABS_PIEZO_PIEZO_BRAKEPRESSURE_PIEZO_BRAKEPRESSURE_DATAIDNIB (2u)
#define ABS_PIEZO_PIEZO_BRAKEPRESSURE_BRKPRS_FL (3u)
#define ABS_PIEZO_PIEZO_BRAKEPRESSURE_BRKPRS_FR (4u)
#define ABS_PIEZO_PIEZO_BRAKEPRESSURE_BRKPRS_RL (5u)
#define ABS_PIEZO_PIEZO_BRAKEPRESSURE_BRKPRS_RR (6u)

/* WSS_WhlSpdFront: 0x030, 6 bytes, 5 signals, E2E P11 Data ID 0x3A3 */
extern const abs_codec_message_t abs_piezo_wss_whlspdfront;
#define ABS_PIEZO_WSS_WHLSPDFRONT_N_SIGNALS (5u)
#define ABS_PIEZO_WSS_WHLSPDFRONT_WSS_WHLSPDFRONT_CRC (0u)
#define ABS_PIEZO_WSS_WHLSPDFRONT_WSS_WHLSPDFRONT_CNT (1u)
#define ABS_PIEZO_WSS_WHLSPDFRONT_WSS_WHLSPDFRONT_DATAIDNIB (2u)
#define ABS_PIEZO_WSS_WHLSPDFRONT_WHLSPD_FL (3u)
#define ABS_PIEZO_WSS_WHLSPDFRONT_WHLSPD_FR (4u)

/* WSS_WhlSpdRear: 0x031, 6 bytes, 5 signals, E2E P11 Data ID 0x4A4 */
extern const abs_codec_message_t abs_piezo_wss_whlspdrear;
#define ABS_PIEZO_WSS_WHLSPDREAR_N_SIGNALS (5u)
#define ABS_PIEZO_WSS_WHLSPDREAR_WSS_WHLSPDREAR_CRC (0u)
#define ABS_PIEZO_WSS_WHLSPDREAR_WSS_WHLSPDREAR_CNT (1u)
#define ABS_PIEZO_WSS_WHLSPDREAR_WSS_WHLSPDREAR_DATAIDNIB (2u)
#define ABS_PIEZO_WSS_WHLSPDREAR_WHLSPD_RL (3u)
#define ABS_PIEZO_WSS_WHLSPDREAR_WHLSPD_RR (4u)

/* VEH_Sensors: 0x040, 6 bytes, 6 signals, E2E P11 Data ID 0x5A5 */
extern const abs_codec_message_t abs_piezo_veh_sensors;
#define ABS_PIEZO_VEH_SENSORS_N_SIGNALS (6u)
#define ABS_PIEZO_VEH_SENSORS_VEH_SENSORS_CRC (0u)
#define ABS_PIEZO_VEH_SENSORS_VEH_SENSORS_CNT (1u)
#define ABS_PIEZO_VEH_SENSORS_VEH_SENSORS_DATAIDNIB (2u)
#define ABS_PIEZO_VEH_SENSORS_VEHACCLONG (3u)
#define ABS_PIEZO_VEH_SENSORS_MSTCYLPRS (4u)
#define ABS_PIEZO_VEH_SENSORS_BRKPEDALSW (5u)

/* PIEZO_AmpStatus: 0x080, 8 bytes, 8 signals, E2E P11 Data ID 0x6A6 */
extern const abs_codec_message_t abs_piezo_piezo_ampstatus;
#define ABS_PIEZO_PIEZO_AMPSTATUS_N_SIGNALS (8u)
#define ABS_PIEZO_PIEZO_AMPSTATUS_PIEZO_AMPSTATUS_CRC (0u)
#define ABS_PIEZO_PIEZO_AMPSTATUS_PIEZO_AMPSTATUS_CNT (1u)
#define ABS_PIEZO_PIEZO_AMPSTATUS_PIEZO_AMPSTATUS_DATAIDNIB (2u)
#define ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_FL (3u)
#define ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_FR (4u)
#define ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_RL (5u)
#define ABS_PIEZO_PIEZO_AMPSTATUS_PZMEASVOLT_RR (6u)
#define ABS_PIEZO_PIEZO_AMPSTATUS_PZAMPSTATE (7u)

/* PIEZO_AmpFault: 0x081, 6 bytes, 9 signals, E2E P11 Data ID 0x7A7 */
extern const abs_codec_message_t abs_piezo_piezo_ampfault;
#define ABS_PIEZO_PIEZO_AMPFAULT_N_SIGNALS (9u)
#define ABS_PIEZO_PIEZO_AMPFAULT_PIEZO_AMPFAULT_CRC (0u)
#define ABS_PIEZO_PIEZO_AMPFAULT_PIEZO_AMPFAULT_CNT (1u)
#define ABS_PIEZO_PIEZO_AMPFAULT_PIEZO_AMPFAULT_DATAIDNIB (2u)
#define ABS_PIEZO_PIEZO_AMPFAULT_PZFAULT_FL (3u)
#define ABS_PIEZO_PIEZO_AMPFAULT_PZFAULT_FR (4u)
#define ABS_PIEZO_PIEZO_AMPFAULT_PZFAULT_RL (5u)
#define ABS_PIEZO_PIEZO_AMPFAULT_PZFAULT_RR (6u)
#define ABS_PIEZO_PIEZO_AMPFAULT_PZHVRAILVOLT (7u)
#define ABS_PIEZO_PIEZO_AMPFAULT_PZAMPTEMP (8u)

/* ABS_Status: 0x100, 8 bytes, 13 signals, E2E P11 Data ID 0x8A8 */
extern const abs_codec_message_t abs_piezo_abs_status;
#define ABS_PIEZO_ABS_STATUS_N_SIGNALS (13u)
#define ABS_PIEZO_ABS_STATUS_ABS_STATUS_CRC (0u)
#define ABS_PIEZO_ABS_STATUS_ABS_STATUS_CNT (1u)
#define ABS_PIEZO_ABS_STATUS_ABS_STATUS_DATAIDNIB (2u)
#define ABS_PIEZO_ABS_STATUS_ECUMODE (3u)
#define ABS_PIEZO_ABS_STATUS_ABSACTIVE_FL (4u)
#define ABS_PIEZO_ABS_STATUS_ABSACTIVE_FR (5u)
#define ABS_PIEZO_ABS_STATUS_ABSACTIVE_RL (6u)
#define ABS_PIEZO_ABS_STATUS_ABSACTIVE_RR (7u)
#define ABS_PIEZO_ABS_STATUS_WARNLAMP (8u)
#define ABS_PIEZO_ABS_STATUS_PZDISCHREQ (9u)
#define ABS_PIEZO_ABS_STATUS_DLMISSCNT (10u)
#define ABS_PIEZO_ABS_STATUS_OVERRUNCNT (11u)
#define ABS_PIEZO_ABS_STATUS_ECUALIVECNT (12u)

/* ABS_StatusDtc: 0x101, 8 bytes, 6 signals, E2E P11 Data ID 0x9A9 */
extern const abs_codec_message_t abs_piezo_abs_statusdtc;
#define ABS_PIEZO_ABS_STATUSDTC_N_SIGNALS (6u)
#define ABS_PIEZO_ABS_STATUSDTC_ABS_STATUSDTC_CRC (0u)
#define ABS_PIEZO_ABS_STATUSDTC_ABS_STATUSDTC_CNT (1u)
#define ABS_PIEZO_ABS_STATUSDTC_ABS_STATUSDTC_DATAIDNIB (2u)
#define ABS_PIEZO_ABS_STATUSDTC_NUMDTCACTIVE (3u)
#define ABS_PIEZO_ABS_STATUSDTC_LASTDTC (4u)
#define ABS_PIEZO_ABS_STATUSDTC_LASTDTCSTATUS (5u)

/* ABS_Diag: 0x300, 8 bytes, 5 signals */
extern const abs_codec_message_t abs_piezo_abs_diag;
#define ABS_PIEZO_ABS_DIAG_N_SIGNALS (5u)
#define ABS_PIEZO_ABS_DIAG_VEHSPDEST (0u)
#define ABS_PIEZO_ABS_DIAG_SLIP_FL (1u)
#define ABS_PIEZO_ABS_DIAG_SLIP_FR (2u)
#define ABS_PIEZO_ABS_DIAG_SLIP_RL (3u)
#define ABS_PIEZO_ABS_DIAG_SLIP_RR (4u)

/* SIM_Control: 0x700, 4 bytes, 5 signals */
extern const abs_codec_message_t abs_piezo_sim_control;
#define ABS_PIEZO_SIM_CONTROL_N_SIGNALS (5u)
#define ABS_PIEZO_SIM_CONTROL_SIMRUNSTATE (0u)
#define ABS_PIEZO_SIM_CONTROL_SIMSURFACE (1u)
#define ABS_PIEZO_SIM_CONTROL_SIMSENSINGMODE (2u)
#define ABS_PIEZO_SIM_CONTROL_SIMINITSPEED (3u)
#define ABS_PIEZO_SIM_CONTROL_SIMCUSTOMMU (4u)

/* SIM_TruthSpeed: 0x710, 8 bytes, 3 signals */
extern const abs_codec_message_t abs_piezo_sim_truthspeed;
#define ABS_PIEZO_SIM_TRUTHSPEED_N_SIGNALS (3u)
#define ABS_PIEZO_SIM_TRUTHSPEED_SIMVEHSPD (0u)
#define ABS_PIEZO_SIM_TRUTHSPEED_SIMVEHACCLONG (1u)
#define ABS_PIEZO_SIM_TRUTHSPEED_SIMTIME (2u)

/* SIM_TruthSlipRate: 0x711, 8 bytes, 4 signals */
extern const abs_codec_message_t abs_piezo_sim_truthsliprate;
#define ABS_PIEZO_SIM_TRUTHSLIPRATE_N_SIGNALS (4u)
#define ABS_PIEZO_SIM_TRUTHSLIPRATE_SIMSLIPRATE_FL (0u)
#define ABS_PIEZO_SIM_TRUTHSLIPRATE_SIMSLIPRATE_FR (1u)
#define ABS_PIEZO_SIM_TRUTHSLIPRATE_SIMSLIPRATE_RL (2u)
#define ABS_PIEZO_SIM_TRUTHSLIPRATE_SIMSLIPRATE_RR (3u)

/* Every message in DBC order (for a receive dispatcher by identifier). */
extern const abs_codec_message_t *const abs_piezo_messages[ABS_PIEZO_N_MESSAGES];

#ifdef __cplusplus
}
#endif

#endif /* ABS_PIEZO_TABLES_H */
