/**
 * @file pzc_params.h
 * @brief Parameters of the controller step (fixed flavour), generated from design.json.
 *
 * Do not edit: regenerate with `python -m codegen design.json -o DIR`.
 * Each coefficient carries its real value and Q format in a comment; a term computes
 * shift_round(C * signal, SH) (round half up; a negative SH shifts left with saturation).
 * Word: 32 bits, [-2147483648, 2147483647].
 * Signal formats (fractional bits): position 41, velocity 30, acceleration 22, sliding 27, ratio 30, integral 49, code 0, force 20, normalised 27, voltage_normalised 26.
 */
#ifndef PZC_PARAMS_H
#define PZC_PARAMS_H

#include <stdint.h>

/* pos_adc: y (position, 41 fractional bits) */
#define PZC_POS_ADC_START ((uint64_t)18446739675641050279u) /* bias -21990233 (-1e-05) - sum 2^(62-SH), mod 2^64 */
#define PZC_POS_ADC_C0 ((int32_t)1759218604) /* x pos_code: 7.62939453e-10 in */
#define PZC_POS_ADC_SH0 20u

/* force_adc: fe_raw (force, 20 fractional bits) */
#define PZC_FORCE_ADC_START ((uint64_t)18446743523951640576u) /* bias -2097152 (-2) - sum 2^(62-SH), mod 2^64 */
#define PZC_FORCE_ADC_C0 ((int32_t)1342177280) /* x force_code: 0.000152587891 in */
#define PZC_FORCE_ADC_SH0 23u

/* force_filter: fe (force, 20 fractional bits) */
#define PZC_FORCE_FILTER_START ((uint64_t)18446744071025197056u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_FORCE_FILTER_C0 ((int32_t)1875010980) /* x fe: 0.873120027 in Q0.31 */
#define PZC_FORCE_FILTER_SH0 31u
#define PZC_FORCE_FILTER_C1 ((int32_t)1089890673) /* x fe_raw: 0.126879973 in */
#define PZC_FORCE_FILTER_SH1 33u

/* obs_init_d: d (force, 20 fractional bits) */
#define PZC_OBS_INIT_D_START ((uint64_t)18446744073172680704u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_OBS_INIT_D_C0 ((int32_t)1228800000) /* x y: 300000 in Q19.12 */
#define PZC_OBS_INIT_D_SH0 33u
/* x fe_raw: exactly 1.0, added without a multiply */

/* obs_predict_x: xp (position, 41 fractional bits) */
#define PZC_OBS_PREDICT_X_START ((uint64_t)18446744070991642624u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_OBS_PREDICT_X_C0 ((int32_t)2146023659) /* x x: 0.999320139 in Q0.31 */
#define PZC_OBS_PREDICT_X_SH0 31u
#define PZC_OBS_PREDICT_X_C1 ((int32_t)1715841164) /* x v: 9.7534278e-05 in */
#define PZC_OBS_PREDICT_X_SH1 33u
#define PZC_OBS_PREDICT_X_C2 ((int32_t)1306376348) /* x d: 2.26620172e-09 in */
#define PZC_OBS_PREDICT_X_SH2 38u
#define PZC_OBS_PREDICT_X_C3 ((int32_t)1306376348) /* x w: 2.26620172e-09 in */
#define PZC_OBS_PREDICT_X_SH3 38u

/* obs_predict_v: vp (velocity, 30 fractional bits) */
#define PZC_OBS_PREDICT_V_START ((uint64_t)18446744071276855296u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_OBS_PREDICT_V_C0 ((int32_t)-1809792054) /* x x: -13.4840016 in Q4.27 */
#define PZC_OBS_PREDICT_V_SH0 38u
#define PZC_OBS_PREDICT_V_C1 ((int32_t)2041972681) /* x v: 0.950867627 in Q0.31 */
#define PZC_OBS_PREDICT_V_SH1 31u
#define PZC_OBS_PREDICT_V_C2 ((int32_t)1581420428) /* x d: 4.49466719e-05 in */
#define PZC_OBS_PREDICT_V_SH2 35u
#define PZC_OBS_PREDICT_V_C3 ((int32_t)1581420428) /* x w: 4.49466719e-05 in */
#define PZC_OBS_PREDICT_V_SH3 35u

