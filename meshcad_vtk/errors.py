"""One exception hierarchy for meshcad.

Bad input subclasses :class:`ValueError`; a numerical or kernel failure subclasses
:class:`RuntimeError`. The command line turns each into one line and an exit code.
"""

from __future__ import annotations


class MeshcadError(Exception):
    """Base class of every error meshcad raises on purpose."""


class InputError(MeshcadError, ValueError):
    """An argument or option has a bad value. The message names it and says what to do."""


class MeshReadError(InputError):
    """An FE file cannot be read: missing, unreadable, truncated, empty or malformed."""


class FieldError(InputError):
    """A named (or detected) point field is missing, ambiguous or of the wrong shape."""


class MeshTopologyError(InputError):
    """The mesh has no usable 2-D/3-D cells, or its connectivity is inconsistent."""


class FitError(MeshcadError, RuntimeError):
    """A surface or curve fit failed numerically."""


class ParametrizationError(FitError):
    """No base parametrization maps the face without flipped triangles."""


class KernelError(MeshcadError, RuntimeError):
    """The geometry kernel (OpenCASCADE) reported a failure status."""


class MeshcadWarning(UserWarning):
    """Something was assumed on the user's behalf (for example: no displacement field)."""
