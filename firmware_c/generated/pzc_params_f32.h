/**
 * @file pzc_params_f32.h
 * @brief Parameters of the controller step (float flavour), generated from design.json.
 *
 * Do not edit: regenerate with `python -m codegen design.json -o DIR`.
 * Real values of the same coefficients, in SI units, each rounded once to float32 (a hexadecimal
 * literal, so the compiler rounds nothing).
 */
#ifndef PZC_F32_PARAMS_H
#define PZC_F32_PARAMS_H

#include <stdint.h>

/* pos_adc: y (position, 41 fractional bits) */
#define PZC_POS_ADC_BIAS (-0x1.4f8b58p-17f)
#define PZC_POS_ADC_C0 (0x1.a36e2ep-31f) /* x pos_code */

/* force_adc: fe_raw (force, 20 fractional bits) */
#define PZC_FORCE_ADC_BIAS (-0x1p+1f)
#define PZC_FORCE_ADC_C0 (0x1.4p-13f) /* x force_code */

/* force_filter: fe (force, 20 fractional bits) */
#define PZC_FORCE_FILTER_BIAS (0x0p+0f)
#define PZC_FORCE_FILTER_C0 (0x1.bf0996p-1f) /* x fe */
#define PZC_FORCE_FILTER_C1 (0x1.03d9a6p-3f) /* x fe_raw */

/* obs_init_d: d (force, 20 fractional bits) */
#define PZC_OBS_INIT_D_BIAS (0x0p+0f)
#define PZC_OBS_INIT_D_C0 (0x1.24f8p+18f) /* x y */
#define PZC_OBS_INIT_D_C1 (0x1p+0f) /* x fe_raw */

/* obs_predict_x: xp (position, 41 fractional bits) */
#define PZC_OBS_PREDICT_X_BIAS (0x0p+0f)
#define PZC_OBS_PREDICT_X_C0 (0x1.ffa6e4p-1f) /* x x */
#define PZC_OBS_PREDICT_X_C1 (0x1.9916a2p-14f) /* x v */
#define PZC_OBS_PREDICT_X_C2 (0x1.3776e2p-29f) /* x d */
#define PZC_OBS_PREDICT_X_C3 (0x1.3776e2p-29f) /* x w */

/* obs_predict_v: vp (velocity, 30 fractional bits) */
#define PZC_OBS_PREDICT_V_BIAS (0x0p+0f)
#define PZC_OBS_PREDICT_V_C0 (-0x1.af7cfp+3f) /* x x */
#define PZC_OBS_PREDICT_V_C1 (0x1.e6d82p-1f) /* x v */
#define PZC_OBS_PREDICT_V_C2 (0x1.790a3ep-15f) /* x d */
#define PZC_OBS_PREDICT_V_C3 (0x1.790a3ep-15f) /* x w */

/* obs_predict_d: dp (force, 20 fractional bits) */
#define PZC_OBS_PREDICT_D_BIAS (0x0p+0f)
#define PZC_OBS_PREDICT_D_C0 (0x1p+0f) /* x d */

/* obs_correct_x: x (position, 41 fractional bits) */
#define PZC_OBS_CORRECT_X_BIAS (0x0p+0f)
#define PZC_OBS_CORRECT_X_C0 (0x1p+0f) /* x xp */
#define PZC_OBS_CORRECT_X_C1 (0x1.ca619p-3f) /* x innov */

/* obs_correct_v: v (velocity, 30 fractional bits) */
#define PZC_OBS_CORRECT_V_BIAS (0x0p+0f)
#define PZC_OBS_CORRECT_V_C0 (0x1p+0f) /* x vp */
#define PZC_OBS_CORRECT_V_C1 (0x1.19c4b8p+8f) /* x innov */

/* obs_correct_d: d (force, 20 fractional bits) */
#define PZC_OBS_CORRECT_D_BIAS (0x0p+0f)
#define PZC_OBS_CORRECT_D_C0 (0x1p+0f) /* x dp */
#define PZC_OBS_CORRECT_D_C1 (0x1.44c14ap+19f) /* x innov */

/* obs_accel: a (acceleration, 22 fractional bits) */
#define PZC_OBS_ACCEL_BIAS (0x0p+0f)
#define PZC_OBS_ACCEL_C0 (-0x1.0e046cp+17f) /* x x */
#define PZC_OBS_ACCEL_C1 (-0x1.f0c632p+8f) /* x v */
#define PZC_OBS_ACCEL_C2 (0x1.d7e3bp-2f) /* x d */
#define PZC_OBS_ACCEL_C3 (0x1.d7e3bp-2f) /* x wa */