/* obs_predict_d: dp (force, 20 fractional bits) */
#define PZC_OBS_PREDICT_D_START ((uint64_t)0u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
/* x d: exactly 1.0, added without a multiply */

/* obs_correct_x: x (position, 41 fractional bits) */
#define PZC_OBS_CORRECT_X_START ((uint64_t)18446744073172680704u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
/* x xp: exactly 1.0, added without a multiply */
#define PZC_OBS_CORRECT_X_C1 ((int32_t)1922589676) /* x innov: 0.223818896 in */
#define PZC_OBS_CORRECT_X_SH1 33u

/* obs_correct_v: v (velocity, 30 fractional bits) */
#define PZC_OBS_CORRECT_V_START ((uint64_t)18446744073172680704u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
/* x vp: exactly 1.0, added without a multiply */
#define PZC_OBS_CORRECT_V_C1 ((int32_t)1181822510) /* x innov: 281.768444 in Q9.22 */
#define PZC_OBS_CORRECT_V_SH1 33u

/* obs_correct_d: d (force, 20 fractional bits) */
#define PZC_OBS_CORRECT_D_START ((uint64_t)18446744072635809792u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
/* x dp: exactly 1.0, added without a multiply */
#define PZC_OBS_CORRECT_D_C1 ((int32_t)1362121406) /* x innov: 665098.343 in Q20.11 */
#define PZC_OBS_CORRECT_D_SH1 32u

/* obs_accel: a (acceleration, 22 fractional bits) */
#define PZC_OBS_ACCEL_START ((uint64_t)18446744059750907904u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_OBS_ACCEL_C0 ((int32_t)-1132534562) /* x x: -138248.848 in Q18.13 */
#define PZC_OBS_ACCEL_SH0 32u
#define PZC_OBS_ACCEL_C1 ((int32_t)-2083621987) /* x v: -496.774194 in Q9.22 */
#define PZC_OBS_ACCEL_SH1 30u
#define PZC_OBS_ACCEL_C2 ((int32_t)1979247602) /* x d: 0.460829493 in */
#define PZC_OBS_ACCEL_SH2 30u
#define PZC_OBS_ACCEL_C3 ((int32_t)1979247602) /* x wa: 0.460829493 in */
#define PZC_OBS_ACCEL_SH3 30u

/* sliding: S_new (sliding, 27 fractional bits), clamped */
#define PZC_SLIDING_START ((uint64_t)18446744073615179776u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
/* x S: exactly 1.0, added without a multiply */
#define PZC_SLIDING_C1 ((int32_t)1759218604) /* x dde: 0.0001 in */
#define PZC_SLIDING_SH1 39u
#define PZC_SLIDING_C2 ((int32_t)1685113239) /* x de: 0.04904325 in */
#define PZC_SLIDING_SH2 38u
#define PZC_SLIDING_C3 ((int32_t)1677721600) /* x e: 12.5 in Q4.27 */
#define PZC_SLIDING_SH3 41u
#define PZC_SLIDING_C4 ((int32_t)1099511628) /* x fe: 0.000125 in */
#define PZC_SLIDING_SH4 36u
#define PZC_SLIDING_LO ((int32_t)-820271108) /* -6.111496 */
#define PZC_SLIDING_HI ((int32_t)820271108) /* 6.111496 */

/* ratio: r (ratio, 30 fractional bits), clamped */
#define PZC_RATIO_START ((uint64_t)18446744039349813248u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_RATIO_C0 ((int32_t)1405537137) /* x S_new: 1.30900847 in Q1.30 */
#define PZC_RATIO_SH0 27u
#define PZC_RATIO_LO ((int32_t)-1073741824) /* -1 */
#define PZC_RATIO_HI ((int32_t)1073741824) /* 1 */

