"""Compile the generated C with the system compiler and drive it from Python (ctypes).

:class:`CController` has the interface of :class:`eeso.Controller` (``reset(t0, pose,
ref)``, ``step(t, pose, ref) -> (tau_r, tau_l)``), so a loop written for one runs the
other: the lockstep check (:mod:`eeso.export.verify`) and ``eeso run --controller-impl c``
use it to run the exact code a user flashes.
"""

from __future__ import annotations

import ctypes
import math
import numbers
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from eeso._types import FloatArray
from eeso.export.codegen import NAME, CCode, generate_c
from eeso.export.templates import ERROR_CODES, STRUCT_FIELDS
from eeso.references import Reference
from eeso.scenario import Scenario

#: The flags the generated code is promised to compile cleanly with.
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
_READY = 0x45E5
_MEANING = {value: f"{name}: {meaning}" for name, value, meaning in ERROR_CODES}
ERR_NUMERIC = next(v for n, v, _ in ERROR_CODES if n == "EESO_ERR_NUMERIC")
_CTYPES: dict[str, Any] = {
    "eeso_time": ctypes.c_double,
    "long long": ctypes.c_longlong,
    "int": ctypes.c_int,
}


class CompilerError(RuntimeError):
    """No usable C compiler, the generated code did not compile, or it cannot be loaded.

    ``str(err)`` is one line; ``details`` holds the compiler's output.
    """

    def __init__(self, message: str, details: str = "") -> None:
        super().__init__(" ".join(message.split()))
        self.details = details


class StepError(ValueError):
    """``eeso_controller_step`` returned a negative code.

    Parameters
    ----------
    code : int
        The return code (see :data:`eeso.export.templates.ERROR_CODES`).
    """

    def __init__(self, code: int) -> None:
        super().__init__(f"eeso_controller_step returned {code} ({_MEANING.get(code, '?')})")
        self.code = code


def find_compiler() -> list[str]:
    """The C compiler command: ``$CC`` if set, else ``cc``; :class:`CompilerError` if absent."""
    text = os.environ.get("CC", "cc")
    try:
        cmd = shlex.split(text) or ["cc"]
    except ValueError as err:  # an unbalanced quote
        raise CompilerError(f"CC: {text!r} is not a command line ({err})") from None
    if shutil.which(cmd[0]) is None:
        raise CompilerError(f"no C compiler: {cmd[0]!r} not found (set CC to one)")
    return cmd


def compile_code(code: CCode, folder: str | Path, *, shared: bool = True) -> Path:
    """Write ``code`` into ``folder`` and compile it with :data:`STRICT_FLAGS` and ``-O2``.

    Parameters
    ----------
    code : CCode
        Generated controller.
    folder : path
        Where the sources and the result go.
    shared : bool
        True: a shared library (``-fPIC -shared``, linked with libm); False: an object file.

    Returns
    -------
    Path
        The library or object file.
    """
    folder = Path(folder)
    code.write(folder)
    src = folder / f"{NAME}.c"
    out = folder / (f"lib{NAME}.so" if shared else f"{NAME}.o")
    # -ffp-contract=off: no fused multiply-add, so the C rounds like the Python reference
    flags = [*STRICT_FLAGS, "-O2", "-ffp-contract=off"]
    link = ["-fPIC", "-shared", str(src), "-lm"] if shared else ["-c", str(src)]
    cc = find_compiler()
    cmd = [*cc, *flags, *link, "-o", str(out)]
    out.unlink(missing_ok=True)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except OSError as err:
        raise CompilerError(f"{cc[0]} could not be run: {err.strerror or err}") from None
    details = (proc.stderr or proc.stdout or "").strip()
    if proc.returncode != 0:
        first = next((ln for ln in details.splitlines() if "error" in ln), "")
        first = first or (details.splitlines() or [""])[0]
        raise CompilerError(
            f"{cc[0]} exited with status {proc.returncode}" + (f": {first}" if first else ""),
            details,
        )
    if not out.is_file():
        raise CompilerError(f"{cc[0]} exited with status 0 but made no {out.name}", details)
    return out


def undefined_symbols(obj: str | Path) -> set[str]:
    """Names ``nm -u`` lists for the object file ``obj`` (what it needs from outside)."""
    nm = shutil.which("nm")
    if nm is None:
        raise CompilerError("nm not found (binutils)")
    out = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}