/* sliding: S_new (sliding, 27 fractional bits), clamped */
#define PZC_SLIDING_BIAS (0x0p+0f)
#define PZC_SLIDING_C0 (0x1p+0f) /* x S */
#define PZC_SLIDING_C1 (0x1.a36e2ep-14f) /* x dde */
#define PZC_SLIDING_C2 (0x1.91c326p-5f) /* x de */
#define PZC_SLIDING_C3 (0x1.9p+3f) /* x e */
#define PZC_SLIDING_C4 (0x1.0624dep-13f) /* x fe */
#define PZC_SLIDING_LO (-0x1.8722cp+2f)
#define PZC_SLIDING_HI (0x1.8722cp+2f)

/* ratio: r (ratio, 30 fractional bits), clamped */
#define PZC_RATIO_BIAS (0x0p+0f)
#define PZC_RATIO_C0 (0x1.4f1b2ep+0f) /* x S_new */
#define PZC_RATIO_LO (-0x1p+0f)
#define PZC_RATIO_HI (0x1p+0f)

/* law: u (force, 20 fractional bits) */
#define PZC_LAW_BIAS (0x0p+0f)
#define PZC_LAW_C0 (0x1.0d8p+10f) /* x v */
#define PZC_LAW_C1 (0x1.24f8p+18f) /* x x */
#define PZC_LAW_C2 (-0x1.b66666p+0f) /* x fe */
#define PZC_LAW_C3 (-0x1p+0f) /* x d */
#define PZC_LAW_C4 (0x1.15c29p+1f) /* x ad */
#define PZC_LAW_C5 (-0x1.0a0f44p+10f) /* x de */
#define PZC_LAW_C6 (-0x1.08e48p+18f) /* x e */
#define PZC_LAW_C7 (-0x1.3ebbfep-2f) /* x S_new */
#define PZC_LAW_C8 (-0x1.50240cp+0f) /* x r */

/* command: x_app (position, 41 fractional bits), clamped */
#define PZC_COMMAND_BIAS (0x0p+0f)
#define PZC_COMMAND_C0 (0x1.bf6476p-19f) /* x u */
#define PZC_COMMAND_LO (-0x1.dfd71cp-19f)
#define PZC_COMMAND_HI (0x1.c9c2c8p-16f)

/* applied: u_prev (force, 20 fractional bits) */
#define PZC_APPLIED_BIAS (0x0p+0f)
#define PZC_APPLIED_C0 (0x1.24f8p+18f) /* x x_app */

/* pid_deriv: pid_D (velocity, 30 fractional bits) */
#define PZC_PID_DERIV_BIAS (0x0p+0f)
#define PZC_PID_DERIV_C0 (0x1.e8ad9ep-1f) /* x pid_D */
#define PZC_PID_DERIV_C1 (0x1.c780f8p+8f) /* x pid_de */

/* pid_integral: pid_I_new (integral, 49 fractional bits), clamped */
#define PZC_PID_INTEGRAL_BIAS (0x0p+0f)
#define PZC_PID_INTEGRAL_C0 (0x1p+0f) /* x pid_I */
#define PZC_PID_INTEGRAL_C1 (0x1.a36e2ep-14f) /* x pid_e */
#define PZC_PID_INTEGRAL_LO (-0x1.41dfd4p-20f)
#define PZC_PID_INTEGRAL_HI (0x1.41dfd4p-20f)

/* pid_out: pid_x_cmd (position, 41 fractional bits) */
#define PZC_PID_OUT_BIAS (0x0p+0f)
#define PZC_PID_OUT_C0 (0x1p+0f) /* x xd */
#define PZC_PID_OUT_C1 (0x1.b47304p-4f) /* x pid_e */
#define PZC_PID_OUT_C2 (0x1.9bc7e2p+4f) /* x pid_I_new */
#define PZC_PID_OUT_C3 (0x1.ce7c24p-13f) /* x pid_D */

/* pid_applied: pid_u (force, 20 fractional bits) */
#define PZC_PID_APPLIED_BIAS (0x0p+0f)
#define PZC_PID_APPLIED_C0 (0x1.24f8p+18f) /* x pid_x_cmd */

/* comp_in: yn (normalised, 27 fractional bits) */
#define PZC_COMP_IN_BIAS (-0x1.ffcf1ep-1f)
#define PZC_COMP_IN_C0 (0x1.33fd0cp+16f) /* x x_app */

