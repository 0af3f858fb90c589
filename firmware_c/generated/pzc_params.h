/**
 * @file pzc_params.h
 * @brief Parameters of the controller step (fixed flavour), generated from design.json.
 *
 * Do not edit: regenerate with `python -m codegen design.json -o DIR`.
 * A normal-form term (docs/fixed-point.md) computes floor(Q * signal / 2^32 + 1/2) with
 * Q = K * 2^32 + R, as K * signal + pzc_mulhr_s32(R, signal); the comment gives the real value,
 * K, R and Q's fractional bits (K of 0 or +-1 and R of 0 have no macro: they are folded).
 * A general-form term computes shift_round(C * signal, SH) (a negative SH shifts left).
 * Word: 32 bits, [-2147483648, 2147483647].
 * Signal formats (fractional bits): position 41, velocity 30, acceleration 22, sliding 27, ratio 30, integral 49, code 0, force 20, normalised 27, voltage_normalised 26.
 */
#ifndef PZC_PARAMS_H
#define PZC_PARAMS_H

#include <stdint.h>

/* pos_adc: y (position, 41 fractional bits) */
#define PZC_POS_ADC_BIAS ((int32_t)-21990233) /* -1e-05 */
/* x pos_code: 7.62939453e-10 = (1678 * 2^32 + -1195718895) * 2^-73 */
#define PZC_POS_ADC_K0 ((int32_t)1678)
#define PZC_POS_ADC_R0 ((int32_t)-1195718895)

/* force_adc: fe_raw (force, 20 fractional bits) */
#define PZC_FORCE_ADC_BIAS ((int32_t)-2097152) /* -2 */
/* x force_code: 0.000152587891 = (160 * 2^32 + 0) * 2^-52 */
#define PZC_FORCE_ADC_K0 ((int32_t)160)

/* force_filter: fe (force, 20 fractional bits) */
#define PZC_FORCE_FILTER_BIAS ((int32_t)0) /* 0 */
/* x fe: 0.873120027 = (1 * 2^32 + -544945336) * 2^-32 */
#define PZC_FORCE_FILTER_R0 ((int32_t)-544945336)
/* x fe_raw: 0.126879973 = (0 * 2^32 + 544945336) * 2^-32 */
#define PZC_FORCE_FILTER_R1 ((int32_t)544945336)

/* obs_init_d: d (force, 20 fractional bits) */
#define PZC_OBS_INIT_D_BIAS ((int32_t)0) /* 0 */
/* x y: 300000 = (0 * 2^32 + 614400000) * 2^-11 */
#define PZC_OBS_INIT_D_R0 ((int32_t)614400000)
/* x fe_raw: 1 = (1 * 2^32 + 0) * 2^-32 */

/* obs_predict_x: xp (position, 41 fractional bits) */
#define PZC_OBS_PREDICT_X_BIAS ((int32_t)0) /* 0 */
/* x x: 0.999320139 = (1 * 2^32 + -2919979) * 2^-32 */
#define PZC_OBS_PREDICT_X_R0 ((int32_t)-2919979)
/* x v: 9.7534278e-05 = (0 * 2^32 + 857920582) * 2^-43 */
#define PZC_OBS_PREDICT_X_R1 ((int32_t)857920582)
/* x d: 2.26620172e-09 = (0 * 2^32 + 20412130) * 2^-53 */
#define PZC_OBS_PREDICT_X_R2 ((int32_t)20412130)
/* x w: 2.26620172e-09 = (0 * 2^32 + 20412130) * 2^-53 */
#define PZC_OBS_PREDICT_X_R3 ((int32_t)20412130)

/* obs_predict_v: vp (velocity, 30 fractional bits) */
#define PZC_OBS_PREDICT_V_BIAS ((int32_t)0) /* 0 */
/* x x: -13.4840016 = (0 * 2^32 + -28278001) * 2^-21 */
#define PZC_OBS_PREDICT_V_R0 ((int32_t)-28278001)
/* x v: 0.950867627 = (1 * 2^32 + -211021934) * 2^-32 */
#define PZC_OBS_PREDICT_V_R1 ((int32_t)-211021934)
/* x d: 4.49466719e-05 = (0 * 2^32 + 197677553) * 2^-42 */
#define PZC_OBS_PREDICT_V_R2 ((int32_t)197677553)
/* x w: 4.49466719e-05 = (0 * 2^32 + 197677553) * 2^-42 */
#define PZC_OBS_PREDICT_V_R3 ((int32_t)197677553)

/* obs_predict_d: dp (force, 20 fractional bits) */
/* the identity of d: a copy, no constant */