/* law: u (force, 20 fractional bits) */
#define PZC_LAW_START ((uint64_t)18446744053295874048u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_LAW_C0 ((int32_t)1130364928) /* x v: 1078 in Q11.20 */
#define PZC_LAW_SH0 30u
#define PZC_LAW_C1 ((int32_t)1228800000) /* x x: 300000 in Q19.12 */
#define PZC_LAW_SH1 33u
#define PZC_LAW_C2 ((int32_t)-1838782874) /* x fe: -1.7125 in Q1.30 */
#define PZC_LAW_SH2 30u
#define PZC_LAW_C3 ((int32_t)-1073741824) /* x d: -1 in Q1.30 */
#define PZC_LAW_SH3 30u
#define PZC_LAW_C4 ((int32_t)1165009879) /* x ad: 2.17 in Q2.29 */
#define PZC_LAW_SH4 31u
#define PZC_LAW_C5 ((int32_t)-1115934976) /* x de: -1064.23852 in Q11.20 */
#define PZC_LAW_SH5 30u
#define PZC_LAW_C6 ((int32_t)-1111040000) /* x e: -271250 in Q19.12 */
#define PZC_LAW_SH6 33u
#define PZC_LAW_C7 ((int32_t)-1336868700) /* x S_new: -0.311264 in */
#define PZC_LAW_SH7 39u
#define PZC_LAW_C8 ((int32_t)-1409876702) /* x r: -1.31305 in Q1.30 */
#define PZC_LAW_SH8 40u

/* command: x_app (position, 41 fractional bits), clamped */
#define PZC_COMMAND_START ((uint64_t)18446744056529682432u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_COMMAND_C0 ((int32_t)1876499845) /* x u: 3.33333333e-06 in */
#define PZC_COMMAND_SH0 28u
#define PZC_COMMAND_LO ((int32_t)-7861703) /* -3.5750887e-06 */
#define PZC_COMMAND_HI ((int32_t)59999633) /* 2.72846744e-05 */

/* applied: u_prev (force, 20 fractional bits) */
#define PZC_APPLIED_START ((uint64_t)18446744073172680704u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_APPLIED_C0 ((int32_t)1228800000) /* x x_app: 300000 in Q19.12 */
#define PZC_APPLIED_SH0 33u

/* pid_deriv: pid_D (velocity, 30 fractional bits) */
#define PZC_PID_DERIV_START ((uint64_t)18446744071025197056u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_PID_DERIV_C0 ((int32_t)2049664953) /* x pid_D: 0.954449621 in Q0.31 */
#define PZC_PID_DERIV_SH0 31u
#define PZC_PID_DERIV_C1 ((int32_t)1910521386) /* x pid_de: 455.503794 in Q9.22 */
#define PZC_PID_DERIV_SH1 33u

/* pid_integral: pid_I_new (integral, 49 fractional bits), clamped */
#define PZC_PID_INTEGRAL_START ((uint64_t)18446744073642442752u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
/* x pid_I: exactly 1.0, added without a multiply */
#define PZC_PID_INTEGRAL_C1 ((int32_t)1759218604) /* x pid_e: 0.0001 in */
#define PZC_PID_INTEGRAL_SH1 36u
#define PZC_PID_INTEGRAL_LO ((int32_t)-675019415) /* -1.19907535e-06 */
#define PZC_PID_INTEGRAL_HI ((int32_t)675019415) /* 1.19907535e-06 */

/* pid_out: pid_x_cmd (position, 41 fractional bits) */
#define PZC_PID_OUT_START ((uint64_t)18446744072098938880u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
/* x xd: exactly 1.0, added without a multiply */
#define PZC_PID_OUT_C1 ((int32_t)1830600961) /* x pid_e: 0.106555 in */
#define PZC_PID_OUT_SH1 34u
#define PZC_PID_OUT_C2 ((int32_t)1727133857) /* x pid_I_new: 25.7363 in Q5.26 */
#define PZC_PID_OUT_SH2 34u
#define PZC_PID_OUT_C3 ((int32_t)1939802394) /* x pid_D: 0.00022053 in */
#define PZC_PID_OUT_SH3 32u

