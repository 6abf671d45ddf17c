"""Reading FE results (the only subpackage that imports meshio)."""

from ._fields import NO_DISPLACEMENT, apply_displacement, check_scale, pick_displacement
from .reader import SUPPORTED_EXTENSIONS, point_fields, read_fe, time_steps

__all__ = ["read_fe", "time_steps", "point_fields", "SUPPORTED_EXTENSIONS", "NO_DISPLACEMENT",
           "pick_displacement", "apply_displacement", "check_scale"]
