"""``smc``: sliding mode control with the EESO's disturbance compensation.

On the linear EESO (``y = p - r``: ``z2 ~ e'``, ``z3 ~ D - r''``), per axis::

    s = z2 + lambda e
    U = -lambda z2 - z3 - eta s - k sat(s / phi),     tau = Pi(phi)^-1 U

``sat`` clips to ``[-1, 1]``: a boundary layer of width ``phi`` instead of a discontinuous
switch (no chattering at the sample rate). On the surface ``s = 0`` the error decays at rate
``lambda``; ``eta`` is the linear reaching rate and ``k`` the switching gain that covers the
observer's residual disturbance error. ``k = 0`` with ``lambda = eta`` is the EESO law with
``k_p = lambda eta``, ``k_d = lambda + eta``. Source: ESO-based sliding mode, e.g.
D. Ginoya, P. D. Shendge, S. B. Phadke, IEEE Trans. Industrial Electronics 61(4), 2014.
"""

from __future__ import annotations

import numpy as np

from eeso._jit import jitable
from eeso.controllers.family import Law, Method, law_param, param_rows, register_method
from eeso.controllers.tracking import nominal
from eeso.model import apply_pi_inverse
from eeso.observers.family import LINEAR, Param

PARAMS = (
    Param("controller.smc.lambda", 10.0, "1/s", 0.0, 1e4, doc="sliding surface slope lambda"),
    Param("controller.smc.eta", 10.0, "1/s", 0.0, 1e4, False, doc="linear reaching rate eta"),
    Param("controller.smc.k", 1.0, "m/s^2", 0.0, 1e4, False, doc="switching gain k"),
    Param("controller.smc.phi", 0.05, "m/s", 0.0, 1e3, doc="boundary layer width phi"),
)


@jitable
def smc_axis(e, z2, z3, lam, eta, k, phi):  # type: ignore[no-untyped-def]
    """``U`` of one axis (see the module docstring)."""
    s = z2 + lam * e
    return -lam * z2 - z3 - eta * s - k * np.minimum(np.maximum(s / phi, -1.0), 1.0)


@jitable
def smc_control(W, i, ex, ey, mphi, z0, z1, z2, z3, z4, z5):  # type: ignore[no-untyped-def]
    """The sliding-mode law on the EESO's estimates."""
    lam, eta = law_param(W, 0, i), law_param(W, 1, i)
    k, phi = law_param(W, 2, i), law_param(W, 3, i)
    ux = smc_axis(ex, z2, z4, lam, eta, k, phi)
    uy = smc_axis(ey, z3, z5, lam, eta, k, phi)
    nm, nj, nr, nR, nl = nominal(W, i)
    tr, tl = apply_pi_inverse(mphi, ux, uy, nm, nj, nr, nR, nl)
    return ux, uy, tr, tl


def smc_rows(settings):  # type: ignore[no-untyped-def]
    """Rows: ``lambda, eta, k, phi``."""
    return param_rows(settings, PARAMS)


SMC = register_method(
    Method(
        "smc", LINEAR, 1.0, Law("smc", smc_control, rows=smc_rows, params=PARAMS),
        summary="sliding mode with a boundary layer on the EESO's estimates",
        source="ESO-based sliding mode (Ginoya, Shendge, Phadke, IEEE TIE 61(4), 2014)",
        linear=False,
    )
)  # fmt: skip

__all__ = ["PARAMS", "SMC", "smc_axis", "smc_control"]
