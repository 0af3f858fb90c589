/**
 * @file pzc_params_f64.h
 * @brief Parameters of the controller step (double flavour), generated from design.json.
 *
 * Do not edit: regenerate with `python -m codegen design.json -o DIR`.
 * Real values of the same coefficients, in SI units.
 */
#ifndef PZC_F64_PARAMS_H
#define PZC_F64_PARAMS_H

#include <stdint.h>

/* pos_adc: y (position, 41 fractional bits) */
#define PZC_POS_ADC_BIAS (-9.999999999999999e-06)
#define PZC_POS_ADC_C0 (7.629394531249999e-10) /* x pos_code */

/* force_adc: fe_raw (force, 20 fractional bits) */
#define PZC_FORCE_ADC_BIAS (-2.0)
#define PZC_FORCE_ADC_C0 (0.000152587890625) /* x force_code */

/* force_filter: fe (force, 20 fractional bits) */
#define PZC_FORCE_FILTER_BIAS (0.0)
#define PZC_FORCE_FILTER_C0 (0.8731200265675801) /* x fe */
#define PZC_FORCE_FILTER_C1 (0.12687997343241986) /* x fe_raw */

/* obs_init_d: d (force, 20 fractional bits) */
#define PZC_OBS_INIT_D_BIAS (0.0)
#define PZC_OBS_INIT_D_C0 (300000.0) /* x y */
#define PZC_OBS_INIT_D_C1 (1.0) /* x fe_raw */

/* obs_predict_x: xp (position, 41 fractional bits) */
#define PZC_OBS_PREDICT_X_BIAS (0.0)
#define PZC_OBS_PREDICT_X_C0 (0.9993201394839742) /* x x */
#define PZC_OBS_PREDICT_X_C1 (9.753427797815779e-05) /* x v */
#define PZC_OBS_PREDICT_X_C2 (2.266201720085738e-09) /* x d */
#define PZC_OBS_PREDICT_X_C3 (2.266201720085738e-09) /* x w */

/* obs_predict_v: vp (velocity, 30 fractional bits) */
#define PZC_OBS_PREDICT_V_BIAS (0.0)
#define PZC_OBS_PREDICT_V_C0 (-13.484001563800614) /* x x */
#define PZC_OBS_PREDICT_V_C1 (0.9508676271980507) /* x v */
#define PZC_OBS_PREDICT_V_C2 (4.4946671879335384e-05) /* x d */
#define PZC_OBS_PREDICT_V_C3 (4.4946671879335384e-05) /* x w */

/* obs_predict_d: dp (force, 20 fractional bits) */
#define PZC_OBS_PREDICT_D_BIAS (0.0)
#define PZC_OBS_PREDICT_D_C0 (1.0) /* x d */

/* obs_correct_x: x (position, 41 fractional bits) */
#define PZC_OBS_CORRECT_X_BIAS (0.0)
#define PZC_OBS_CORRECT_X_C0 (1.0) /* x xp */
#define PZC_OBS_CORRECT_X_C1 (0.22381889591076312) /* x innov */

/* obs_correct_v: v (velocity, 30 fractional bits) */
#define PZC_OBS_CORRECT_V_BIAS (0.0)
#define PZC_OBS_CORRECT_V_C0 (1.0) /* x vp */
#define PZC_OBS_CORRECT_V_C1 (281.76844354135864) /* x innov */

/* obs_correct_d: d (force, 20 fractional bits) */
#define PZC_OBS_CORRECT_D_BIAS (0.0)
#define PZC_OBS_CORRECT_D_C0 (1.0) /* x dp */
#define PZC_OBS_CORRECT_D_C1 (665098.3430163417) /* x innov */

/* obs_accel: a (acceleration, 22 fractional bits) */
#define PZC_OBS_ACCEL_BIAS (0.0)
#define PZC_OBS_ACCEL_C0 (-138248.84792626728) /* x x */
#define PZC_OBS_ACCEL_C1 (-496.77419354838713) /* x v */
#define PZC_OBS_ACCEL_C2 (0.4608294930875576) /* x d */
#define PZC_OBS_ACCEL_C3 (0.4608294930875576) /* x wa */

