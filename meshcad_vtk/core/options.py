"""Every option of the job, stated once: its default, range, unit and help text.

:class:`FitOptions` holds them, validated once, at construction. Every front end builds
its own surface from :data:`OPTIONS` and never retypes a default: the command line's
argparse (flags, choices, help), :func:`meshcad_vtk.reconstruct`, the VTK filters' setters
and ranges, and the ParaView panel's domains and tooltips.

One name per option everywhere: the keyword (``control_points``), the flag
(``--control-points``) and the VTK/ParaView property (``ControlPoints``).
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import asdict, dataclass, field, fields, replace

from ..errors import InputError

#: Point insertion methods (method.md, Walton point insertion).
INSERTION = ("walton", "loop", "none")
#: Node normals for Walton insertion.
NORMALS = ("jet", "angle")
#: Thin-plate weight relative to the data term (scale-free: both are quadratic in length).
SMOOTHING = 1e-4


@dataclass(frozen=True)
class Option:
    """One option's description (read by every front end).

    Attributes
    ----------
    name : str
        The keyword, e.g. ``"control_points"``.
    default : object
        Its value when not given; ``None`` means "automatic" (see ``auto``).
    help : str
        One sentence for a user: what it does, and the default.
    kind : str
        ``"choice"``, ``"int"``, ``"float"``, ``"bool"``, ``"level"`` or ``"name"``.
    choices : tuple of str
    lo, hi : float or None
        Range; ``lo_open``/``hi_open`` exclude the bound itself.
    unit : str
        ``"length"`` (the model's unit), ``"degrees"``, or "".
    auto : str
        What ``None`` does, for options that may be left automatic.
    stage : str
        Where in the job it acts: ``"faces"``, ``"points"``, ``"surface"``, ``"output"``
        (the panel's groups, in workflow order).
    advanced : bool
        Shown behind ParaView's gear.
    """

    name: str
    default: object
    help: str
    kind: str
    choices: tuple = ()
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    auto: str = ""
    stage: str = "surface"
    advanced: bool = False

    @property
    def flag(self):
        """The command-line flag, ``--control-points``."""
        return "--" + self.name.replace("_", "-")

    @property
    def vtk_name(self):
        """The VTK filter / ParaView property name, ``ControlPoints``."""
        return "".join(w.capitalize() for w in self.name.split("_"))

    @property
    def vtk_auto(self):
        """The value a VTK setter takes for "automatic" (VTK properties have no None):
        0 for numbers, "" for names."""
        if self.default is not None and self.kind != "level":
            return None
        return "" if self.kind == "name" else 0

    def _range_text(self):
        """The allowed values in words: "one of a, b", "an integer from 1 to 5", ..."""
        if self.choices:
            return f"one of {', '.join(self.choices)}"
        what = "an integer" if self.kind == "int" else (
            "a length" if self.unit == "length" else "a number")
        if self.lo == 0 and self.lo_open and self.hi is None:
            return "a positive length" if self.unit == "length" else "a positive number"
        if self.kind == "int" and self.lo == 1 and self.hi is None:
            return "a positive integer"
        if self.lo is not None and self.hi is not None:
            if self.lo_open and self.hi_open:
                return f"{what} strictly between {self.lo:g} and {self.hi:g}"
            return f"{what} from {self.lo:g} to {self.hi:g}"
        if self.lo is not None:
            return f"{what} {'>' if self.lo_open else '>='} {self.lo:g}"
        return what

    def check(self, value):
        """``value`` checked against this option alone and normalised (int, float, ...).

        Raises
        ------
        InputError
            Naming the option, the value and the allowed range.
        """
        if value is None:
            if self.default is None:
                return None
            raise InputError(f"{self.name}=None: give a value ({self._range_text()}).")
        kind = self.kind
        if kind == "choice":
            if value not in self.choices:
                raise InputError(f"{self.name}={value!r} is unknown; choose one of "
                                 f"{', '.join(self.choices)}.")
            return value
        if kind == "bool":
            if not isinstance(value, bool) and not (
                    isinstance(value, numbers.Integral) and int(value) in (0, 1)):
                raise InputError(f"{self.name}={value!r}: give True or False.")
            return bool(value)
        if kind == "name":
            if not isinstance(value, str):
                raise InputError(f"{self.name}={value!r}: give the name of a cell array (str).")
            return value
        if kind == "level":
            if value == "centroid":
                return value
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not (
                    self.lo <= int(value) <= self.hi):
                raise InputError(f"{self.name}={value!r}: give 'centroid' or an integer from "
                                 f"{self.lo:g} to {self.hi:g}.")
            return int(value)
        if kind == "int":
            # An integer, not a float that happens to be whole (3.0 is a typo for 3 or
            # for 3.5: say so).
            ok = not isinstance(value, bool) and isinstance(value, numbers.Integral)
            if not ok or not self._in_range(int(value)):
                raise InputError(f"{self.name} must be {self._range_text()}, got {value!r}.")
            return int(value)
        # float
        if (isinstance(value, bool) or not isinstance(value, numbers.Real)
                or not math.isfinite(value) or not self._in_range(float(value))):
            unit = " (degrees)" if self.unit == "degrees" else ""
            raise InputError(f"{self.name} must be {self._range_text()}{unit}, got {value!r}.")
        return float(value)

    def _in_range(self, v):
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            return False
        return not (self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)))


def _option(default, help, kind, **spec):
    """A FitOptions field whose description travels in its metadata."""
    return field(default=default, metadata={"option": dict(default=default, help=help,
                                                           kind=kind, **spec)})


@dataclass(frozen=True)
class FitOptions:
    """The options of the job, validated once, at construction.

    Give only what differs from the defaults: ``FitOptions(tolerance=0.01)``;
    :meth:`replace` gives a changed copy. Each field's default, range, unit and help
    text are in :data:`OPTIONS`.

    Raises
    ------
    InputError
        A value out of its range, an unknown choice, or a combination that cannot hold
        (a tolerance and a fixed net; a net smaller than the degree allows).
    """

    # Faces
    face_array: str | None = _option(
        None, "Integer cell array holding a face id per surface cell.", "name",
        auto="gmsh tags or Abaqus sets when the mesh has them, else the feature angle",
        stage="faces")
    feature_angle: float = _option(
        30.0, "Dihedral angle between triangles that separates two untagged faces.",
        "float", lo=0.0, hi=180.0, lo_open=True, hi_open=True, unit="degrees", stage="faces")
    curvature_split: bool = _option(
        True, "Also split untagged faces where the principal curvatures jump (a fillet "
        "beside a plane meets it without a dihedral angle).", "bool", stage="faces")
    # Points
    insertion: str = _option(
        "walton", "Points inserted on each mesh triangle before the fit: walton (Walton's "
        "G1 patches through the node normals), loop (one Loop subdivision step) or none "
        "(the mesh nodes alone).", "choice", choices=INSERTION, stage="points")
    level: object = _option(
        "centroid", "Walton insertion level: centroid (one point per triangle), or k >= 2 "
        "(the order-k lattice of each triangle).", "level", lo=2, hi=64, stage="points",
        advanced=True)
    normals: str = _option(
        "jet", "Node normals for Walton insertion: jet (a local cubic-jet fit) or angle "
        "(the paper's angle-weighted mean, eq. 5-6).", "choice", choices=NORMALS,
        stage="points", advanced=True)
    # Surface
    degree: int = _option(
        3, "Polynomial degree of the surfaces in u and v.", "int", lo=1, hi=5)
    tolerance: float | None = _option(
        None, "Fit tolerance the control net grows to.", "float", lo=0.0, lo_open=True,
        unit="length", auto="1e-4 of each face's bounding-box diagonal")
    control_points: int | None = _option(
        None, "A fixed number of control points per direction (from degree + 1 to 256) "
        "instead of growth to the tolerance.", "int", lo=2, hi=256,
        auto="grow the net to the tolerance")
    smoothing: float = _option(
        SMOOTHING, "Thin-plate weight of the fit, relative to the data term.", "float",
        lo=0.0, advanced=True)
    # Output
    samples: int | None = _option(
        None, "Samples per mesh triangle edge when the fitted faces are sampled for "
        "viewing (the chordal max deviation is taken over the same samples).", "int",
        lo=1, hi=64, auto="by face density: 4, fewer on faces of more than 2500 triangles",
        stage="output")
    jobs: int | None = _option(
        None, "Processes fitting faces in parallel (the geometry does not depend on it).",
        "int", lo=1, stage="output", advanced=True,
        auto="processes only where the faces' fit time pays for starting them, at most "
        "one per core")

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, OPTIONS[f.name].check(getattr(self, f.name)))
        if self.tolerance is not None and self.control_points is not None:
            raise InputError("Give either a tolerance or a fixed number of control points, "
                             "not both.")
        if self.control_points is not None and self.control_points < self.degree + 1:
            raise InputError(f"control_points must be an integer from degree + 1 = "
                             f"{self.degree + 1} to 256, got {self.control_points!r}.")

    @classmethod
    def of(cls, options=None, **overrides):
        """``options`` (a FitOptions, a mapping or None) with ``overrides`` applied.

        Raises
        ------
        InputError
            An unknown option name (the message lists the known ones), or a bad value.
        """
        if options is None:
            options = {}
        if isinstance(options, FitOptions):
            base = asdict(options)
        elif isinstance(options, dict):
            base = dict(options)
        else:
            raise InputError(f"options must be a FitOptions or a dict, got "
                             f"{type(options).__name__}.")
        base.update(overrides)
        unknown = sorted(set(base) - set(OPTIONS))
        if unknown:
            raise InputError(f"unknown option(s) {', '.join(unknown)}; the options are "
                             f"{', '.join(OPTIONS)}.")
        return cls(**base)

    def replace(self, **changes):
        """A copy with ``changes`` (validated as at construction)."""
        unknown = sorted(set(changes) - set(OPTIONS))
        if unknown:
            raise InputError(f"unknown option(s) {', '.join(unknown)}; the options are "
                             f"{', '.join(OPTIONS)}.")
        return replace(self, **changes)

    def as_dict(self):
        """Every option by name (for the report)."""
        return asdict(self)

    def workers(self, tasks):
        """Processes to start for ``tasks`` independent fits: ``jobs`` (automatic: one
        per core), at most one per task and one per core of this machine."""
        cores = os.cpu_count() or 1
        return max(1, min(cores if self.jobs is None else self.jobs, tasks, cores))


#: Every option's description, by name, in workflow order.
OPTIONS = {f.name: Option(name=f.name, **f.metadata["option"]) for f in fields(FitOptions)}