class CController:
    """The generated C controller, compiled and loaded, with :class:`eeso.Controller`'s calls.

    Parameters
    ----------
    code : CCode
        What :func:`eeso.export.generate_c` produced.
    reference : Reference, optional
        Evaluated at ``t`` when :meth:`step` gets no reference (the scenario's).
    folder : path, optional
        Where to compile; default a temporary folder removed with this object.

    Examples
    --------
    >>> import eeso
    >>> from eeso.export import CController
    >>> ctrl = CController.from_scenario(eeso.load_scenario())  # doctest: +SKIP
    >>> ctrl.reset(0.0, (3.0, 1.0, 0.0))  # doctest: +SKIP
    >>> [round(v, 3) for v in ctrl.step(0.0, (3.0, 1.0, 0.0))]  # doctest: +SKIP
    [20.6, 30.9]
    """

    def __init__(
        self, code: CCode, reference: Reference | None = None, folder: str | Path | None = None
    ) -> None:
        self.code = code
        self.reference = reference
        self._tmp = None if folder is not None else tempfile.TemporaryDirectory(prefix="eeso-c-")
        where = Path(folder) if folder is not None else Path(self._tmp.name)  # type: ignore[union-attr]
        self.library = compile_code(code, where)
        real: Any = {"single": ctypes.c_float, "fixed": ctypes.c_int32}.get(
            code.precision, ctypes.c_double
        )
        self._real = real
        self._fixed = code.fixed  # Q formats of the interface (precision "fixed")
        time: Any = ctypes.c_longlong if code.fixed is not None else ctypes.c_double
        kinds = {**_CTYPES, "eeso_time": time}

        class _State(ctypes.Structure):
            _fields_ = [
                (name, (real if ctype == "eeso_real" else kinds[ctype]) * n if n else
                 (real if ctype == "eeso_real" else kinds[ctype]))
                for name, n, ctype, _ in (code.fields or STRUCT_FIELDS)
            ]  # fmt: skip

        try:
            self._lib = ctypes.CDLL(str(self.library))
            init, step = self._lib.eeso_controller_init, self._lib.eeso_controller_step
        except (OSError, AttributeError) as err:
            raise CompilerError(
                f"the compiler's {self.library.name} cannot be loaded as the controller: {err}"
            ) from None
        self._state = _State()
        p = ctypes.POINTER(real)
        init.argtypes = [ctypes.POINTER(_State), time, p, p]
        init.restype = ctypes.c_int
        step.argtypes = [ctypes.POINTER(_State), time, p, p, p]
        step.restype = ctypes.c_int
        self._pose = (real * 3)()
        self._ref = (real * 6)()
        self._tau = (real * 2)()
        self.last_code: int | None = None

    @classmethod
    def from_scenario(
        cls, sc: Scenario, controller: str | None = None, *, precision: str = "double"
    ) -> CController:
        """Generate, compile and load the controller of ``sc`` (like ``Controller.from_scenario``)."""
        return cls(generate_c(sc, controller, precision=precision), sc.reference.build())

    @property
    def name(self) -> str:
        """``"eeso"``, ``"eso"`` or ``"eso-ff"``."""
        return self.code.controller

    @property
    def sample_period(self) -> float:
        """``Ts`` [s] the code was generated for."""
        return self.code.sample_period

    @property
    def z(self) -> FloatArray:
        """Observer state ``(z1x, z1y, z2x, z2y, z3x, z3y)`` for the next step (a copy)."""
        z = np.array(self._state.z[:], dtype=float)
        return z if self._fixed is None else z * 2.0 ** -np.array(self._fixed.z, dtype=float)

    @property
    def missed(self) -> int:
        """Samples caught up by late steps since the last :meth:`reset` (the overrun policy)."""
        return int(self._state.missed)

    @property
    def tau(self) -> tuple[float, float]:
        """The torque returned by the last successful step (zero before the first)."""
        s = 1.0 if self._fixed is None else 2.0**-self._fixed.tau
        return float(self._state.tau_prev[0]) * s, float(self._state.tau_prev[1]) * s

    def _load(
        self, t: float, measurement: Sequence[float], reference: Sequence[float] | None
    ) -> None:
        pose = np.asarray(measurement, dtype=float).reshape(-1)
        if pose.size != 3:
            raise ValueError(f"measurement must be 3 numbers (x, y, phi); got {measurement!r}")
        if reference is None:
            if self.reference is None:
                raise ValueError(
                    "reference: none given and the controller has no scenario reference"
                )
            ref = np.array(
                [
                    float(np.asarray(v).reshape(-1)[0])
                    for v in self.reference.evaluate(np.array([t]))
                ]
            )
        else:
            ref = np.asarray(reference, dtype=float).reshape(-1)
        if ref.size != 6:
            raise ValueError(
                f"reference must be 6 numbers (r_x, r_y, r_x', r_y', r_x'', r_y''); got {reference!r}"
            )
        self._pose[:] = self._ints(pose, "pose")
        self._ref[:] = self._ints(ref, "ref")

    def _ints(self, values: Any, what: str) -> list[Any]:
        """``values`` as the C interface takes them: as they are, or in the fixed Q formats."""
        if self._fixed is None:
            return [float(v) for v in values]
        f = getattr(self._fixed, what) if what != "tau" else (self._fixed.tau,) * 2
        if what == "omega":
            f = (self._fixed.omega,) * 2
        out = np.rint(np.asarray(values, dtype=float) * 2.0 ** np.array(f, dtype=float))
        return np.clip(out, -(2**31), 2**31 - 1).astype(np.int64).tolist()

    def _tc(self, t: float) -> Any:
        """Time as the C interface takes it: seconds, or integer nanoseconds (fixed)."""
        return t if self._fixed is None else int(round(t * 1e9))

    def _out(self) -> tuple[float, float]:
        s = 1.0 if self._fixed is None else 2.0**-self._fixed.tau
        return float(self._tau[0]) * s, float(self._tau[1]) * s

    def reset(
        self, t0: float, measurement: Sequence[float], reference: Sequence[float] | None = None
    ) -> None:
        """``eeso_controller_init``: start at ``t0`` from ``measurement`` (pose ``x, y, phi``).

        Raises ``ValueError`` when the C code refused the input (not finite).
        """
        t0 = _time(t0, "t0")
        self._load(t0, measurement, reference)
        rc = self._lib.eeso_controller_init(
            ctypes.byref(self._state), self._tc(t0), self._pose, self._ref
        )
        self.last_code = int(rc)
        if rc != 0 or self._state.ready != _READY:
            raise ValueError(
                f"eeso_controller_init refused t0={t0!r}, measurement={measurement!r}, "
                f"reference={reference!r}: every value must be finite"
            )

    @property
    def law(self) -> Any:
        """The method (:data:`eeso.controllers.CONTROLLERS`) the code was generated for."""
        from eeso.controllers import get_controller

        return get_controller(self.code.controller)

    def step(
        self,
        t: float,
        measurement: Sequence[float],
        reference: Sequence[float] | None = None,
        *,
        wheel_speeds: Sequence[float] | None = None,
    ) -> tuple[float, float]:
        """``eeso_controller_step`` at ``t``: the torques ``(tau_r, tau_l)`` to hold.

        Raises :class:`StepError` (a ``ValueError``) for a negative code, except
        ``EESO_ERR_NUMERIC`` (the law overflowed), which returns ``(nan, nan)`` so that
        a closed loop reports divergence instead of crashing; ``last_code`` keeps the code
        (``EESO_LATE``, 1, for a step that came whole samples late: the torques are valid).
        """
        t = _time(t, "t")
        self._load(t, measurement, reference)
        if wheel_speeds is not None:
            omega = (self._real * 2)(*self._ints(wheel_speeds, "omega"))
            self._lib.eeso_controller_set_wheel_speeds(ctypes.byref(self._state), omega)
        rc = int(
            self._lib.eeso_controller_step(
                ctypes.byref(self._state), self._tc(t), self._pose, self._ref, self._tau
            )
        )
        self.last_code = rc
        if rc == ERR_NUMERIC:
            return math.nan, math.nan
        if rc < 0:
            raise StepError(rc)
        return self._out()

    def raw_step(
        self, t: float, pose: Sequence[float], ref: Sequence[float]
    ) -> tuple[int, tuple[float, float]]:
        """Call ``eeso_controller_step`` and return ``(code, (tau_r, tau_l))`` unchecked."""
        self._pose[:] = self._ints(pose, "pose")
        self._ref[:] = self._ints(ref, "ref")
        rc = int(
            self._lib.eeso_controller_step(
                ctypes.byref(self._state), self._tc(float(t)), self._pose, self._ref, self._tau
            )
        )
        return rc, self._out()

    def __repr__(self) -> str:
        return f"CController({self.name!r}, precision={self.code.precision!r}, sample_period={self.sample_period})"


def _time(t: object, what: str) -> float:
    """``t`` as a float, if it is a real number (not a string, not a bool)."""
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real):
        raise ValueError(f"{what} must be a real number [s]; got {type(t).__name__} {t!r}")
    return float(t)


__all__ = [
    "STRICT_FLAGS",
    "CController",
    "CompilerError",
    "StepError",
    "compile_code",
    "find_compiler",
    "undefined_symbols",
]