/* comp_deadzone: g (normalised, 27 fractional bits) */
#define PZC_COMP_DEADZONE_BIAS (0x1.2a8292p+0f)
#define PZC_COMP_DEADZONE_C0 (-0x1.2d5db4p-4f) /* x dz0 */
#define PZC_COMP_DEADZONE_C1 (0x1.089fc8p-4f) /* x dz1 */
#define PZC_COMP_DEADZONE_C2 (0x1.2e994cp-4f) /* x dz2 */
#define PZC_COMP_DEADZONE_C3 (0x1.1b569p-3f) /* x dz3 */
#define PZC_COMP_DEADZONE_C4 (0x1p+0f) /* x dz4 */
#define PZC_COMP_DEADZONE_C5 (0x1.01b12ep-4f) /* x dz5 */
#define PZC_COMP_DEADZONE_C6 (-0x1.9c5a64p-4f) /* x dz6 */
#define PZC_COMP_DEADZONE_C7 (0x1.1ffae2p-7f) /* x dz7 */
#define PZC_COMP_DEADZONE_C8 (-0x1.7c8b08p-7f) /* x dz8 */

/* comp_out: un (voltage_normalised, 26 fractional bits) */
#define PZC_COMP_OUT_BIAS (0x0p+0f)
#define PZC_COMP_OUT_C0 (0x1.a9469ap+0f) /* x z0 */
#define PZC_COMP_OUT_C1 (-0x1.6b072cp-2f) /* x z1 */
#define PZC_COMP_OUT_C2 (-0x1.237102p-3f) /* x z2 */
#define PZC_COMP_OUT_C3 (-0x1.1c46d2p-4f) /* x z3 */
#define PZC_COMP_OUT_C4 (-0x1.8ea2bep-4f) /* x z4 */
#define PZC_COMP_OUT_C5 (-0x1.b7b152p-5f) /* x z5 */
#define PZC_COMP_OUT_C6 (-0x1.8cd982p-9f) /* x z6 */
#define PZC_COMP_OUT_C7 (-0x1.633ce4p-4f) /* x z7 */
#define PZC_COMP_OUT_C8 (0x1.f32c74p-5f) /* x z8 */
#define PZC_COMP_OUT_C9 (-0x1.22bc5p-4f) /* x z9 */

/* dac: code (code, 0 fractional bits), clamped */
#define PZC_DAC_BIAS (0x1p+15f)
#define PZC_DAC_C0 (0x1.e218p+13f) /* x un */
#define PZC_DAC_LO (0x1.999cp+14f)
#define PZC_DAC_HI (0x1.fffep+15f)

/* Limits and tables */
#define PZC_X_APP_MIN (-0x1.dfd71cp-19f)
#define PZC_X_APP_MAX (0x1.c9c2c8p-16f)
#define PZC_U_MIN (-0x1.12911ap+0f)
#define PZC_U_MAX (0x1.05eedp+3f)
#define PZC_SLIDING_MAX (0x1.8722cp+2f)
#define PZC_RATIO_ONE (0x1p+0f)
#define PZC_INTEGRAL_MAX (0x1.41dfd4p-20f)
#define PZC_CODE_MIN (0x1.999cp+14f)
#define PZC_CODE_MAX (0x1.fffep+15f)
#define PZC_PLAY_STATE_MAX (0x1.4d9b2ap+2f)
#define PZC_F32_XD_MIN (-0x1.4f8b58p-18f) /* xd's declared range */
#define PZC_F32_XD_MAX (0x1.f75104p-16f)
#define PZC_F32_VD_MIN (-0x1.0624dep-9f) /* vd's declared range */
#define PZC_F32_VD_MAX (0x1.0624dep-9f)
#define PZC_F32_AD_MIN (-0x1p+0f) /* ad's declared range */
#define PZC_F32_AD_MAX (0x1p+0f)
#define PZC_PLAY_R0 (0x0p+0f)
#define PZC_PLAY_R1 (0x1.ed20a6p-5f)
#define PZC_PLAY_R2 (0x1.1802cap-3f)
#define PZC_PLAY_R3 (0x1.c7e4e8p-3f)
#define PZC_PLAY_R4 (0x1.41766ep-2f)
#define PZC_PLAY_R5 (0x1.a819bcp-2f)
#define PZC_PLAY_R6 (0x1.0a497cp-1f)
#define PZC_PLAY_R7 (0x1.40b2c8p-1f)
#define PZC_PLAY_R8 (0x1.7ca24p-1f)
#define PZC_PLAY_R9 (0x1.b4942p-1f)
#define PZC_DEADZONE_D0 (-0x1.99999ap-1f)
#define PZC_DEADZONE_D1 (-0x1.333334p-1f)
#define PZC_DEADZONE_D2 (-0x1.99999ap-2f)
#define PZC_DEADZONE_D3 (-0x1.99999ap-3f)
#define PZC_DEADZONE_D4 (0x0p+0f)
#define PZC_DEADZONE_D5 (0x1.99999ap-3f)
#define PZC_DEADZONE_D6 (0x1.99999ap-2f)
#define PZC_DEADZONE_D7 (0x1.333334p-1f)
#define PZC_DEADZONE_D8 (0x1.99999ap-1f)

#endif
