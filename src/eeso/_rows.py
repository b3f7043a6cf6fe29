"""The work array's row numbers, written once (no imports: every layer may read them).

Every engine keeps the whole closed loop of a batch in one work array ``W`` of shape
``(W_ROWS, N)`` (robots on the last axis); :mod:`eeso.sim.layout` builds it, the loop's
kernels and the family members' kernels read and write these rows.
"""

from __future__ import annotations

# parameter rows (offsets inside the block of W_P) every method shares: the plant's and the
# nominal robot's m, j, r, R, l; the gains; the limits; the observer's output weight
# (y = p - w_out r), its input flag (1: the applied input) and the sample period Ts
P_ROBOT, P_MODEL, P_KP, P_KD, P_STEP, P_LIMIT, P_SPEED = 0, 5, 10, 11, 12, 13, 14
P_WOUT, P_APPLIED, P_TS = 15, 16, 17
P_Z1, P_Z2 = 18, 19  # observer start: z1 from the first output (1) or 0; z2 at rest (1) or 0
N_PARAMS = 20
# state rows (offsets inside the block of W_S): plant x, y, phi, v, w; the held torque tau (2)
S_TAU = 5
N_STATE = S_TAU + 2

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
# then the metrics' accumulators (eeso.sim.streaming): as many rows as the registered metric
# members use (eeso.metrics.family.n_rows), in registry order
W_ACC = W_OUT + N_RECORD
N_ACC_BUILTIN = 24  # the built-in metrics' rows: where the members' rows start by default
W_MEMBERS = W_ACC + N_ACC_BUILTIN
# then the method's members, each as many rows as it declares (eeso.sim.layout.member_layout):
# the observer's state, the law's state, the observer's parameters, the law's parameters.
# Their first rows are compile-time constants of each compiled combination: the member
# kernels read these names, and eeso.sim.loop.compose binds each method's own. The values
# here are those of the paper's EESO (6 observer states, no law state, Ad and Bd as the
# observer's 60 parameters, the law's 2 weights), the default the unbound kernels run.
OBS_Z = W_MEMBERS  # the observer's first state row
LAW_S = OBS_Z + 6  # the law's first state row
OBS_P = LAW_S  # the observer's first parameter row
LAW_P = OBS_P + 60  # the law's first parameter row
W_ROWS = LAW_P + 2  # the paper's EESO's row count (each method's: its layout's rows)
# last, the plant member's (eeso.plants.base) states beyond the rigid body's five, then its
# parameter rows, as many as it declares; bound per combination like the members' rows. The
# rigid plant, the default here, has none (both blocks empty at the end of the array).
W_PLANT_S = W_ROWS  # the plant member's first further state row
W_PLANT_P = W_ROWS  # the plant member's first parameter row
# the rows of the six standard estimates z1x, z1y, z2x, z2y, z3x, z3y (the law's z0 .. z5,
# the record's "observer" rows), bound per combination as the observer declares them
Z0, Z1, Z2, Z3, Z4, Z5 = (OBS_Z + q for q in range(6))
