"""The project's only unit conversions. Feet, knots and pounds appear only in the JSBSim adapter."""

import math

FT_TO_M = 0.3048
M_TO_FT = 1.0 / FT_TO_M
KT_TO_MPS = 1852.0 / 3600.0
MPS_TO_FPS = M_TO_FT
LB_TO_KG = 0.45359237
KG_TO_LB = 1.0 / LB_TO_KG
LBF_TO_N = 4.4482216152605
N_TO_LBF = 1.0 / LBF_TO_N
DEG_TO_RAD = math.pi / 180.0