/* pid_applied: pid_u (force, 20 fractional bits) */
#define PZC_PID_APPLIED_START ((uint64_t)18446744073172680704u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_PID_APPLIED_C0 ((int32_t)1228800000) /* x pid_x_cmd: 300000 in Q19.12 */
#define PZC_PID_APPLIED_SH0 33u

/* comp_in: yn (normalised, 27 fractional bits) */
#define PZC_COMP_IN_START ((uint64_t)18446744056395514761u) /* bias -134167671 (-0.999627045) - sum 2^(62-SH), mod 2^64 */
#define PZC_COMP_IN_C0 ((int32_t)1291797190) /* x x_app: 78845.0433 in Q17.14 */
#define PZC_COMP_IN_SH0 28u

/* comp_deadzone: g (normalised, 27 fractional bits) */
#define PZC_COMP_DEADZONE_START ((uint64_t)18446744071919899788u) /* bias 156505228 (1.16605482) - sum 2^(62-SH), mod 2^64 */
#define PZC_COMP_DEADZONE_C0 ((int32_t)-1264020779) /* x dz0: -0.0735756929 in */
#define PZC_COMP_DEADZONE_SH0 34u
#define PZC_COMP_DEADZONE_C1 ((int32_t)1109914166) /* x dz1: 0.0646055074 in */
#define PZC_COMP_DEADZONE_SH1 34u
#define PZC_COMP_DEADZONE_C2 ((int32_t)1269191413) /* x dz2: 0.0738766634 in */
#define PZC_COMP_DEADZONE_SH2 34u
#define PZC_COMP_DEADZONE_C3 ((int32_t)1188406231) /* x dz3: 0.138348694 in */
#define PZC_COMP_DEADZONE_SH3 33u
/* x dz4: exactly 1.0, added without a multiply */
#define PZC_COMP_DEADZONE_C5 ((int32_t)1080839091) /* x dz5: 0.0629131153 in */
#define PZC_COMP_DEADZONE_SH5 34u
#define PZC_COMP_DEADZONE_C6 ((int32_t)-1729534190) /* x dz6: -0.10067214 in */
#define PZC_COMP_DEADZONE_SH6 34u
#define PZC_COMP_DEADZONE_C7 ((int32_t)1207875774) /* x dz7: 0.00878845293 in */
#define PZC_COMP_DEADZONE_SH7 37u
#define PZC_COMP_DEADZONE_C8 ((int32_t)-1596113472) /* x dz8: -0.011613254 in */
#define PZC_COMP_DEADZONE_SH8 37u

/* comp_out: un (voltage_normalised, 26 fractional bits) */
#define PZC_COMP_OUT_START ((uint64_t)18446744070081478656u) /* bias 0 (0) - sum 2^(62-SH), mod 2^64 */
#define PZC_COMP_OUT_C0 ((int32_t)1783735978) /* x z0: 1.66123358 in Q1.30 */
#define PZC_COMP_OUT_SH0 31u
#define PZC_COMP_OUT_C1 ((int32_t)-1522649848) /* x z1: -0.354519544 in */
#define PZC_COMP_OUT_SH1 33u
#define PZC_COMP_OUT_C2 ((int32_t)-1222393934) /* x z2: -0.142305383 in */
#define PZC_COMP_OUT_SH2 34u
#define PZC_COMP_OUT_C3 ((int32_t)-1192342614) /* x z3: -0.0694034746 in */
#define PZC_COMP_OUT_SH3 35u
#define PZC_COMP_OUT_C4 ((int32_t)-1671999347) /* x z4: -0.097323171 in */
#define PZC_COMP_OUT_SH4 35u
#define PZC_COMP_OUT_C5 ((int32_t)-1844204719) /* x z5: -0.0536734215 in */
#define PZC_COMP_OUT_SH5 36u
#define PZC_COMP_OUT_C6 ((int32_t)-1664507988) /* x z6: -0.00302772239 in */
#define PZC_COMP_OUT_SH6 40u
#define PZC_COMP_OUT_C7 ((int32_t)-1489975607) /* x z7: -0.0867279949 in */
#define PZC_COMP_OUT_SH7 35u
#define PZC_COMP_OUT_C8 ((int32_t)2093685996) /* x z8: 0.0609342822 in */
#define PZC_COMP_OUT_SH8 36u
#define PZC_COMP_OUT_C9 ((int32_t)-1219433489) /* x z9: -0.070980371 in */
#define PZC_COMP_OUT_SH9 35u

