"""The work array's row numbers, written once (no imports: every layer may read them).

Every engine keeps the whole closed loop of a batch in one work array ``W`` of shape
``(W_ROWS, N)`` (robots on the last axis); :mod:`eeso.sim.layout` builds it, the loop's
kernels and the family members' kernels read and write these rows.
"""

from __future__ import annotations

# parameter rows (offsets inside the block of W_P): the plant's and the nominal robot's
# m, j, r, R, l; the gains; the limits; the linear observer's Ad (6 x 6) and Bd (6 x 4);
# the observer's output weight (y = p - w_out r), its input flag (1: the applied input)
# and the sample period Ts;
# then N_MEMBER rows for the chosen observer's parameters and N_MEMBER for the law's
# (:mod:`eeso.observers.family`, :mod:`eeso.controllers.family`)
P_ROBOT, P_MODEL, P_KP, P_KD, P_STEP, P_LIMIT, P_SPEED, P_AD, P_BD = (
    0,
    5,
    10,
    11,
    12,
    13,
    14,
    15,
    51,
)
P_WOUT, P_APPLIED, P_TS = 75, 76, 77
P_Z1, P_Z2 = 78, 79  # observer start: z1 from the first output (1) or 0; z2 at rest (1) or 0
N_MEMBER = 8  # parameter rows (and state rows) a family member may use
P_OBS = 80
P_LAW = P_OBS + N_MEMBER
N_PARAMS = P_LAW + N_MEMBER
# state rows (offsets inside the block of W_S): plant x, y, phi, v, w; observer z (6);
# the held torque tau (2); the law's own state (N_MEMBER rows: integrators, filters)
S_Z, S_TAU = 5, 11
S_LAW = 13
N_STATE = S_LAW + N_MEMBER

# the record of one sample (rows of W_OUT, and of an engine's (T, N_RECORD, N) record)
RECORD = {
    "state": slice(0, 5),
    "measurement": slice(5, 8),
    "u": slice(8, 10),
    "u_observer": slice(10, 12),
    "tau": slice(12, 14),
    "observer": slice(14, 20),
    "slip": slice(20, 22),
    "dv": slice(22, 23),
    "dw": slice(23, 24),
    "disturbance": slice(24, 26),  # the true lumped D (the controller model's l)
    "estimate_target": slice(26, 28),  # what z3 estimates
}
N_RECORD = 28
R_STATE, R_MEAS, R_U, R_UO, R_TAU, R_Z, R_SLIP, R_DV, R_DW, R_D, R_TARGET = (
    RECORD[k].start for k in RECORD
)  # fmt: skip

# rows of W
W_DIV = 0  # divergence step (-1: not diverged)
W_S = W_DIV + 1  # the N_STATE state rows
W_P = W_S + N_STATE  # the N_PARAMS parameter rows
W_M = W_P + N_PARAMS  # measured pose (3)
W_REF = W_M + 3  # reference sample (6): r_x, r_y, r_x', r_y', r_x'', r_y''
W_PHIR = W_REF + 6  # orientation reference
W_SLIP = W_PHIR + 1  # slip factors (2) of the right and left wheel
W_D = W_SLIP + 2  # d_v at the 3 stage times of one RK4 step, then d_w (6)
W_OUT = W_D + 6  # the N_RECORD record values of the sample
# the plant member's (eeso.plants.base) states beyond the rigid body's five (drive torques)
# and its parameter rows, N_PLANT each, after the rows every plant uses (which keep their
# places, and so the batch loop's memory layout)
N_PLANT = 8
W_PLANT_S = W_OUT + N_RECORD
W_PLANT_P = W_PLANT_S + N_PLANT
W_ROWS = W_PLANT_P + N_PLANT  # the loop's own rows
# then the metrics' accumulators (eeso.sim.streaming): as many rows as the registered metric
# members use (eeso.metrics.family.n_rows), laid out when the kernels are composed; a work
# array has W_ROWS + n_rows() rows
W_ACC = W_ROWS


__all__ = [name for name in dir() if name.isupper()]