/* obs_correct_x: x (position, 41 fractional bits) */
#define PZC_OBS_CORRECT_X_BIAS ((int32_t)0) /* 0 */
/* x xp: 1 = (1 * 2^32 + 0) * 2^-32 */
/* x innov: 0.223818896 = (0 * 2^32 + 961294838) * 2^-32 */
#define PZC_OBS_CORRECT_X_R1 ((int32_t)961294838)

/* obs_correct_v: v (velocity, 30 fractional bits) */
#define PZC_OBS_CORRECT_V_BIAS ((int32_t)0) /* 0 */
/* x vp: 1 = (1 * 2^32 + 0) * 2^-32 */
/* x innov: 281.768444 = (0 * 2^32 + 590911255) * 2^-21 */
#define PZC_OBS_CORRECT_V_R1 ((int32_t)590911255)

/* obs_correct_d: d (force, 20 fractional bits) */
#define PZC_OBS_CORRECT_D_BIAS ((int32_t)0) /* 0 */
/* x dp: 1 = (1 * 2^32 + 0) * 2^-32 */
/* x innov: 665098.343 = (0 * 2^32 + 1362121406) * 2^-11 */
#define PZC_OBS_CORRECT_D_R1 ((int32_t)1362121406)

/* obs_accel: a (acceleration, 22 fractional bits) */
#define PZC_OBS_ACCEL_BIAS ((int32_t)0) /* 0 */
/* x x: -138248.848 = (0 * 2^32 + -1132534562) * 2^-13 */
#define PZC_OBS_ACCEL_R0 ((int32_t)-1132534562)
/* x v: -496.774194 = (-2 * 2^32 + 255446644) * 2^-24 */
#define PZC_OBS_ACCEL_K1 ((int32_t)-2)
#define PZC_OBS_ACCEL_R1 ((int32_t)255446644)
/* x d: 0.460829493 = (2 * 2^32 + -672944185) * 2^-34 */
#define PZC_OBS_ACCEL_K2 ((int32_t)2)
#define PZC_OBS_ACCEL_R2 ((int32_t)-672944185)
/* x wa: 0.460829493 = (2 * 2^32 + -672944185) * 2^-34 */
#define PZC_OBS_ACCEL_K3 ((int32_t)2)
#define PZC_OBS_ACCEL_R3 ((int32_t)-672944185)

/* sliding: S_new (sliding, 27 fractional bits), clamped */
#define PZC_SLIDING_BIAS ((int32_t)0) /* 0 */
/* x S: 1 = (1 * 2^32 + 0) * 2^-32 */
/* x dde: 0.0001 = (0 * 2^32 + 13743895) * 2^-37 */
#define PZC_SLIDING_R1 ((int32_t)13743895)
/* x de: 0.04904325 = (0 * 2^32 + 26329894) * 2^-29 */
#define PZC_SLIDING_R2 ((int32_t)26329894)
/* x e: 12.5 = (0 * 2^32 + 3276800) * 2^-18 */
#define PZC_SLIDING_R3 ((int32_t)3276800)
/* x fe: 0.000125 = (0 * 2^32 + 68719477) * 2^-39 */
#define PZC_SLIDING_R4 ((int32_t)68719477)
#define PZC_SLIDING_LO ((int32_t)-820271108) /* -6.111496 */
#define PZC_SLIDING_HI ((int32_t)820271108) /* 6.111496 */

/* ratio: r (ratio, 30 fractional bits), clamped */
#define PZC_RATIO_BIAS ((int64_t)0LL) /* 0 */
/* x S_new: 1.30900847 = (10 * 2^32 + 2027515431) * 2^-35 */
#define PZC_RATIO_K0 ((int32_t)10)
#define PZC_RATIO_R0 ((int32_t)2027515431)
#define PZC_RATIO_LO ((int32_t)-1073741824) /* -1 */
#define PZC_RATIO_HI ((int32_t)1073741824) /* 1 */

/* law: u (force, 20 fractional bits) */
#define PZC_LAW_BIAS ((int32_t)0) /* 0 */
/* x v: 1078 = (1 * 2^32 + 226492416) * 2^-22 */
#define PZC_LAW_R0 ((int32_t)226492416)
/* x x: 300000 = (0 * 2^32 + 614400000) * 2^-11 */
#define PZC_LAW_R1 ((int32_t)614400000)
/* x fe: -1.7125 = (-2 * 2^32 + 1234803098) * 2^-32 */
#define PZC_LAW_K2 ((int32_t)-2)
#define PZC_LAW_R2 ((int32_t)1234803098)
/* x d: -1 = (-1 * 2^32 + 0) * 2^-32 */
/* x ad: 2.17 = (1 * 2^32 + -1964947538) * 2^-30 */
#define PZC_LAW_R4 ((int32_t)-1964947538)
/* x de: -1064.23852 = (-1 * 2^32 + -168772606) * 2^-22 */
#define PZC_LAW_R5 ((int32_t)-168772606)
/* x e: -271250 = (0 * 2^32 + -555520000) * 2^-11 */
#define PZC_LAW_R6 ((int32_t)-555520000)
/* x S_new: -0.311264 = (0 * 2^32 + -10444287) * 2^-25 */
#define PZC_LAW_R7 ((int32_t)-10444287)
/* x r: -1.31305 = (0 * 2^32 + -5507331) * 2^-22 */
#define PZC_LAW_R8 ((int32_t)-5507331)