/* sliding: S_new (sliding, 27 fractional bits), clamped */
#define PZC_SLIDING_BIAS (0.0)
#define PZC_SLIDING_C0 (1.0) /* x S */
#define PZC_SLIDING_C1 (0.0001) /* x dde */
#define PZC_SLIDING_C2 (0.04904325) /* x de */
#define PZC_SLIDING_C3 (12.5) /* x e */
#define PZC_SLIDING_C4 (0.000125) /* x fe */
#define PZC_SLIDING_LO (-6.111496)
#define PZC_SLIDING_HI (6.111496)

/* ratio: r (ratio, 30 fractional bits), clamped */
#define PZC_RATIO_BIAS (0.0)
#define PZC_RATIO_C0 (1.3090084653577454) /* x S_new */
#define PZC_RATIO_LO (-1.0)
#define PZC_RATIO_HI (1.0)

/* law: u (force, 20 fractional bits) */
#define PZC_LAW_BIAS (0.0)
#define PZC_LAW_C0 (1078.0) /* x v */
#define PZC_LAW_C1 (300000.0) /* x x */
#define PZC_LAW_C2 (-1.7125) /* x fe */
#define PZC_LAW_C3 (-1.0) /* x d */
#define PZC_LAW_C4 (2.17) /* x ad */
#define PZC_LAW_C5 (-1064.238525) /* x de */
#define PZC_LAW_C6 (-271250.0) /* x e */
#define PZC_LAW_C7 (-0.311264) /* x S_new */
#define PZC_LAW_C8 (-1.31305) /* x r */

/* command: x_app (position, 41 fractional bits), clamped */
#define PZC_COMMAND_BIAS (0.0)
#define PZC_COMMAND_C0 (3.3333333333333333e-06) /* x u */
#define PZC_COMMAND_LO (-3.5750886953380145e-06)
#define PZC_COMMAND_HI (2.7284674359173925e-05)

/* applied: u_prev (force, 20 fractional bits) */
#define PZC_APPLIED_BIAS (0.0)
#define PZC_APPLIED_C0 (300000.0) /* x x_app */

/* pid_deriv: pid_D (velocity, 30 fractional bits) */
#define PZC_PID_DERIV_BIAS (0.0)
#define PZC_PID_DERIV_C0 (0.9544496205776085) /* x pid_D */
#define PZC_PID_DERIV_C1 (455.50379422391484) /* x pid_de */

/* pid_integral: pid_I_new (integral, 49 fractional bits), clamped */
#define PZC_PID_INTEGRAL_BIAS (0.0)
#define PZC_PID_INTEGRAL_C0 (1.0) /* x pid_I */
#define PZC_PID_INTEGRAL_C1 (0.0001) /* x pid_e */
#define PZC_PID_INTEGRAL_LO (-1.1990753548300237e-06)
#define PZC_PID_INTEGRAL_HI (1.1990753548300237e-06)

/* pid_out: pid_x_cmd (position, 41 fractional bits) */
#define PZC_PID_OUT_BIAS (0.0)
#define PZC_PID_OUT_C0 (1.0) /* x xd */
#define PZC_PID_OUT_C1 (0.106555) /* x pid_e */
#define PZC_PID_OUT_C2 (25.7363) /* x pid_I_new */
#define PZC_PID_OUT_C3 (0.00022053) /* x pid_D */

/* pid_applied: pid_u (force, 20 fractional bits) */
#define PZC_PID_APPLIED_BIAS (0.0)
#define PZC_PID_APPLIED_C0 (300000.0) /* x pid_x_cmd */

/* comp_in: yn (normalised, 27 fractional bits) */
#define PZC_COMP_IN_BIAS (-0.9996270452358036)
#define PZC_COMP_IN_C0 (78845.04331087584) /* x x_app */

