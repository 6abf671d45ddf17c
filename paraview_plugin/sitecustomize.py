"""meshcad's shim for ParaView 5.11 on Python >= 3.11 (installed as ``sitecustomize`` by
``meshcad paraview-setup``, first on ParaView's ``PYTHONPATH``).

``paraview.detail.pythonalgorithm`` (every Python plugin goes through it) does ``from
inspect import getargspec``, which Python 3.11 removed. This restores it from
``getfullargspec``, then runs the ``sitecustomize`` this one shadows (Debian's, for
example), so that nothing else changes.
"""

import inspect as _inspect

if not hasattr(_inspect, "getargspec"):
    from collections import namedtuple as _namedtuple

    _ArgSpec = _namedtuple("ArgSpec", "args varargs keywords defaults")

    def _getargspec(func):
        spec = _inspect.getfullargspec(func)
        return _ArgSpec(spec.args, spec.varargs, spec.varkw, spec.defaults)

    _getargspec.__doc__ = "inspect.getargspec, restored from getfullargspec (meshcad shim)."
    _inspect.getargspec = _getargspec


def _chain():
    """Run the next sitecustomize.py on sys.path, the one this file shadows."""
    import os
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    for entry in sys.path:
        folder = os.path.abspath(entry or os.getcwd())
        if folder == here:
            continue
        path = os.path.join(folder, "sitecustomize.py")
        if os.path.isfile(path):
            with open(path, encoding="utf-8") as f:
                code = compile(f.read(), path, "exec")
            exec(code, {"__name__": "sitecustomize", "__file__": path})
            return


try:
    _chain()
except Exception as _exc:  # a broken site hook must not stop ParaView from starting
    import warnings as _warnings

    _warnings.warn(f"meshcad sitecustomize: the shadowed sitecustomize failed: {_exc}")
