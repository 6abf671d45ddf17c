"""Reading FE results (the only subpackage that imports meshio)."""

from .reader import SUPPORTED_EXTENSIONS, read_fe, time_steps

__all__ = ["read_fe", "time_steps", "SUPPORTED_EXTENSIONS"]