/* comp_deadzone: g (normalised, 27 fractional bits) */
#define PZC_COMP_DEADZONE_BIAS (1.1660548176992183)
#define PZC_COMP_DEADZONE_C0 (-0.07357569285905942) /* x dz0 */
#define PZC_COMP_DEADZONE_C1 (0.06460550739049808) /* x dz1 */
#define PZC_COMP_DEADZONE_C2 (0.07387666338636478) /* x dz2 */
#define PZC_COMP_DEADZONE_C3 (0.13834869377609516) /* x dz3 */
#define PZC_COMP_DEADZONE_C4 (1.0) /* x dz4 */
#define PZC_COMP_DEADZONE_C5 (0.06291311531469224) /* x dz5 */
#define PZC_COMP_DEADZONE_C6 (-0.10067213967833134) /* x dz6 */
#define PZC_COMP_DEADZONE_C7 (0.008788452930562077) /* x dz7 */
#define PZC_COMP_DEADZONE_C8 (-0.011613253966030412) /* x dz8 */

/* comp_out: un (voltage_normalised, 26 fractional bits) */
#define PZC_COMP_OUT_BIAS (0.0)
#define PZC_COMP_OUT_C0 (1.6612335838217593) /* x z0 */
#define PZC_COMP_OUT_C1 (-0.35451954410119735) /* x z1 */
#define PZC_COMP_OUT_C2 (-0.14230538321712366) /* x z2 */
#define PZC_COMP_OUT_C3 (-0.06940347454862808) /* x z3 */
#define PZC_COMP_OUT_C4 (-0.09732317101187617) /* x z4 */
#define PZC_COMP_OUT_C5 (-0.053673421463760834) /* x z5 */
#define PZC_COMP_OUT_C6 (-0.003027722392198165) /* x z6 */
#define PZC_COMP_OUT_C7 (-0.08672799489596464) /* x z7 */
#define PZC_COMP_OUT_C8 (0.060934282245359773) /* x z8 */
#define PZC_COMP_OUT_C9 (-0.07098037102214552) /* x z9 */

/* dac: code (code, 0 fractional bits), clamped */
#define PZC_DAC_BIAS (32768.0)
#define PZC_DAC_C0 (15427.0) /* x un */
#define PZC_DAC_LO (26215.0)
#define PZC_DAC_HI (65535.0)

/* Limits and tables */
#define PZC_X_APP_MIN (-3.5750886953380145e-06)
#define PZC_X_APP_MAX (2.7284674359173925e-05)
#define PZC_U_MIN (-1.0725266086014043)
#define PZC_U_MAX (8.185402307752177)
#define PZC_SLIDING_MAX (6.111496)
#define PZC_RATIO_ONE (1.0)
#define PZC_INTEGRAL_MAX (1.1990753548300237e-06)
#define PZC_CODE_MIN (26215.0)
#define PZC_CODE_MAX (65535.0)
#define PZC_PLAY_STATE_MAX (5.212595331783051)
#define PZC_F64_XD_MIN (-4.9999999999999996e-06) /* xd's declared range */
#define PZC_F64_XD_MAX (2.9999999999999997e-05)
#define PZC_F64_VD_MIN (-0.002) /* vd's declared range */
#define PZC_F64_VD_MAX (0.002)
#define PZC_F64_AD_MIN (-1.0) /* ad's declared range */
#define PZC_F64_AD_MAX (1.0)
#define PZC_PLAY_R0 (0.0)
#define PZC_PLAY_R1 (0.0601962306648921)
#define PZC_PLAY_R2 (0.13672406840158985)
#define PZC_PLAY_R3 (0.22260457044138612)
#define PZC_PLAY_R4 (0.313928339175959)
#define PZC_PLAY_R5 (0.41416067663735867)
#define PZC_PLAY_R6 (0.5200919161562404)
#define PZC_PLAY_R7 (0.6263640025479363)
#define PZC_PLAY_R8 (0.7434253590330687)
#define PZC_PLAY_R9 (0.8526926269522587)
#define PZC_DEADZONE_D0 (-0.8)
#define PZC_DEADZONE_D1 (-0.6)
#define PZC_DEADZONE_D2 (-0.4)
#define PZC_DEADZONE_D3 (-0.2)
#define PZC_DEADZONE_D4 (0.0)
#define PZC_DEADZONE_D5 (0.2)
#define PZC_DEADZONE_D6 (0.4)
#define PZC_DEADZONE_D7 (0.6)
#define PZC_DEADZONE_D8 (0.7999999999999999)

#endif
