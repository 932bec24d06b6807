"""Unit conversion constants, used only at the edges (reading and writing).

Inside the model every quantity is SI (or kW / kWh where the name says so).
Exact definitions are used (NIST SP 811); FASTSim 2 rounds some of them
(1609.00 m/mi, 2.2369 mph per m/s), which changes results by about 0.02 %.
"""

M_PER_MI = 1609.344
MPS_PER_MPH = 0.44704
MPS_PER_KMH = 1.0 / 3.6
S_PER_H = 3600.0
J_PER_KWH = 3.6e6
W_PER_KW = 1000.0
KWH_PER_GGE = 33.7  # energy of one gallon of gasoline equivalent, EPA / FASTSim [kWh]
L_PER_GAL = 3.785411784
KG_PER_LB = 0.45359237
N_PER_LBF = 4.4482216152605
GRAVITY_MPS2 = 9.81  # FASTSim's value (standard gravity is 9.80665)
AIR_DENSITY_KG_PER_M3 = 1.2  # FASTSim's sea-level default at about 20 degC
J_PER_BTU = 1055.05585262
KG_PER_LBM = KG_PER_LB
ZERO_C_IN_K = 273.15


def mph_to_mps(mph):
    """Convert [mph] to [m/s].

    Parameters
    ----------
    mph : float or numpy.ndarray
        Speed [mph].
    """
    return mph * MPS_PER_MPH


def mps_to_mph(mps):
    """Convert [m/s] to [mph].

    Parameters
    ----------
    mps : float or numpy.ndarray
        Speed [m/s].
    """
    return mps / MPS_PER_MPH


def f_to_c(temp_f):
    """Convert [degF] to [degC].

    Parameters
    ----------
    temp_f : float or numpy.ndarray
        Temperature [degF].
    """
    return (temp_f - 32.0) * 5.0 / 9.0
