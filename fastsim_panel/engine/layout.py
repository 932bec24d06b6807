"""Index constants of the kernel's packed arrays.

The kernel works on plain float64 arrays so that numba compiles it in nopython
mode and a batch of runs is one call:

* ``par[r, P_*]``  scalar vehicle / run parameters of run r;
* ``fc_tab[r, FC_*, :]`` and ``mc_tab[r, MC_*, :]`` the efficiency tables;
* per-step inputs, flat over all runs, run r spanning ``off[r]:off[r+1]``:
  ``inp[IN_*, k]``;
* per-step history ``hist[H_*, k]`` (same flat layout);
* ``summ[r, S_*]`` the run's scalar results.
"""

from __future__ import annotations

# --- powertrain codes (par[P_PT_TYPE])
PT_CONV = 0
PT_HEV = 1
PT_PHEV = 2
PT_BEV = 3

# --- scalar parameters
P_MASS_KG = 0
P_DRAG_COEF = 1
P_FRONTAL_AREA_M2 = 2
P_FS_MAX_KW = 3
P_FS_TIME_TO_PEAK_S = 4
P_FC_MAX_KW = 5
P_FC_TIME_TO_PEAK_S = 6
P_MIN_FC_TIME_ON_S = 7
P_IDLE_FC_KW = 8
P_MC_MAX_KW = 9
P_MC_TIME_TO_PEAK_S = 10
P_ESS_MAX_KW = 11
P_ESS_MAX_KWH = 12
P_ESS_RTE = 13
P_MIN_SOC = 14
P_MAX_SOC = 15
P_WHEEL_INERTIA_KG_M2 = 16
P_NUM_WHEELS = 17
P_RR_COEF = 18
P_WHEEL_RADIUS_M = 19
P_ESS_DISCHG_FRAC = 20
P_ESS_CHG_FRAC = 21
P_ACCEL_BUF_SPEED_MPS = 22
P_ACCEL_BUF_FRAC = 23
P_HIGH_ACC_BUF_FRAC = 24
P_FC_ON_SPEED_MPS = 25
P_FC_ON_KW = 26
P_MAX_REGEN = 27
P_STOP_START = 28
P_ESS_TO_FUEL_OK = 29
P_ALT_EFF = 30
P_AUX_KW = 31
P_TRANS_EFF = 32
P_PT_TYPE = 33
P_IS_H2FC = 34
P_NO_ELEC_SYS = 35
P_NO_ELEC_AUX = 36
P_MAX_TRAC_MPS2 = 37
P_MAX_TRAC_FORCE_KN = 38
P_MAX_FC_EFF_KW = 39
P_MC_PEAK_EFF = 40
P_MC_MAX_ELEC_IN_KW = 41
P_MAX_REGEN_KWH = 42
P_REGEN_A = 43
P_REGEN_B = 44
P_GRAVITY_MPS2 = 45
P_INIT_SOC = 46
P_SIM_COUNT_MAX = 47
P_NEWTON_GAIN = 48
P_NEWTON_MAX_ITER = 49
P_NEWTON_XTOL = 50
P_THERMAL_ON = 51
P_MC_IN_MONOTONIC = 52
P_SS_AUX_BATT = 53  # 1.0: stop/start on the 12 V battery (conventional without traction battery)
P_SS_BATT_RTE = 54
P_SS_RECHARGE_MAX_KW = 55
P_SS_USABLE_KJ = 56
P_FC_FUEL_CUT_MPS = 57  # deceleration fuel cut-off above this speed [m/s]; 0: none (FASTSim)
N_PAR = 58

# --- efficiency tables
FC_KW_OUT = 0
FC_EFF = 1
N_FC_TAB = 2
MC_KW_OUT = 0
MC_KW_IN = 1
MC_EFF = 2
N_MC_TAB = 3

# --- per-step inputs
IN_TIME_S = 0
IN_SPEED_MPS = 1
IN_GRADE = 2
IN_AIR_DENSITY = 3
IN_HEADWIND_MPS = 4
IN_AUX_EXTRA_KW = 5
IN_AMBIENT_C = 6
N_IN = 7

# --- per-step history (attribute names of SimResult where they are public)
HIST_NAMES = [
    "speed_mps", "dist_m", "tractive_kw", "drag_kw", "rolling_kw", "inertial_kw", "ascent_kw",
    "brake_kw", "wheel_inertia_kw", "fuel_kw", "fc_out_kw", "fc_on", "ess_kw", "soc",
    "mc_out_kw", "mc_elec_in_kw", "aux_kw", "trans_in_kw", "trans_out_kw", "ess_loss_kw",
    "regen_kw", "trace_met",
]
H_SPEED_MPS = 0
H_DIST_M = 1
H_TRACTIVE_KW = 2
H_DRAG_KW = 3
H_ROLLING_KW = 4
H_INERTIAL_KW = 5
H_ASCENT_KW = 6
H_BRAKE_KW = 7
H_WHEEL_INERTIA_KW = 8
H_FUEL_KW = 9
H_FC_OUT_KW = 10
H_FC_ON = 11
H_ESS_KW = 12
H_SOC = 13
H_MC_OUT_KW = 14
H_MC_ELEC_IN_KW = 15
H_AUX_KW = 16
H_TRANS_IN_KW = 17
H_TRANS_OUT_KW = 18
H_ESS_LOSS_KW = 19
H_REGEN_KW = 20
H_TRACE_MET = 21
N_HIST = 22

# --- run summaries
SUMMARY_NAMES = [
    "fuel_kj", "dist_m", "soc_init", "soc_final", "trace_miss_mps", "ess_dischg_kj",
    "drag_kj", "ascent_kj", "rolling_kj", "brake_kj", "trans_loss_kj", "mc_loss_kj",
    "ess_loss_kj", "aux_kj", "fc_loss_kj", "ke_kj", "soc_iterations",
]
S_FUEL_KJ = 0
S_DIST_M = 1
S_SOC_INIT = 2
S_SOC_FINAL = 3
S_TRACE_MISS_MPS = 4
S_ESS_DISCHG_KJ = 5
S_DRAG_KJ = 6
S_ASCENT_KJ = 7
S_ROLLING_KJ = 8
S_BRAKE_KJ = 9
S_TRANS_LOSS_KJ = 10
S_MC_LOSS_KJ = 11
S_ESS_LOSS_KJ = 12
S_AUX_KJ = 13
S_FC_LOSS_KJ = 14
S_KE_KJ = 15
S_SOC_ITERATIONS = 16
N_SUMM = 17

# --- energy totals of a run, summed step by step inside the kernel [kJ] (copied into S_*)
T_FUEL_KJ = 0
T_DRAG_KJ = 1
T_ASCENT_KJ = 2
T_ROLLING_KJ = 3
T_BRAKE_KJ = 4
T_TRANS_LOSS_KJ = 5
T_MC_LOSS_KJ = 6
T_ESS_LOSS_KJ = 7
T_AUX_KJ = 8
T_FC_LOSS_KJ = 9
N_TOT = 10
