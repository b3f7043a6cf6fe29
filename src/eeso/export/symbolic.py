"""The loop's ``jitable`` kernels evaluated on sympy symbols: the control law as expressions.

The C export does not restate the control law. It calls the very functions the NumPy and
compiled engines call (the method's law, ``actuate``,
``observer_input`` and :func:`eeso.model.heading_point`), each copied with a globals
dict whose ``np`` maps ``sin``, ``cos``, ``abs``, ``minimum``, ``maximum`` and ``sqrt``
to sympy (the compiled engine rebinds ``np`` the same way). The kernels also compare
values (``s < 1.0``) and multiply the boolean by a float; :class:`Sym` wraps a sympy
expression so that such a comparison becomes ``Piecewise((1, cond), (0, True))``.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

import sympy as sp


def _expr(value: Any) -> sp.Expr:
    return value.e if isinstance(value, Sym) else sp.sympify(value)


class Sym:
    """A sympy expression with the arithmetic and comparisons of a float.

    Parameters
    ----------
    e : sympy.Expr or number
        The wrapped expression.

    Examples
    --------
    >>> x = Sym(sp.Symbol("x"))
    >>> (1.0 * (x < 1.0)).e
    1.0*Piecewise((1, x < 1.0), (0, True))
    >>> (2 * x + 1).e
    2*x + 1
    """

    __slots__ = ("e",)

    def __init__(self, e: Any) -> None:
        self.e = _expr(e)

    def __add__(self, o: Any) -> Sym:
        return Sym(self.e + _expr(o))

    def __radd__(self, o: Any) -> Sym:
        return Sym(_expr(o) + self.e)

    def __sub__(self, o: Any) -> Sym:
        return Sym(self.e - _expr(o))

    def __rsub__(self, o: Any) -> Sym:
        return Sym(_expr(o) - self.e)

    def __mul__(self, o: Any) -> Sym:
        return Sym(self.e * _expr(o))

    def __rmul__(self, o: Any) -> Sym:
        return Sym(_expr(o) * self.e)

    def __truediv__(self, o: Any) -> Sym:
        return Sym(self.e / _expr(o))

    def __rtruediv__(self, o: Any) -> Sym:
        return Sym(_expr(o) / self.e)

    def __neg__(self) -> Sym:
        return Sym(-self.e)

    def __pos__(self) -> Sym:
        return self

    def __pow__(self, o: Any) -> Sym:
        return Sym(self.e ** _expr(o))

    def _cmp(self, rel: Any) -> Sym:
        return Sym(sp.Piecewise((1, rel), (0, True)))

    def __lt__(self, o: Any) -> Sym:
        return self._cmp(self.e < _expr(o))

    def __le__(self, o: Any) -> Sym:
        return self._cmp(self.e <= _expr(o))

    def __gt__(self, o: Any) -> Sym:
        return self._cmp(self.e > _expr(o))

    def __ge__(self, o: Any) -> Sym:
        return self._cmp(self.e >= _expr(o))

    def __repr__(self) -> str:
        return f"Sym({self.e!r})"


def _lift(fn: Callable[..., Any]) -> Callable[..., Sym]:
    return lambda *args: Sym(fn(*(_expr(a) for a in args)))


#: The ``np`` the kernels see: only the functions the law uses, each building sympy.
SYMPY_NP = types.SimpleNamespace(
    sin=_lift(sp.sin),
    cos=_lift(sp.cos),
    sqrt=_lift(sp.sqrt),
    abs=_lift(sp.Abs),
    minimum=_lift(sp.Min),
    maximum=_lift(sp.Max),
    pi=Sym(sp.pi),
)


def symbolic(fn: Callable[..., Any], constants: dict[str, Any] | None = None) -> Callable[..., Any]:
    """A copy of the eeso kernel ``fn`` that computes on :class:`Sym` values.

    The copy's ``np`` is :data:`SYMPY_NP`; every eeso function it calls is copied the same
    way; ``constants`` replaces module-level names (such as ``TINY``) in the copies.

    Parameters
    ----------
    fn : function
        A ``jitable`` kernel of eeso.
    constants : dict, optional
        Module globals to replace, e.g. ``{"TINY": Sym(sp.Symbol("TINY"))}``.

    Examples
    --------
    >>> from eeso.model import heading_point
    >>> x, y, phi, l = (Sym(sp.Symbol(n)) for n in ("x", "y", "phi", "l"))
    >>> [p.e for p in symbolic(heading_point)(x, y, phi, l)]
    [l*cos(phi) + x, l*sin(phi) + y]
    """
    return _copy(fn, dict(constants or {}), {})


def _copy(fn: Any, constants: dict[str, Any], done: dict[Any, Any]) -> Any:
    if fn in done:
        return done[fn]
    glb = dict(fn.__globals__)
    glb["np"] = SYMPY_NP
    glb.update({k: v for k, v in constants.items() if k in glb})
    new = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    done[fn] = new
    for name in fn.__code__.co_names:
        obj = glb.get(name)
        if isinstance(obj, types.FunctionType) and obj.__module__.startswith("eeso."):
            glb[name] = _copy(obj, constants, done)
    return new


__all__ = ["SYMPY_NP", "Sym", "symbolic"]
