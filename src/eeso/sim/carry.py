"""The members a user registered, carried to the processes that run a task (Dask workers).

A worker process imports eeso and so knows the built-in members, but not those the user
registered in the parent process (a metric, an observer, a method or a plant defined in a
script, a notebook, a test or a plug-in module). :func:`capture` pickles those with
cloudpickle into a :class:`Carried`: the modules they are defined in travel by value, so
a worker need not be able to import them (what those modules import must be importable
there), and the built-in members they use travel as their names, resolved in the worker
to its own. :func:`carried_task` wraps a task so that it first registers them
(:func:`install`, once per payload and process); the engines then compose and compile
their kernels for them as they do in the parent (their caches are keyed on the registries).

In the process that captured them (thread workers) nothing is done: the members are
already there. A member that cannot be pickled is reported by the first task that needs
it, so thread workers never see the failure.
"""

from __future__ import annotations

import functools
import hashlib
import io
import pickle
import sys
import threading
import types
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, fields, is_dataclass
from typing import Any

from eeso._jit import KERNELS
from eeso.controllers import CONTROLLERS, Method
from eeso.metrics.family import METRICS, register_metric, unregister_metric
from eeso.observers.family import OBSERVERS
from eeso.plants import PLANTS

#: the built-in members of each family, by name (:func:`freeze_builtin`, at import)
BUILTIN: dict[str, dict[str, Any]] = {}
_TOKEN = uuid.uuid4().hex  # this process's: a payload captured here is not installed here
_INSTALLED: set[str] = set()  # the digests installed in this process
_LOCK = threading.Lock()


class CarryError(RuntimeError):
    """The registered members could not be sent to, or registered in, a worker."""


def freeze_builtin() -> None:
    """Record the members registered now as the built-in ones (``import eeso`` calls it)."""
    if not BUILTIN:
        BUILTIN.update(observer=dict(OBSERVERS), method=dict(CONTROLLERS), plant=dict(PLANTS),
                       metric=dict(METRICS))  # fmt: skip


@dataclass(frozen=True)
class Carried:
    """The user's members, pickled (``blob``), or why they could not be (``error``)."""

    blob: bytes
    digest: str
    origin: str
    names: tuple[str, ...]
    error: str = ""


def _registries() -> dict[str, dict[str, Any]]:
    return {"observer": OBSERVERS, "method": CONTROLLERS, "plant": PLANTS, "metric": METRICS}


def user_members() -> dict[str, list[Any]]:
    """The registered members that are not built in (or replace one), by family, in order."""
    freeze_builtin()
    return {fam: [m for n, m in reg.items() if BUILTIN[fam].get(n) is not m]
            for fam, reg in _registries().items()}  # fmt: skip


def _builtin_ids() -> dict[int, tuple[str, str]]:
    """``id(object) -> (family, name)`` for the built-in members (they travel as names)."""
    out: dict[int, tuple[str, str]] = {}
    for fam, reg in _registries().items():
        for name in sorted(n for n, m in BUILTIN[fam].items() if reg.get(n) is m):
            member = reg[name]
            out[id(member)] = (fam, name)
            part = {"method": ("law", "law"), "plant": ("member", "loop")}.get(fam)
            if part and getattr(member, part[0]) is not None:  # a method's law, a loop plant
                out.setdefault(id(getattr(member, part[0])), (part[1], name))
    return out


def _builtin(family: str, name: str) -> Any:
    """The worker's own built-in member ``name`` of ``family``."""
    try:
        if family in ("law", "loop"):
            owner = BUILTIN["method" if family == "law" else "plant"][name]
            return owner.law if family == "law" else owner.member
        return BUILTIN[family][name]
    except KeyError:
        raise CarryError(f"this worker's eeso has no built-in {family} {name!r}") from None


def _functions(obj: Any, skip: dict[int, Any], seen: set[int]) -> Iterator[types.FunctionType]:
    """The Python functions a member holds (through its dataclass fields and tuples)."""
    if id(obj) in seen or id(obj) in skip:
        return
    seen.add(id(obj))
    if isinstance(obj, types.FunctionType):
        yield obj
    elif isinstance(obj, list | tuple):
        for x in obj:
            yield from _functions(x, skip, seen)
    elif is_dataclass(obj) and not isinstance(obj, type):
        for f in fields(obj):
            yield from _functions(getattr(obj, f.name), skip, seen)


