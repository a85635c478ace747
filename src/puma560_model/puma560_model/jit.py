"""numba's on-disk cache kept in step with every source a compiled function calls.

numba's ``cache=True`` keys a compiled function on its own source file only.  A cached
function that calls a compiled function of another module keeps the callee's machine code
as it was when the cache was written: edit the callee (``ftc_observers.pipeline`` under
``ftc_analysis.closed_loop.run_loop``, say) and the caller's cached code still runs the old
one, silently.  Each module with cached compiled functions therefore ends with::

    refresh(globals())

which drops (``flush``) the cache of every cached function defined in the module whose
index file is older than the module's source or the source of any module it calls into,
found through the compiled functions and modules in its namespace, transitively.  numba
then compiles it again at its first call and writes a new cache.  ``test/model/test_jit.py``
shows the stale behaviour without it and the fix with it.
"""

from __future__ import annotations

import os
import sys
import types


def _mtime(path) -> float:
    try:
        return os.path.getmtime(path)
    except (OSError, TypeError):
        return 0.0


def _compiled(x) -> bool:
    return hasattr(x, "py_func") and hasattr(x, "_cache")


def _called_modules(module, seen: set) -> None:
    """``module`` and the modules of the compiled functions it can call, transitively."""
    if module is None or module in seen:
        return
    seen.add(module)
    for x in list(vars(module).values()):
        if _compiled(x):
            _called_modules(sys.modules.get(x.py_func.__module__), seen)
        elif isinstance(x, types.ModuleType) and any(map(_compiled, vars(x).values())):
            _called_modules(x, seen)


def refresh(namespace: dict) -> list[str]:
    """Drop the stale on-disk caches of the cached compiled functions defined in a module
    (``namespace`` = its ``globals()``); return the names of those dropped."""
    name = namespace.get("__name__", "")
    modules: set = set()
    _called_modules(sys.modules.get(name), modules)
    newest = max((_mtime(getattr(m, "__file__", None)) for m in modules), default=0.0)
    dropped = []
    for key, obj in list(namespace.items()):
        if not _compiled(obj) or obj.py_func.__module__ != name:
            continue
        cache = obj._cache
        index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
        if index is not None and os.path.exists(index) and _mtime(index) < newest:
            cache.flush()
            dropped.append(key)
    return dropped


def entry(dispatcher, *args):
    """The compiled entry of ``dispatcher`` (an ``njit`` function) for the numba types of
    ``args``, compiled or loaded from numba's cache now: a callable that runs the machine
    code on arguments of those types without the dispatcher's typing of every argument at
    each call (from Python, numba types each argument anew: about 0.1 µs per array, some
    8 µs for an ``arm_model.dynamics`` model, a namedtuple of 15 arrays).

    The entry does not check its arguments: a per-tick caller passes at every call
    arguments of the types of ``args`` (its own work arrays, the same model; floats where
    ``args`` has floats, bools where bools).  With ``NUMBA_DISABLE_JIT=1`` it is the Python
    function itself."""
    if not hasattr(dispatcher, "compile"):
        return dispatcher
    from numba import typeof
    from numba.core.typing.typeof import Purpose

    return dispatcher.compile(tuple(typeof(a, Purpose.argument) for a in args))
