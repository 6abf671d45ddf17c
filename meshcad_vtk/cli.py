"""The ``meshcad`` command line.

Exit codes: 0 done; 2 bad input or options, or an OS error (one line on stderr, no output
left behind); 3 partial (some faces failed, or the model fails a check: what was built is
written and the report says why); 130 interrupted (Ctrl-C; no output left behind).
Warnings come after the run, one line each (``meshcad: warning: FILE: ...``), and only
when it wrote its outputs.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

from ._files import staged
from ._version import __version__
from .core.options import OPTIONS
from .errors import InputError, MeshcadError, MeshcadWarning

EXIT_OK, EXIT_INPUT, EXIT_PARTIAL, EXIT_INTERRUPTED = 0, 2, 3, 130


class _Progress:
    """A one-line progress bar on stderr, shown only on a terminal."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, fraction, message=""):
        if not self.enabled:
            return
        width = 30
        done = int(round(width * fraction))
        self.stream.write(f"\r[{'#' * done}{'.' * (width - done)}] {100 * fraction:5.1f}% "
                          f"{time.perf_counter() - self.t0:6.1f}s {message:<20}")
        if fraction >= 1.0:
            self.stream.write("\n")
        self.stream.flush()


def _parse(opt):
    """argparse's ``type`` for an option: text -> the option's kind (its range is checked
    once, by FitOptions, with the library's message)."""
    def parse(text):
        if opt.kind == "level" and text == "centroid":
            return text
        if opt.default is None and text == "auto":  # the automatic choice, as not given
            return None
        try:
            return int(text) if opt.kind in ("int", "level") else float(text)
        except ValueError:
            what = "an integer" if opt.kind in ("int", "level") else "a number"
            raise argparse.ArgumentTypeError(f"{opt.name} must be {what}, got {text!r}") from None
    parse.__name__ = opt.kind
    return parse


def _option_help(opt):
    """An option's help text with its default (or what "automatic" does) and unit."""
    if opt.default is None:
        auto = ", or 'auto'" if opt.kind in ("int", "float") else ""
        default = f"default{auto}: {opt.auto}"
    elif opt.kind == "bool":
        default = "default: on" if opt.default else "default: off"
    else:
        unit = " degrees" if opt.unit == "degrees" else ""
        default = f"default: {opt.default}{unit}"
    text = opt.help.rstrip(".")
    if opt.unit == "length":
        text += ", in the model's length unit"
    return f"{text} ({default})"


def add_options(parser):
    """One argument per option of :data:`~meshcad_vtk.core.options.OPTIONS`, with its help
    text and choices; every default is None, so an option not given keeps FitOptions'."""
    exclusive = {"face_array": "faces", "feature_angle": "faces",
                 "tolerance": "net", "control_points": "net"}
    groups = {}
    for opt in OPTIONS.values():
        key = exclusive.get(opt.name)
        target = parser
        if key is not None:
            if key not in groups:
                groups[key] = parser.add_mutually_exclusive_group()
            target = groups[key]
        kw = {"dest": opt.name, "default": None, "help": _option_help(opt)}
        if opt.kind == "bool":
            kw["action"] = argparse.BooleanOptionalAction
        elif opt.kind == "choice":
            kw["choices"] = list(opt.choices)
        elif opt.kind == "name":
            kw["metavar"] = "NAME"
        else:
            kw["type"] = _parse(opt)
            kw["metavar"] = {"degrees": "DEG", "length": "T"}.get(
                opt.unit, "N" if opt.kind in ("int", "level") else "X")
        target.add_argument(opt.flag, **kw)