def _own(module: str | None) -> bool:
    return isinstance(module, str) and (module == "eeso" or module.startswith("eeso."))


def capture() -> Carried | None:
    """The user's registered members as a payload for :func:`install`; None if there are none."""
    members = user_members()
    if not any(members.values()):
        return None
    names = tuple(f"{fam} {m.name}" for fam, ms in members.items() for m in ms)
    skip = _builtin_ids()
    seen: set[int] = set()
    modules = {f.__module__ for f in _functions(list(members.values()), skip, seen)}
    modules = {m for m in modules if not _own(m)}
    payload = {
        "kernels": [k for k in KERNELS if not _own(k.__module__) and k.__module__ in modules],
        **members,
        # a registered method pickles as its name: it travels as its fields
        "method": [{f.name: getattr(m, f.name) for f in fields(Method)} for m in members["method"]],
    }
    try:
        blob = _dumps(payload, skip, modules)
    except Exception as err:  # noqa: BLE001 - reported by the task that needs them
        why = f"cannot pickle the registered {', '.join(names)}: {type(err).__name__}: {err}"
        return Carried(b"", "", _TOKEN, names, why)
    return Carried(blob, hashlib.sha256(blob).hexdigest(), _TOKEN, names)


def _dumps(payload: Any, skip: dict[int, tuple[str, str]], modules: set[str]) -> bytes:
    """``payload`` pickled, ``modules`` by value, the objects of ``skip`` as their names."""
    import cloudpickle

    class Pickler(cloudpickle.Pickler):  # type: ignore[misc]
        def persistent_id(self, obj: Any) -> tuple[str, str] | None:
            return skip.get(id(obj))

    added = [sys.modules[m] for m in sorted(modules) if m in sys.modules and m != "__main__"
             and m not in cloudpickle.list_registry_pickle_by_value()]  # fmt: skip
    for module in added:
        cloudpickle.register_pickle_by_value(module)
    try:
        buf = io.BytesIO()
        Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(payload)
        return buf.getvalue()
    finally:
        for module in added:
            cloudpickle.unregister_pickle_by_value(module)


class _Unpickler(pickle.Unpickler):
    def persistent_load(self, pid: Any) -> Any:
        return _builtin(*pid)


def install(carried: Carried | None) -> None:
    """Register the members of ``carried`` in this process (once; not where they came from).

    The worker's members not built in are replaced by the carried ones: its metrics are
    then the parent's, in the parent's order (the same columns).
    """
    if carried is None or carried.origin == _TOKEN:
        return
    with _LOCK:
        if carried.digest in _INSTALLED and not carried.error:
            return
        if carried.error:
            raise CarryError(carried.error)
        freeze_builtin()
        try:
            payload = _Unpickler(io.BytesIO(carried.blob)).load()
        except CarryError:
            raise
        except Exception as err:
            raise CarryError(
                f"cannot load the registered {', '.join(carried.names)} in this worker: "
                f"{type(err).__name__}: {err}"
            ) from None
        for fn in payload["kernels"]:
            if not any(fn is k for k in KERNELS):
                KERNELS.append(fn)
        for kind in payload["observer"]:
            OBSERVERS[kind.name] = kind
        for spec in payload["method"]:
            CONTROLLERS[spec["name"]] = Method(**spec)
        for plant in payload["plant"]:
            PLANTS[plant.name] = plant
        for name in [n for n in METRICS if n not in BUILTIN["metric"]]:
            unregister_metric(name)
        for metric in payload["metric"]:
            register_metric(metric)
        _INSTALLED.add(carried.digest)


def _run(carried: Carried | None, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    install(carried)
    return fn(*args, **kwargs)


def carried_task(fn: Callable[..., Any], carried: Carried | None) -> Callable[..., Any]:
    """``fn`` as a task that first registers ``carried``'s members (``fn`` itself if None)."""
    return fn if carried is None else functools.partial(_run, carried, fn)


__all__ = ["BUILTIN", "CarryError", "Carried", "capture", "carried_task", "freeze_builtin",
           "install", "user_members"]  # fmt: skip
