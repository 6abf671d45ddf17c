"""Reading FE results (the only subpackage that imports meshio)."""

from .reader import SUPPORTED_EXTENSIONS, read_fe

__all__ = ["read_fe", "SUPPORTED_EXTENSIONS"]
