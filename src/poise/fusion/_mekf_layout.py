"""Layout of the MEKF kernel's packed vectors (private): the parameter vector ``prm`` (the
order of the :class:`~poise.fusion.mekf.MekfParams` fields), the auxiliary state ``aux`` and the
flag bits. :mod:`poise.fusion._mekf_kernels` re-exports every name.
"""

from __future__ import annotations

# -- packed parameters (index into prm; order of the MekfParams fields) ----------------------
GYR_NOISE = 0
GYR_RATE_NOISE = 1
BIAS_RW = 2
BIAS_INIT = 3
BIAS_CLIP = 4
TILT_INIT = 5
HEADING_INIT = 6
ACC_TAU = 7
ACC_NOISE = 8
ACC_REJECT = 9
ACC_MIN_NORM = 10
ACC_RANGE = 11
GRAVITY = 12
MAG_NOISE = 13
DECLINATION = 14
MAG_NORM_TH = 15
MAG_DIP_TH = 16
MAG_CUR_TAU = 17
MAG_REF_TAU = 18
MAG_NEW_TIME = 19
MAG_NEW_MIN_GYR = 20
MAG_MAX_REJECT = 21
REST_GYR_TH = 22
REST_ACC_TH = 23
REST_TIME = 24
REST_TAU = 25
REST_NOISE = 26
MAG_CALIBRATION = 27
MAG_CAL_WINDOW = 28
MAG_CAL_FAST_WINDOW = 29
MAG_CAL_FIT_TH = 30
MAG_CAL_MIN_SPREAD = 31
MAG_CAL_MIN_GAIN = 32
ACC_INIT_AVERAGE = 33
BIAS_STEP_K = 34
ACC_DYN_TH = 35
STALE_MAX = 36
MAG_CHI2 = 37
MAG_INNOV_TAU = 38
MAG_RETURN_TIME = 39
MAG_CAL_CORR_TIME = 40
MAG_CAL_CHI2 = 41
MAG_CAL_REJECT_TH = 42
MAG_CAL_REJECT_HOLD = 43
SMOOTH_TILT = 44
N_PRM = 45

# -- auxiliary state (index into aux) --------------------------------------------------------
A_INIT = 0  # 1 once the tilt is initialised from an accelerometer sample
A_HEAD_INIT = 1  # 1 once the heading is initialised from a magnetometer sample
A_GLP = 2  # 2..4 low-passed gyro (rest detection), rad/s
A_ALP = 5  # 5..7 low-passed accelerometer (rest detection), m/s²
A_LP_INIT = 8  # 1 once the rest low-pass filters hold a sample
A_REST_T = 9  # time the rest conditions have held, s
A_MCUR_N = 10  # low-passed current field norm
A_MCUR_D = 11  # low-passed current dip angle, rad
A_MREF_N = 12  # reference field norm (learned online)
A_MREF_D = 13  # reference dip, rad
A_MCAND_N = 14  # candidate new reference norm
A_MCAND_D = 15  # candidate new reference dip
A_MCAND_T = 16  # time the candidate has been stable while moving, s
A_MAG_INIT = 17  # 1 once the field statistics hold a sample
A_MDIST_T = 18  # time the field has been judged disturbed without a break, s
A_S1 = 19  # 19..21 first state of the Earth-frame accelerometer low-pass (m/s²)
A_S2 = 22  # 22..24 second state of that low-pass
A_MREF_T = 25  # time the reference field has been learned while undisturbed, s
A_LAST_G = 26  # 26..28 last valid gyro sample (raw), rad/s: bridges dropouts
A_GYR_AGE = 29  # time since that sample, s (inf before the first)
A_IM = 30  # 30..32 mean Earth-frame specific force of the averaging phase, m/s² (kept after)
A_IT = 33  # time spent in that phase, s (-1: over, or not started)
A_IC = 34  # 34..35 tilt corrections applied in that phase (sum of rotation vectors), rad
A_DYN = 36  # low-passed ‖R a − g e_z‖² (motion acceleration power, acc_tau), m²/s⁴
A_LAST_A = 37  # 37..39 previous raw accelerometer sample, m/s² (repeated-sample detection)
A_ASTALE_T = 40  # time the accelerometer sample has repeated unchanged, s
A_DW2 = 41  # |Δω|² between the last two distinct gyro samples, rad²/s²
A_MINNOV = 42  # low-passed heading innovation (mag_innov_tau), rad
A_MCHI_T = 43  # time the heading has been rejected by the χ² test without a break, s
A_MRET_T = 44  # time since the magnetometer was last rejected, s (inf: never)
N_AUX = 45

# -- flag bits (out_flags) -------------------------------------------------------------------
F_INVALID_GYR = 1
F_INVALID_ACC = 2
F_INVALID_MAG = 4
F_ACC_REJECTED = 8
F_MAG_DISTURBED = 16
F_REST = 32
F_GAP = 64
F_RESET = 128  # the state had become non-finite: restarted (see the kernel's guard)