def given_options(args):
    """The options given on the command line, by name."""
    return {name: getattr(args, name) for name in OPTIONS if getattr(args, name) is not None}


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (no usage block), exit 2."""

    def error(self, message):
        self.exit(EXIT_INPUT, f"meshcad: error: {_one_line(message)} (see {self.prog} "
                              "--help)\n")


#: The formats ``reconstruct`` reads (as io.reader.SUPPORTED_EXTENSIONS; a test holds them
#: equal, so that --help needs no import of the readers).
INPUT_HELP = ("FE result: Abaqus/CalculiX .inp, CalculiX .frd, gmsh .msh, MED .med/.rmed, "
              "Exodus II .exo/.e/.ex2/.exii/.g, XDMF .xdmf/.xmf (with its .h5), VTK .vtu/.vtk")

DESCRIPTION = ("meshcad: a deformed FE mesh back into CAD. reconstruct fits B-spline faces "
               "to the mesh, trims and sews them, and writes STEP; morph moves the "
               "original CAD's own faces by the FE displacement.")
EPILOG = ("Exit codes: 0 done; 2 bad input or options (one line on stderr, nothing "
          "written); 3 partial (some faces failed, or the model fails a check: what was "
          "built is written, and the report says why); 130 interrupted. "
          "'meshcad COMMAND --help' for each command's options.")


def build_parser():
    p = _Parser(prog="meshcad", description=DESCRIPTION, epilog=EPILOG)
    p.add_argument("--version", action="version", version=f"meshcad {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", help="one of:")
    r = sub.add_parser("reconstruct", help="fit B-spline faces to an FE result",
                       description="Fit B-spline faces to an FE result (its boundary, "
                       "deformed by its displacement), trim and sew them into a B-rep, and "
                       "write STEP.", epilog=EPILOG)
    r.add_argument("input", help=INPUT_HELP)
    r.add_argument("-o", "--output", required=True,
                   help="OUT.step/.stp: the B-rep solid; OUT.vtu/.vtk: only the sampled fitted "
                        "faces (point arrays 'fit_deviation', 'chordal_deviation' and "
                        "'face_id')")
    r.add_argument("--vtk", help="also write the sampled fitted faces for ParaView: .vtm "
                                 "(one block per face), .vtu or .vtk; point arrays "
                                 "'fit_deviation' (the FE nodes' distance to the surface, "
                                 "the fit's error), 'chordal_deviation' (with the mesh's "
                                 "own chordal error) and 'face_id'")
    r.add_argument("--report", help="JSON report (schema in the README)")
    r.add_argument("--units", choices=["mm", "m", "in"],
                   help="unit of the coordinates, declared in the STEP file (default: the "
                        "one the file declares, as MED files may; else mm)")
    r.add_argument("--schema", choices=["ap214", "ap242"], default="ap214",
                   help="STEP application protocol (default ap214)")
    r.add_argument("--displacement",
                   help="point field to apply (default: detected U/DISP/...; 'none': the "
                        "coordinates as they are)")
    r.add_argument("--scale", type=float, default=1.0, help="displacement scale (default 1)")
    r.add_argument("--step", type=int, help="time step, 0-based; default the last")
    add_options(r)
    m = sub.add_parser("morph", help="move the original CAD's faces by the FE displacement",
                       description="Move the original CAD's own faces by the FE "
                       "displacement: the CAD's topology, names and surface types, deformed; "
                       "written as STEP.", epilog=EPILOG)
    m.add_argument("cad", help="the CAD the mesh was made from: STEP (.step/.stp), IGES "
                   "(.igs/.iges) or OCCT BREP (.brep)")
    m.add_argument("input", help="FE result with undeformed coordinates and a displacement "
                                 "field (any format reconstruct reads)")
    m.add_argument("-o", "--output", required=True, help="OUT.step/.stp: the morphed CAD")
    m.add_argument("--vtk", help="also write the morphed faces for ParaView (point arrays "
                                 "'deviation', to the deformed FE boundary, and 'face_id'): "
                                 ".vtm (one block per face), .vtu or .vtk")
    m.add_argument("--report", help="JSON report")
    m.add_argument("--units", choices=["mm", "m", "in"],
                   help="unit declared in the STEP file (default mm)")
    m.add_argument("--schema", choices=["ap214", "ap242"], default="ap214",
                   help="STEP application protocol (default ap214)")
    m.add_argument("--displacement", help="point field to apply (default: detected)")
    m.add_argument("--scale", type=float, default=1.0, help="displacement scale (default 1)")
    m.add_argument("--step", type=int, help="time step, 0-based; default the last")
    m.add_argument("--tolerance", type=_parse(OPTIONS["tolerance"]), metavar="T",
                   help="fit tolerance of the morphed faces against the displaced CAD "
                        "(default 1e-5 of the CAD's diagonal)")
    s = sub.add_parser("paraview-setup",
                       help="install meshcad for ParaView's own Python (plugin, env.sh)")
    s.add_argument("--prefix", required=True,
                   help="folder to install into; then: source PREFIX/env.sh")
    s.add_argument("--pvpython", default="pvpython",
                   help="ParaView's pvpython, asked for its Python (default: on PATH)")
    s.add_argument("--python",
                   help="interpreter of ParaView's Python version that runs pip "
                        "(default /usr/bin/pythonX.Y)")
    s.add_argument("--no-system-packages", action="store_true",
                   help="install meshio and rich into PREFIX even when ParaView's "
                        "Python has them (its numpy, scipy, h5py, netCDF4 are always kept)")
    s.add_argument("--no-check", action="store_true",
                   help="skip loading the plugin in pvpython at the end")
    return p


def _paraview_setup(args):
    from .pvsetup import paraview_setup

    try:
        res = paraview_setup(args.prefix, pvpython=args.pvpython, python=args.python,
                             system_packages=not args.no_system_packages,
                             check=not args.no_check, log=print)
    except MeshcadError as exc:
        print(f"meshcad: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    print(f"done: source {res.env_sh}, then pvpython/pvbatch/paraview load the plugin "
          f"{res.plugin}")
    return EXIT_OK


def _summary(rec, out, extra=()):
    rep = rec.report()
    m = rep["model"]
    lines = [f"{rep['input']}: {m['faces']} faces, {m['faces_ok']} fitted, "
             f"{m['faces_failed']} failed, {m['tolerance_missed']} over tolerance"]
    for f in rep["faces"]:
        if f["status"] == "failed":
            lines.append(f"  face {f['id']}: FAILED: {f['reason']}")
        else:
            lines.append(
                f"  face {f['id']:>4}: net {f['control_net'][0]}x{f['control_net'][1]:<3} "
                f"fit max {f['fit_max_dist']:.3g} (mrms {f['fit_mrms']:.3g}), tolerance "
                f"{f['tolerance']:.3g}: {f['status']}; chordal max {f['chordal_max_dist']:.3g}")
        if f.get("note"):
            lines.append(f"        {f['note']}")
    if m.get("valid") is not None:
        lines.append(f"B-rep: valid={m['valid']} solids={m['solids']} shells={m['shells']} "
                     f"faces={m['faces']} max edge tolerance={m['max_edge_tolerance']:.3g} "
                     f"volume={m['volume'] if m['volume'] is None else format(m['volume'], '.7g')}")
    lines.append(f"wrote {out}")
    lines += [f"wrote {p}" for p in extra if p]
    return "\n".join(lines)


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _check_outputs(args):
    """Refuse, before any work, outputs that cannot be written or that would overwrite
    the input or each other (``-o``, ``--report``, ``--vtk`` and the .vtm's block folder)."""
    ext = os.path.splitext(args.output)[1].lower()
    if ext not in (".step", ".stp", ".vtu", ".vtk"):
        raise InputError(f"{args.output}: output must be .step, .stp, .vtu or .vtk.")
    if args.vtk and os.path.splitext(args.vtk)[1].lower() not in (".vtm", ".vtu", ".vtk"):
        raise InputError(f"{args.vtk}: --vtk must be .vtm, .vtu or .vtk.")
    from .io.reader import input_files

    taken = {os.path.realpath(args.input): "the input"}
    for extra in input_files(args.input):
        taken.setdefault(os.path.realpath(extra), f"a file the input reads ({extra})")
    outs = [("-o", args.output), ("--report", args.report), ("--vtk", args.vtk)]
    if args.vtk and args.vtk.lower().endswith(".vtm"):
        outs.append(("--vtk's block folder", os.path.splitext(args.vtk)[0]))
    for flag, out in outs:
        if not out:
            continue
        real = os.path.realpath(out)
        if real in taken:
            raise InputError(f"{out}: {flag} is {taken[real]} too; give each output its own "
                             "name (nothing was written).")
        taken[real] = f"the {flag} output"
        if flag.startswith("--vtk's"):
            if os.path.lexists(out) and not os.path.isdir(out):
                raise InputError(f"{out}: is a file, where --vtk {args.vtk} needs a folder "
                                 "for its blocks; move it or give --vtk another name.")
            continue
        folder = os.path.dirname(os.path.abspath(out))
        if os.path.isdir(out):
            raise InputError(f"{out}: is a folder; give a file name.")
        if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
            raise InputError(f"{out}: cannot write to folder {folder}.")
    return ext


#: Model sizes (bounding-box diagonal, mm) outside which millimetres are unlikely: a part
#: under 20 mm across is more likely metres or inches, one over 100 m more likely microns.
_LIKELY_MM = (20.0, 1e5)


def _units(args, mesh):
    """The STEP unit: ``--units``, else the one the file declares, else mm; with a
    one-line warning where the file and the option disagree, or where the model's size
    makes an assumed mm unlikely (FE files rarely carry a unit, and STEP needs one)."""
    from .io._meshio import LENGTH_UNIT

    declared = mesh.field_data.get(LENGTH_UNIT)
    if args.units is not None:
        if declared is not None and declared != args.units:
            warnings.warn(f"{args.input}: the file declares its coordinates in {declared}; "
                          f"written as {args.units}, as --units asks.", MeshcadWarning)
        return args.units, "option"
    if declared is not None:
        return declared, "file"
    _check_units(args, mesh.diagonal)
    return "mm", "default"


def _check_units(args, diagonal):
    """Warn when the model's size makes the assumed mm unlikely."""
    if not diagonal or _LIKELY_MM[0] <= diagonal <= _LIKELY_MM[1]:
        return
    hint = ("if its coordinates are in metres or inches, pass --units m or --units in"
            if diagonal < _LIKELY_MM[0] else
            "if its coordinates are in another unit, rescale them or pass --units")
    warnings.warn(f"{args.input}: the model is {diagonal:.3g} across and is written as "
                  f"millimetres (--units mm, the default); {hint}.", MeshcadWarning)


def _run_morph(args, progress):
    from .pipeline import morph

    ext = _check_outputs(args)
    if ext not in (".step", ".stp"):
        raise InputError(f"{args.output}: a morph writes .step or .stp.")
    if os.path.realpath(args.cad) == os.path.realpath(args.output):
        raise InputError(f"{args.output}: -o is the CAD input too; give the output its own "
                         "name (nothing was written).")
    if args.tolerance is not None and not args.tolerance > 0:
        raise InputError(f"--tolerance must be a positive number, got {args.tolerance}.")
    res = morph(args.cad, args.input, displacement=args.displacement, scale=args.scale,
                step=args.step, tolerance=args.tolerance,
                progress=lambda f, m="": progress(0.9 * f, m))
    progress(0.95, "STEP")
    res.write_step(args.output, schema=args.schema, units=args.units or "mm")
    if args.report:
        res.write_report(args.report)
    if args.vtk:
        import numpy as np

        from .io.write import write_multiblock, write_surface

        blocks = [b[:4] for b in res.face_blocks()]
        if args.vtk.lower().endswith(".vtm"):
            write_multiblock(args.vtk, blocks)
        else:
            base = np.cumsum([0] + [len(b[1]) for b in blocks])
            write_surface(args.vtk, np.concatenate([b[1] for b in blocks]),
                          np.concatenate([b[2] + o for b, o in zip(blocks, base)]),
                          point_data={k: np.concatenate([b[3][k] for b in blocks])
                                      for k in ("deviation", "face_id")})
    progress(1.0, "done")
    return res


def _morph_summary(res, out, extra=()):
    rep = res.report()
    m = rep["model"]
    lines = [f"{rep['cad']} moved by {rep['input']} ({rep['displacement']}): {m['faces']} "
             f"faces, mesh nodes within {m['match_distance']:.3g} of the CAD"]
    for f in rep["faces"]:
        if f["status"] == "failed":
            lines.append(f"  face {f['id']:>4} {f['name'] or '':<12} FAILED: {f['reason']}")
            continue
        dev = "no FE nodes" if f["max_dist"] is None else \
            f"to the FE nodes max {f['max_dist']:.3g} (mrms {f['mrms']:.3g})"
        if f["kind"] == "unchanged":
            lines.append(f"  face {f['id']:>4} {f['name'] or '':<12} unchanged: no mesh covers "
                         "its body")
            continue
        what = (f"net {f['control_net'][0]}x{f['control_net'][1]:<3}" if f["control_net"]
                else "moved rigidly")
        lines.append(f"  face {f['id']:>4} {f['name'] or '':<12} {what} fit "
                     f"{f['sample_deviation']:.3g}, {dev}: {f['status']}")
    volume = ("an open shell, no volume" if m["volume"] is None else
              f"volume={m['volume']:.7g} (the deformed mesh's {m['mesh_volume']:.7g})")
    lines.append(f"B-rep: valid={m['valid']} faces={m['faces']} max edge tolerance="
                 f"{m['max_edge_tolerance']:.3g} {volume}")
    lines.append(f"wrote {out}")
    lines += [f"wrote {p}" for p in extra if p]
    return "\n".join(lines)


def _run(args, progress):
    from .pipeline import reconstruct

    if args.command == "morph":
        return _run_morph(args, progress)
    ext = _check_outputs(args)
    rec = reconstruct(args.input, displacement=args.displacement, scale=args.scale,
                      step=args.step, progress=lambda f, m="": progress(0.8 * f, m),
                      **given_options(args))
    units, rec.units_from = _units(args, rec.mesh)
    rec.units = units
    if ext in (".step", ".stp"):
        progress(0.85, "B-rep")
        rec.build_brep()
        progress(0.95, "STEP")
        rec.write_step(args.output, schema=args.schema, units=units)
    else:
        rec.write_vtk(args.output)
    if args.vtk:
        if args.vtk.lower().endswith(".vtm"):
            rec.write_vtm(args.vtk)
        else:
            rec.write_vtk(args.vtk)
    if args.report:
        rec.write_report(args.report)
    progress(1.0, "done")
    return rec


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_INPUT
    if args.command == "paraview-setup":
        return _paraview_setup(args)

    progress = _Progress()
    failure, about_file, code = None, True, EXIT_INPUT
    # Warnings are held back: one line each after a run that wrote something; an error
    # is then the only line on stderr.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default", MeshcadWarning)
        try:
            # Every output is renamed into place only once all are written.
            with staged():
                rec = _run(args, progress)
        except MeshcadError as exc:
            # A plain InputError is about an option or an output (which it names); its
            # subclasses (read, topology, field errors) are about the input file.
            failure, about_file = _one_line(exc), type(exc) is not InputError
        except (OSError, MemoryError, RecursionError) as exc:
            failure = _one_line(f"{type(exc).__name__}: {exc}")
        except KeyboardInterrupt:
            failure, code = "interrupted", EXIT_INTERRUPTED
    if failure is not None:
        if about_file and args.input not in failure:  # an option's error names no file
            failure = f"{args.input}: {failure}"
        print(f"meshcad: error: {failure}", file=sys.stderr)
        return code
    for w in caught:
        print(f"meshcad: warning: {_one_line(w.message)}", file=sys.stderr)
    if args.command == "morph":
        print(_morph_summary(rec, args.output, (args.report, args.vtk)))
        return EXIT_OK if rec.valid and not rec.failed else EXIT_PARTIAL
    print(_summary(rec, args.output, (args.report, args.vtk)))
    # A model that fails a check (OCCT's or ours) is partial even with every face built.
    invalid = rec.brep is not None and not rec.brep.valid
    return EXIT_PARTIAL if rec.failed or invalid else EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