/* command: x_app (position, 41 fractional bits), clamped */
#define PZC_COMMAND_BIAS ((int64_t)0LL) /* 0 */
/* x u: 3.33333333e-06 = (7 * 2^32 + -40773556) * 2^-53 */
#define PZC_COMMAND_K0 ((int32_t)7)
#define PZC_COMMAND_R0 ((int32_t)-40773556)
#define PZC_COMMAND_LO ((int32_t)-7861703) /* -3.5750887e-06 */
#define PZC_COMMAND_HI ((int32_t)59999633) /* 2.72846744e-05 */

/* applied: u_prev (force, 20 fractional bits) */
#define PZC_APPLIED_BIAS ((int32_t)0) /* 0 */
/* x x_app: 300000 = (0 * 2^32 + 614400000) * 2^-11 */
#define PZC_APPLIED_R0 ((int32_t)614400000)

/* pid_deriv: pid_D (velocity, 30 fractional bits) */
#define PZC_PID_DERIV_BIAS ((int32_t)0) /* 0 */
/* x pid_D: 0.954449621 = (1 * 2^32 + -195637390) * 2^-32 */
#define PZC_PID_DERIV_R0 ((int32_t)-195637390)
/* x pid_de: 455.503794 = (0 * 2^32 + 955260693) * 2^-21 */
#define PZC_PID_DERIV_R1 ((int32_t)955260693)

/* pid_integral: pid_I_new (integral, 49 fractional bits), clamped */
#define PZC_PID_INTEGRAL_BIAS ((int32_t)0) /* 0 */
/* x pid_I: 1 = (1 * 2^32 + 0) * 2^-32 */
/* x pid_e: 0.0001 = (0 * 2^32 + 109951163) * 2^-40 */
#define PZC_PID_INTEGRAL_R1 ((int32_t)109951163)
#define PZC_PID_INTEGRAL_LO ((int32_t)-675019415) /* -1.19907535e-06 */
#define PZC_PID_INTEGRAL_HI ((int32_t)675019415) /* 1.19907535e-06 */

/* pid_out: pid_x_cmd (position, 41 fractional bits) */
#define PZC_PID_OUT_BIAS ((int32_t)0) /* 0 */
/* x xd: 1 = (1 * 2^32 + 0) * 2^-32 */
/* x pid_e: 0.106555 = (0 * 2^32 + 457650240) * 2^-32 */
#define PZC_PID_OUT_R1 ((int32_t)457650240)
/* x pid_I_new: 25.7363 = (0 * 2^32 + 431783464) * 2^-24 */
#define PZC_PID_OUT_R2 ((int32_t)431783464)
/* x pid_D: 0.00022053 = (0 * 2^32 + 1939802394) * 2^-43 */
#define PZC_PID_OUT_R3 ((int32_t)1939802394)

/* pid_applied: pid_u (force, 20 fractional bits) */
#define PZC_PID_APPLIED_BIAS ((int32_t)0) /* 0 */
/* x pid_x_cmd: 300000 = (0 * 2^32 + 614400000) * 2^-11 */
#define PZC_PID_APPLIED_R0 ((int32_t)614400000)

/* comp_in: yn (normalised, 27 fractional bits) */
#define PZC_COMP_IN_BIAS ((int32_t)-134167671) /* -0.999627045 */
/* x x_app: 78845.0433 = (5 * 2^32 + -806081446) * 2^-18 */
#define PZC_COMP_IN_K0 ((int32_t)5)
#define PZC_COMP_IN_R0 ((int32_t)-806081446)