/* dac: code (code, 0 fractional bits), clamped */
#define PZC_DAC_START ((uint64_t)18446744073709060096u) /* bias 32768 (32768) - sum 2^(62-SH), mod 2^64 */
#define PZC_DAC_C0 ((int32_t)2022047744) /* x un: 15427 in Q14.17 */
#define PZC_DAC_SH0 43u
#define PZC_DAC_LO ((int32_t)26215) /* 26215 */
#define PZC_DAC_HI ((int32_t)65535) /* 65535 */

/* Limits and tables */
#define PZC_WORD_MIN (((int32_t)-2147483647) - 1) /* storage word: 32 bits */
#define PZC_WORD_MAX ((int32_t)2147483647)
#define PZC_X_APP_MIN ((int32_t)-7861703) /* -3.5750887e-06 */
#define PZC_X_APP_MAX ((int32_t)59999633) /* 2.72846744e-05 */
#define PZC_U_MIN ((int32_t)-1124626) /* -1.07252661 */
#define PZC_U_MAX ((int32_t)8583016) /* 8.18540231 */
#define PZC_SLIDING_MAX ((int32_t)820271108) /* 6.111496 */
#define PZC_RATIO_ONE ((int32_t)1073741824) /* 1 */
#define PZC_INTEGRAL_MAX ((int32_t)675019415) /* 1.19907535e-06 */
#define PZC_CODE_MIN ((int32_t)26215) /* 26215 */
#define PZC_CODE_MAX ((int32_t)65535) /* 65535 */
#define PZC_PLAY_STATE_MAX ((int32_t)699622702) /* 5.21259533 */
#define PZC_PLAY_R0 ((int32_t)0) /* r'_0 = 0 */
#define PZC_PLAY_R1 ((int32_t)8079401) /* r'_1 = 0.0601962307 */
#define PZC_PLAY_R2 ((int32_t)18350794) /* r'_2 = 0.136724068 */
#define PZC_PLAY_R3 ((int32_t)29877480) /* r'_3 = 0.22260457 */
#define PZC_PLAY_R4 ((int32_t)42134748) /* r'_4 = 0.313928339 */
#define PZC_PLAY_R5 ((int32_t)55587705) /* r'_5 = 0.414160677 */
#define PZC_PLAY_R6 ((int32_t)69805555) /* r'_6 = 0.520091916 */
#define PZC_PLAY_R7 ((int32_t)84069153) /* r'_7 = 0.626364003 */
#define PZC_PLAY_R8 ((int32_t)99780863) /* r'_8 = 0.743425359 */
#define PZC_PLAY_R9 ((int32_t)114446467) /* r'_9 = 0.852692627 */
#define PZC_DEADZONE_D0 ((int32_t)-107374182) /* d'_0 = -0.8 */
#define PZC_DEADZONE_D1 ((int32_t)-80530637) /* d'_1 = -0.6 */
#define PZC_DEADZONE_D2 ((int32_t)-53687091) /* d'_2 = -0.4 */
#define PZC_DEADZONE_D3 ((int32_t)-26843546) /* d'_3 = -0.2 */
#define PZC_DEADZONE_D4 ((int32_t)0) /* d'_4 = 0 */
#define PZC_DEADZONE_D5 ((int32_t)26843546) /* d'_5 = 0.2 */
#define PZC_DEADZONE_D6 ((int32_t)53687091) /* d'_6 = 0.4 */
#define PZC_DEADZONE_D7 ((int32_t)80530637) /* d'_7 = 0.6 */
#define PZC_DEADZONE_D8 ((int32_t)107374182) /* d'_8 = 0.8 */

#endif
