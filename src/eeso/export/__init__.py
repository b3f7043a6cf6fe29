"""Export the controller as dependency-free C99 code for a robot (docs/c_export.md).

:func:`generate_c` prints ``eeso_controller.h``/``.c`` from the same kernels the Python
engines run (with ``eeso_controller_misra.txt``, the MISRA C:2012 deviation list,
:mod:`eeso.export.misra`); :func:`install` puts them into a folder together, never over a user's file;
:class:`CController` compiles and loads them behind the interface of
:class:`eeso.Controller`; :func:`lockstep` checks the two against each other.

Examples
--------
>>> import eeso
>>> from eeso.export import generate_c
>>> code = generate_c(eeso.load_scenario(), "eeso", precision="single")
>>> sorted(code.files)
['eeso_controller.c', 'eeso_controller.h', 'eeso_controller_misra.txt']
>>> "typedef float eeso_real;" in code.header
True
"""

from __future__ import annotations

from eeso.export.build import (
    STRICT_FLAGS,
    CController,
    CompilerError,
    StepError,
    compile_code,
    find_compiler,
    undefined_symbols,
)
from eeso.export.codegen import PRECISIONS, CCode, check_range, generate_c
from eeso.export.install import install, is_generated
from eeso.export.templates import ERROR_CODES, MARKER, c_text
from eeso.export.verify import DOUBLE_TOLERANCE, LockstepReport, lockstep

__all__ = [
    "DOUBLE_TOLERANCE",
    "ERROR_CODES",
    "MARKER",
    "PRECISIONS",
    "STRICT_FLAGS",
    "CCode",
    "CController",
    "CompilerError",
    "LockstepReport",
    "StepError",
    "c_text",
    "check_range",
    "compile_code",
    "find_compiler",
    "generate_c",
    "install",
    "is_generated",
    "lockstep",
    "undefined_symbols",
]