/* comp_deadzone: g (normalised, 27 fractional bits) */
#define PZC_COMP_DEADZONE_BIAS ((int32_t)156505228) /* 1.16605482 */
/* x dz0: -0.0735756929 = (0 * 2^32 + -316005195) * 2^-32 */
#define PZC_COMP_DEADZONE_R0 ((int32_t)-316005195)
/* x dz1: 0.0646055074 = (0 * 2^32 + 277478541) * 2^-32 */
#define PZC_COMP_DEADZONE_R1 ((int32_t)277478541)
/* x dz2: 0.0738766634 = (0 * 2^32 + 317297853) * 2^-32 */
#define PZC_COMP_DEADZONE_R2 ((int32_t)317297853)
/* x dz3: 0.138348694 = (0 * 2^32 + 594203115) * 2^-32 */
#define PZC_COMP_DEADZONE_R3 ((int32_t)594203115)
/* x dz4: 1 = (1 * 2^32 + 0) * 2^-32 */
/* x dz5: 0.0629131153 = (0 * 2^32 + 270209773) * 2^-32 */
#define PZC_COMP_DEADZONE_R5 ((int32_t)270209773)
/* x dz6: -0.10067214 = (0 * 2^32 + -432383548) * 2^-32 */
#define PZC_COMP_DEADZONE_R6 ((int32_t)-432383548)
/* x dz7: 0.00878845293 = (0 * 2^32 + 37746118) * 2^-32 */
#define PZC_COMP_DEADZONE_R7 ((int32_t)37746118)
/* x dz8: -0.011613254 = (0 * 2^32 + -49878546) * 2^-32 */
#define PZC_COMP_DEADZONE_R8 ((int32_t)-49878546)

/* comp_out: un (voltage_normalised, 26 fractional bits) */
#define PZC_COMP_OUT_BIAS ((int32_t)0) /* 0 */
/* x z0: 1.66123358 = (1 * 2^32 + -727495339) * 2^-31 */
#define PZC_COMP_OUT_R0 ((int32_t)-727495339)
/* x z1: -0.354519544 = (0 * 2^32 + -761324924) * 2^-31 */
#define PZC_COMP_OUT_R1 ((int32_t)-761324924)
/* x z2: -0.142305383 = (0 * 2^32 + -305598483) * 2^-31 */
#define PZC_COMP_OUT_R2 ((int32_t)-305598483)
/* x z3: -0.0694034745 = (0 * 2^32 + -149042827) * 2^-31 */
#define PZC_COMP_OUT_R3 ((int32_t)-149042827)
/* x z4: -0.097323171 = (0 * 2^32 + -208999918) * 2^-31 */
#define PZC_COMP_OUT_R4 ((int32_t)-208999918)
/* x z5: -0.0536734215 = (0 * 2^32 + -115262795) * 2^-31 */
#define PZC_COMP_OUT_R5 ((int32_t)-115262795)
/* x z6: -0.00302772239 = (0 * 2^32 + -6501984) * 2^-31 */
#define PZC_COMP_OUT_R6 ((int32_t)-6501984)
/* x z7: -0.0867279949 = (0 * 2^32 + -186246951) * 2^-31 */
#define PZC_COMP_OUT_R7 ((int32_t)-186246951)
/* x z8: 0.0609342822 = (0 * 2^32 + 130855375) * 2^-31 */
#define PZC_COMP_OUT_R8 ((int32_t)130855375)
/* x z9: -0.070980371 = (0 * 2^32 + -152429186) * 2^-31 */
#define PZC_COMP_OUT_R9 ((int32_t)-152429186)

/* dac: code (code, 0 fractional bits), clamped */
#define PZC_DAC_BIAS ((int32_t)32768) /* 32768 */
/* x un: 15427 = (0 * 2^32 + 987328) * 2^-6 */
#define PZC_DAC_R0 ((int32_t)987328)
#define PZC_DAC_LO ((int32_t)26215) /* 26215 */
#define PZC_DAC_HI ((int32_t)65535) /* 65535 */

/* Limits and tables */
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
#define PZC_XD_MIN ((int32_t)-10995116) /* xd's declared range, position class: -5e-06 */
#define PZC_XD_MAX ((int32_t)65970698) /* 3e-05 */
#define PZC_VD_MIN ((int32_t)-2147484) /* vd's declared range, velocity class: -0.002 */
#define PZC_VD_MAX ((int32_t)2147484) /* 0.002 */
#define PZC_AD_MIN ((int32_t)-4194304) /* ad's declared range, acceleration class: -1 */
#define PZC_AD_MAX ((int32_t)4194304) /* 1 */
/* r'_0 = 0: the identity play, no constant */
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
/* d'_4 = 0: feature 4 is yn itself, no constant */
#define PZC_DEADZONE_D5 ((int32_t)26843546) /* d'_5 = 0.2 */
#define PZC_DEADZONE_D6 ((int32_t)53687091) /* d'_6 = 0.4 */
#define PZC_DEADZONE_D7 ((int32_t)80530637) /* d'_7 = 0.6 */
#define PZC_DEADZONE_D8 ((int32_t)107374182) /* d'_8 = 0.8 */

#endif
