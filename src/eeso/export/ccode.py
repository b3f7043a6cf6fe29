"""What every generated controller is, whatever its precision: the files and their summary.

:class:`CCode` holds the generated ``eeso_controller.h`` and ``.c``; :func:`observer_eq`,
:func:`summary` and :func:`version` give the lines their header comment opens with. Shared by
the floating-point generator (:mod:`eeso.export.codegen`) and the fixed-point one
(:mod:`eeso.export.fixed_code`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from eeso.export import templates as T

if TYPE_CHECKING:
    from eeso.embedded import Controller
    from eeso.scenario import Scenario

NAME = "eeso_controller"


@dataclass(frozen=True)
class CCode:
    """Generated ``eeso_controller.h`` and ``eeso_controller.c`` (text) and what they hold.

    Parameters
    ----------
    header : str
        Text of ``eeso_controller.h``.
    source : str
        Text of ``eeso_controller.c``.
    controller : str
        ``"eeso"``, ``"eso"`` or ``"eso-ff"``.
    precision : str
        ``"double"``, ``"single"`` or ``"fixed"``.
    sample_period : float
        ``Ts`` [s] the code must be stepped at.
    libm : tuple of str
        The libm functions the code may call (none for ``"fixed"``).
    fixed : FixedFormat, optional
        For ``"fixed"``: the Q formats of the interface and the torque error bound.
    fields : tuple, optional
        ``struct eeso_controller``'s members, ``(name, length, C type, comment)``, sized for
        the method's observer and law (default those of the paper's EESO).
    """

    header: str
    source: str
    controller: str
    precision: str
    sample_period: float
    libm: tuple[str, ...]
    fixed: Any = None
    fields: tuple[tuple[str, int, str, str], ...] | None = None

    @property
    def files(self) -> dict[str, str]:
        """``{file name: text}``: the header, the source and the MISRA deviation list."""
        from eeso.export.misra import deviation_text

        return {
            f"{NAME}.h": self.header,
            f"{NAME}.c": self.source,
            f"{NAME}_misra.txt": deviation_text(T.MARKER),
        }

    def write(self, folder: str | Path) -> list[Path]:
        """Write the files into ``folder`` (created if needed); return their paths."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for fname, text in self.files.items():
            (out / fname).write_text(text)
            paths.append(out / fname)
        return paths


def observer_eq(scenario: Scenario, ctrl: Controller) -> str:
    """The observer the code runs, in words (its kind, output and discretisation)."""
    obs = ctrl.law.observer
    if obs is None:
        return f"no observer ({ctrl.name})"
    output = "y = p - r" if ctrl.law.output_weight else "y = p"
    kind = f"{obs.name} observer on {output}"
    method = scenario.observer.discretisation
    how = "forward Euler" if method == "euler" else "exact zero-order hold"
    return f"{kind}, {how} at Ts = {ctrl.sample_period!r} s"


def summary(scenario: Scenario, ctrl: Controller, precision: str) -> str:
    """One sentence: the method, precision, sample period, gains and torque limit."""
    lim = ctrl.torque_limit
    return (
        f"Controller {ctrl.name!r}, {precision} precision, Ts = {ctrl.sample_period!r} s, "
        f"k_p = {ctrl.kp!r}, k_d = {ctrl.kd!r}, torque limit "
        f"{'none' if math.isinf(lim) else repr(lim)}."
    )


def version() -> str:
    """The eeso version that generated the code."""
    from eeso._version import __version__

    return str(__version__)


__all__ = ["NAME", "CCode", "observer_eq", "summary", "version"]
