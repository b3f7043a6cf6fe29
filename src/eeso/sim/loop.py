"""The sampled closed loop, written once: what happens at each controller sample and between.

Three ``jitable`` kernels over the work array ``W`` (rows in :mod:`eeso._rows`) and a
robot index ``i`` (an integer in the compiled engine and the embedded controller, a slice
over the whole batch in the NumPy engine):

1. :func:`sample` - the controller: the measured pose and the reference (input rows), the
   method's law (``U`` and ``tau``), the actuator limits, the law's update after them, the
   input the observer is told, the record of what the controller saw and did, and the
   method's observer update; the torque is then held. At the first sample :func:`begin`
   starts the observer (:func:`start`) and the law.
2. :func:`supervise` - the simulator's side of the same sample: record the true state and
   inputs, the divergence check (a diverged robot's record, plant state and observer state
   become NaN), and the streaming metrics (:func:`eeso.sim.streaming.accumulate`).
3. :func:`advance` - one step of the plant member (:mod:`eeso.plants.base`; the rigid
   plant's RK4 by default) with the held torque (times the slip factors) and the
   disturbance at the stage times.

The method's members (its observer's ``update``, its law's ``control``, ``start`` and
``after``) are module globals that :func:`compose` binds in a copy of :func:`sample` and
:func:`begin`, together with the rows of the members' slots in the work array laid out for
that method (:func:`eeso.sim.layout.member_layout`: ``OBS_Z``, ``OBS_P``, ``LAW_S``,
``LAW_P``, the six estimates' rows ``Z0 .. Z5``), bound as constants into copies of the
member kernels (:func:`bind_rows`); each engine rebinds that copy to its own ``np`` and the
compiled engine keeps one compiled copy per combination (:func:`eeso.sim.compiled.shells`). The plant member's
``step`` and ``torque`` are bound the same way in copies of :func:`supervise` and
:func:`advance`, with the method's observer slot that :func:`supervise` blanks
(:func:`plant_kernels`). :func:`clock` is the
per-sample schedule's arithmetic (``t_k``, the steady window) that every shell calls.

Every engine is a shell that loads the sample's inputs (:func:`load`, from the chunk's input
table, :attr:`eeso.sim.inputs.Chunk.table`), calls ``sample`` then ``supervise``, copies the
record out (:func:`record`), stops by :func:`finished` and calls ``advance`` ``plant_steps``
times (each after :func:`load_stage`): the NumPy engine, the
compiled engine (one robot and many), :class:`eeso.Controller` (``sample`` only), the
MuJoCo plant (``sample`` and ``supervise``, MuJoCo in place of ``advance``), the generated C
(traced from ``begin`` and ``sample``) and the Gymnasium environment (``supervise`` and
``advance`` around the policy's torques).
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np

from eeso._jit import is_kernel, jitable
from eeso.controllers import Method, get_controller
from eeso.metrics.family import Sample
from eeso.model import heading_point, wrap_angle
from eeso.plants.base import LoopPlant
from eeso.plants.rigid import RIGID
from eeso.sim import streaming
from eeso.sim.kernels import actuate, estimate_target, observer_input
from eeso.sim.layout import (
    N_RECORD,
    OBS_Z,
    P_APPLIED,
    P_LIMIT,
    P_MODEL,
    P_SPEED,
    P_STEP,
    P_WOUT,
    P_Z1,
    P_Z2,
    R_D,
    R_DV,
    R_DW,
    R_MEAS,
    R_SLIP,
    R_STATE,
    R_TARGET,
    R_TAU,
    R_U,
    R_UO,
    R_Z,
    S_TAU,
    W_D,
    W_DIV,
    W_M,
    W_OUT,
    W_P,
    W_PHIR,
    W_PLANT_S,
    W_REF,
    W_S,
    W_SLIP,
    Z0,
    Z1,
    Z2,
    Z3,
    Z4,
    Z5,
    member_layout,
)
from eeso.sim.schedule import (  # the schedule's parts every shell calls, re-exported
    clock,
    finished,
    load,
    load_stage,
    record,
)
from eeso.sim.streaming import accumulate

_DEFAULT = get_controller("eeso")


@jitable
def start(W, i, yx, yy):  # type: ignore[no-untyped-def]
    """The observer's start at the first sample (every member alike).

    The estimate ``z1`` (rows ``Z0``, ``Z1``) at the first measured output ``y``
    (``observer.z1_init = "measurement"``) or zero; ``z2`` (``Z2``, ``Z3``) at zero or,
    with ``observer.z2_init = "reference"``, at ``-w_out r'`` (the robot at rest); every
    other state as it is (zero).
    """
    from_y = W[W_P + P_Z1, i] > 0.5
    at_rest = W[W_P + P_Z2, i] > 0.5
    w_out = W[W_P + P_WOUT, i]
    W[Z0, i] = np.where(from_y, yx, W[Z0, i])
    W[Z1, i] = np.where(from_y, yy, W[Z1, i])
    W[Z2, i] = np.where(at_rest, -w_out * W[W_REF + 2, i], W[Z2, i])
    W[Z3, i] = np.where(at_rest, -w_out * W[W_REF + 3, i], W[Z3, i])


@jitable
def measured_errors(W, i):  # type: ignore[no-untyped-def]
    """The tracking error ``e = p_meas - r`` and the observer's output ``y = p_meas - w_out r``.

    Of this sample; ``p_meas`` is the measured pose's heading point with the model's ``l``.
    """
    pmx, pmy = heading_point(W[W_M, i], W[W_M + 1, i], W[W_M + 2, i], W[W_P + P_MODEL + 4, i])
    rx, ry = W[W_REF, i], W[W_REF + 1, i]
    w_out = W[W_P + P_WOUT, i]
    return pmx - rx, pmy - ry, pmx - w_out * rx, pmy - w_out * ry


@jitable
def begin(W, i):  # type: ignore[no-untyped-def]
    """The first sample's start of the method's observer (:func:`start`) and law."""
    ex, ey, yx, yy = measured_errors(W, i)
    if HAS_OBSERVER:
        start(W, i, yx, yy)
    law_start(W, i, ex, ey)


@jitable
def sample(W, i, first):  # type: ignore[no-untyped-def]
    """One controller sample of robot(s) ``i``: law, limits, observer input, record, update.

    Reads the measured pose ``W_M``, the reference ``W_REF``, the held torque (``W_S``;
    ``v, w`` there feed the wheel-speed limit and the encoders), the members' state and the
    parameters; writes the controller's record rows (measurement, ``U``, the observer's
    ``U``, ``tau``, the six estimates ``z`` the law used: rows ``Z0 .. Z5`` of the
    observer's state), the updated state and the new held torque. ``first``: the first
    sample (the observer and the law start here).

    The method's members are the module globals ``law_control``, ``law_start``,
    ``law_after``, ``observer_update`` and ``HAS_OBSERVER``, and the rows of their slots
    (``Z0 .. Z5``, ``OBS_Z`` ...); :func:`compose` binds them.
    """
    p = W_P
    nm, nj, nr, nR, nl = (
        W[p + P_MODEL, i], W[p + P_MODEL + 1, i], W[p + P_MODEL + 2, i],
        W[p + P_MODEL + 3, i], W[p + P_MODEL + 4, i],
    )  # fmt: skip
    mx, my, mphi = W[W_M, i], W[W_M + 1, i], W[W_M + 2, i]
    v, w = W[W_S + 3, i], W[W_S + 4, i]
    ex, ey, yx, yy = measured_errors(W, i)
    if first:
        begin(W, i)
    z0, z1, z2, z3, z4, z5 = W[Z0, i], W[Z1, i], W[Z2, i], W[Z3, i], W[Z4, i], W[Z5, i]
    ux, uy, trc, tlc = law_control(W, i, ex, ey, mphi, z0, z1, z2, z3, z4, z5)
    tr, tl = actuate(
        trc, tlc, W[W_S + S_TAU, i], W[W_S + S_TAU + 1, i], v, w, W[p + P_STEP, i],
        W[p + P_LIMIT, i], W[p + P_SPEED, i], W[p + 2, i], W[p + 3, i],
    )  # fmt: skip
    law_after(W, i, ex, ey, trc, tlc, tr, tl)
    o = W_OUT
    W[o + R_MEAS, i] = mx
    W[o + R_MEAS + 1, i] = my
    W[o + R_MEAS + 2, i] = mphi
    W[o + R_U, i] = ux
    W[o + R_U + 1, i] = uy
    W[o + R_TAU, i] = tr
    W[o + R_TAU + 1, i] = tl
    W[W_S + S_TAU, i] = tr
    W[W_S + S_TAU + 1, i] = tl
    if HAS_OBSERVER:
        uox, uoy = observer_input(
            mphi, tr, tl, ux, uy, W[p + P_APPLIED, i], nm, nj, nr, nR, nl
        )  # fmt: skip
        W[o + R_UO, i] = uox
        W[o + R_UO + 1, i] = uoy
        W[o + R_Z, i] = z0
        W[o + R_Z + 1, i] = z1
        W[o + R_Z + 2, i] = z2
        W[o + R_Z + 3, i] = z3
        W[o + R_Z + 4, i] = z4
        W[o + R_Z + 5, i] = z5
        observer_update(W, i, uox, uoy, yx, yy)  # the observer's state, in its slot
    else:  # no observer: U_observer and z are NaN
        W[o + R_UO, i] = np.nan
        W[o + R_UO + 1, i] = np.nan
        for q in range(6):
            W[o + R_Z + q, i] = np.nan


@jitable
def supervise(W, i, k, tk, steady, thr2, w_out):  # type: ignore[no-untyped-def]
    """The simulator's part of sample ``k`` (time ``tk``) after :func:`sample`.

    Records the true state, slip factors, ``d_v, d_w``, the true ``D`` and what ``z3``
    estimates; checks divergence (``|p - r|^2`` not below ``thr2``, the tracked point using
    the controller's ``l``): a robot diverging here gets ``W_DIV = k`` and NaN in its record,
    plant state and observer state (the ``N_OBS_Z`` rows of the observer's slot from
    ``OBS_Z``, bound per method by :func:`plant_kernels`), so later samples stay NaN; folds
    the sample into the streaming metrics (``steady``: ``tk`` is in the steady-state window).
    """
    p = W_P
    m, j, r, R, nl = W[p, i], W[p + 1, i], W[p + 2, i], W[p + 3, i], W[p + P_MODEL + 4, i]
    x, y, phi, v, w = W[W_S, i], W[W_S + 1, i], W[W_S + 2, i], W[W_S + 3, i], W[W_S + 4, i]
    o = W_OUT
    W[o + R_STATE, i] = x
    W[o + R_STATE + 1, i] = y
    W[o + R_STATE + 2, i] = phi
    W[o + R_STATE + 3, i] = v
    W[o + R_STATE + 4, i] = w
    s0, s1 = W[W_SLIP, i], W[W_SLIP + 1, i]
    dv0, dw0 = W[W_D, i], W[W_D + 3, i]
    W[o + R_SLIP, i] = s0
    W[o + R_SLIP + 1, i] = s1
    W[o + R_DV, i] = dv0
    W[o + R_DW, i] = dw0
    tr, tl = W[o + R_TAU, i], W[o + R_TAU + 1, i]
    ar, al = plant_torque(W, i)  # what acts on the wheels (the held torque, rigid plant)
    px, py = heading_point(x, y, phi, nl)
    ex, ey = px - W[W_REF, i], py - W[W_REF + 1, i]
    e2 = ex * ex + ey * ey
    d_old = W[W_DIV, i]
    bad = np.logical_and(np.logical_not(e2 < thr2), d_old < 0.0)
    W[W_DIV, i] = np.where(bad, 1.0 * k, d_old)
    valid = np.logical_and(d_old < 0.0, np.logical_not(bad))
    tx, ty, dx, dy = estimate_target(
        phi, v, w, (ar * s0, al * s1), (dv0, dw0), (W[o + R_UO, i], W[o + R_UO + 1, i]),
        (W[W_REF + 4, i], W[W_REF + 5, i]), w_out, (m, j, r, R), nl,
    )  # fmt: skip
    W[o + R_D, i] = dx
    W[o + R_D + 1, i] = dy
    W[o + R_TARGET, i] = tx
    W[o + R_TARGET + 1, i] = ty
    accumulate(W, i, Sample(
        k, tk, valid, bad, steady, e2, np.sqrt(e2), tr, tl, W[o + R_Z + 4, i] - tx,
        W[o + R_Z + 5, i] - ty, wrap_angle(phi - W[W_PHIR, i]),
    ))  # fmt: skip
    keep = np.where(valid, 1.0, np.nan)  # diverged now or before: nothing of it is recorded
    for q in range(N_RECORD):
        W[o + q, i] = W[o + q, i] * keep  # x * 1 is x exactly (a select per row costs more)
    for q in range(S_TAU):
        W[W_S + q, i] = W[W_S + q, i] * keep
    for q in range(N_PLANT_STATES):
        W[W_PLANT_S + q, i] = W[W_PLANT_S + q, i] * keep
    for q in range(N_OBS_Z):
        W[OBS_Z + q, i] = W[OBS_Z + q, i] * keep


@jitable
def advance(W, i, h):  # type: ignore[no-untyped-def]
    """One step of length ``h`` of the plant member (``plant_step``, bound per plant).

    With the held torque times the slip factors and ``d_v, d_w`` at the stage times
    ``t, t + h/2, t + h`` from ``W_D``.
    """
    plant_step(W, i, h)


# the members sample() calls: the paper's EESO unless compose() binds others
HAS_OBSERVER = True
observer_update = _DEFAULT.observer.update  # type: ignore[union-attr]
law_control = _DEFAULT.law.control
law_start = _DEFAULT.law.start
law_after = _DEFAULT.law.after
# the plant member supervise() and advance() call: the rigid plant unless plant_kernels() binds another
plant_step = RIGID.step
plant_torque = RIGID.torque
N_PLANT_STATES = 0
# the observer's slot supervise() blanks at divergence: the EESO's unless plant_kernels() binds another
N_OBS_Z = member_layout(_DEFAULT).n_obs_z


def _copy(name: str, glb: dict[str, Any], tag: str) -> Any:
    """A ``jitable`` copy of this module's function ``name`` over the globals ``glb``."""
    orig = globals()[name]
    fn = types.FunctionType(orig.__code__, glb, name, None, None)
    fn.__qualname__ = f"{name}[{tag}]"
    fn.__module__ = orig.__module__
    fn.__doc__ = orig.__doc__
    return jitable(fn)


def bind_rows(fn: Any, rows: dict[str, int], done: dict[Any, Any]) -> Any:
    """A copy of the kernel ``fn`` reading the slot rows ``rows`` (``OBS_Z`` ...) as its globals.

    The kernels it calls are copied alike where they (or what they call) read one of the
    names; a kernel that reads none is returned as it is. Memoised in ``done``.
    """
    if fn in done:
        return done[fn]
    done[fn] = fn  # (a kernel calling itself is not copied again)
    glb = fn.__globals__
    calls = {}
    for name in fn.__code__.co_names:
        obj = glb.get(name)
        if isinstance(obj, types.FunctionType) and is_kernel(obj):
            new = bind_rows(obj, rows, done)
            if new is not obj:
                calls[name] = new
    names = {n: rows[n] for n in fn.__code__.co_names if n in rows and n in glb}
    if not calls and not names:
        return fn
    copy = types.FunctionType(fn.__code__, {**glb, **calls, **names}, fn.__name__,
                              fn.__defaults__, fn.__closure__)  # fmt: skip
    copy.__qualname__ = fn.__qualname__
    copy.__module__ = fn.__module__
    copy.__doc__ = fn.__doc__
    done[fn] = jitable(copy)
    return copy


def plant_kernels(plant: LoopPlant, method: Method = _DEFAULT) -> tuple[Any, Any]:
    """Copies of :func:`supervise` and :func:`advance` running the plant member ``plant``.

    For the work array laid out for ``method`` (default the paper's EESO) on ``plant``
    (:func:`eeso.sim.layout.member_layout`): ``supervise`` blanks that method's observer slot
    at divergence (``OBS_Z``, ``N_OBS_Z``) and folds each sample into the metric members
    registered now; a plant with rows of its own reads them where that layout has them
    (``W_PLANT_S``, ``W_PLANT_P``, constants in copies of its kernels: :func:`bind_rows`).
    Where all of that is the module's own (:func:`shares_kernels`) they are returned as they are.
    """
    if shares_kernels(plant, method):
        return supervise, advance
    lay = member_layout(method, plant)
    glb = dict(supervise.__globals__)
    glb["plant_step"], glb["plant_torque"] = plant.step, plant.torque
    tag = f"{plant.name}@{lay.obs_z}+{lay.n_obs_z}"
    if plant.n_states or plant.n_params:
        rows, done = {"W_PLANT_S": lay.plant_s, "W_PLANT_P": lay.plant_p}, {}  # type: ignore[var-annotated]
        glb["plant_step"] = bind_rows(plant.step, rows, done)
        glb["plant_torque"] = bind_rows(plant.torque, rows, done)
        glb["W_PLANT_S"] = lay.plant_s
        tag = f"{tag}@{lay.plant_s}"
    glb["N_PLANT_STATES"] = plant.n_states
    glb["OBS_Z"], glb["N_OBS_Z"] = lay.obs_z, lay.n_obs_z
    glb["accumulate"] = streaming.composed()  # the metric members registered now
    return _copy("supervise", glb, tag), _copy("advance", glb, tag)


def shares_kernels(plant: LoopPlant, method: Method) -> bool:
    """Whether this module's :func:`supervise` and :func:`advance` serve ``method`` on ``plant``.

    The rigid plant, the built-in metrics and an observer slot where the EESO's is.
    """
    if plant is not RIGID or streaming.composed() is not streaming.accumulate:
        return False
    lay = member_layout(method)
    return (lay.obs_z, lay.n_obs_z) == (OBS_Z, N_OBS_Z)


_COMPOSED: dict[Any, Any] = {}


def compose(method: Method) -> Any:
    """A copy of :func:`sample` running ``method``'s members (its observer and law kernels).

    The members' kernels, and :func:`sample`, :func:`begin` and :func:`start`, read the
    rows of the members' slots laid out for this method
    (:func:`eeso.sim.layout.member_layout`) as compile-time constants (:func:`bind_rows`).
    The copy is an ordinary ``jitable`` function; the engines rebind it to their namespace
    and compile it (:mod:`eeso.sim.compiled` keeps one compiled copy per combination).

    Parameters
    ----------
    method : Method
        The method (:data:`eeso.controllers.CONTROLLERS`).

    Returns
    -------
    function
        ``sample(W, i, first)`` for that method.
    """
    lay = member_layout(method)
    obs = method.observer
    law = method.law
    key = (method.key, obs.update if obs else None, law.control, law.start, law.after, lay)
    if key in _COMPOSED:
        return _COMPOSED[key]
    rows = lay.names
    done: dict[Any, Any] = {}
    glb = dict(sample.__globals__)
    glb.update(rows)
    glb["HAS_OBSERVER"] = obs is not None
    update = obs.update if obs is not None else _DEFAULT.observer.update  # type: ignore[union-attr]
    glb["observer_update"] = bind_rows(update, rows, done)
    glb["law_control"] = bind_rows(law.control, rows, done)
    glb["law_start"] = bind_rows(law.start, rows, done)
    glb["law_after"] = bind_rows(law.after, rows, done)
    for name in ("start", "begin", "sample"):
        glb[name] = _copy(name, glb, method.key)
    _COMPOSED[key] = glb["sample"]
    return glb["sample"]


__all__ = [
    "advance",
    "begin",
    "bind_rows",
    "clock",
    "compose",
    "finished",
    "load",
    "load_stage",
    "measured_errors",
    "plant_kernels",
    "record",
    "sample",
    "shares_kernels",
    "start",
    "supervise",
]
