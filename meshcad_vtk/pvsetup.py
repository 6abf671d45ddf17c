"""``meshcad paraview-setup``: make meshcad loadable inside a ParaView's own Python.

ParaView's pvpython/pvbatch/paraview run their own interpreter (Debian's ParaView 5.11:
``/usr/bin/python3``, numpy 1.24, scipy 1.10). Into ``PREFIX`` this installs, for that
interpreter and without touching it:

- ``PREFIX/site-packages``: ``meshcad_vtk`` (copied from this installation: a pure-Python
  package, so the copy is what ``pip install --no-deps --target`` would put there), the
  dependencies that interpreter cannot import yet (``pip install --no-deps --target``
  with every package listed and pinned, so that no numpy 2 lands over the numpy that
  ParaView's scipy was built for), the OCP build ``cadquery-ocp-novtk`` (pinned as in
  the ``cad`` extra), and, for Python >= 3.11, the ``getargspec`` shim as
  ``sitecustomize.py``;
- ``PREFIX/plugins/meshcad_plugin.py`` and ``PREFIX/examples/``;
- ``PREFIX/env.sh``, which puts both on ``PYTHONPATH`` and ``PV_PLUGIN_PATH``.

The plugin files come from ``paraview_plugin/`` beside the package (a source tree or an
editable install) or from the installed ``paraview_plugin`` package (``pip install .``
ships it as data).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass, field

from .errors import InputError, MeshcadError

#: OCP, as pinned by the ``cad`` extra (used when the installed metadata is not there).
OCP_PIN = "cadquery-ocp-novtk==7.8.1.1.post1"

#: Module -> the pip requirements that provide it and its own needs, pinned to releases
#: that run on numpy 1.24, all installed with --no-deps (only when ParaView's Python cannot
#: import the module; on Debian, python3-meshio, python3-h5py, python3-netcdf4 and
#: python3-rich provide them).
DEPENDENCIES = {
    "numpy": ["numpy==1.26.4"],
    "scipy": ["scipy==1.11.4"],
    "meshio": ["meshio==5.3.5"],
    "rich": ["rich==13.7.1", "markdown-it-py==3.0.0", "mdurl==0.1.2", "pygments==2.18.0"],
    "h5py": ["h5py==3.11.0"],
    "netCDF4": ["netCDF4==1.6.5", "cftime==1.6.4", "certifi==2024.8.30"],
}

#: Taken from ParaView's Python whenever it has them: numpy and scipy (ParaView's own);
#: h5py and netCDF4 link HDF5, and a pip wheel's HDF5 clashes with the one a ParaView
#: linked to the system HDF5 has loaded (Debian's pvpython aborts on ``import h5py``).
KEEP_SYSTEM = ("numpy", "scipy", "h5py", "netCDF4")

_PROBE = r"""
import importlib.util, inspect, json, sys
mods = %r
print("MESHCAD-PROBE " + json.dumps({
    "version": list(sys.version_info[:3]),
    "getargspec": hasattr(inspect, "getargspec"),
    "have": {m: importlib.util.find_spec(m) is not None for m in mods},
    "numpy": __import__("numpy").__version__ if importlib.util.find_spec("numpy") else None,
}))
"""


@dataclass
class SetupResult:
    """What :func:`paraview_setup` did."""

    prefix: str
    env_sh: str
    plugin: str
    python: str
    pip_commands: list = field(default_factory=list)
    from_system: list = field(default_factory=list)
    shim: bool = False


def plugin_source_dir():
    """The folder holding ``meshcad_plugin.py``, ``sitecustomize.py`` and ``env.sh.in``."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    tree = os.path.join(here, "paraview_plugin")
    if os.path.isfile(os.path.join(tree, "meshcad_plugin.py")):
        return tree
    import importlib.util

    spec = importlib.util.find_spec("paraview_plugin")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        if os.path.isfile(os.path.join(folder, "meshcad_plugin.py")):
            return folder
    raise MeshcadError("the ParaView plugin files (paraview_plugin/) are not installed; "
                       "reinstall meshcad from its source tree (pip install .).")


def _ocp_requirement():
    try:
        from importlib.metadata import requires

        for req in requires("meshcad-vtk") or []:
            name = req.split(";")[0].strip()
            if name.lower().startswith("cadquery-ocp-novtk") and "extra == \"cad\"" in req:
                return name.replace(" ", "")
    except Exception:  # metadata missing (a plain copy of the package): use the pin
        pass
    return OCP_PIN


def _probe(command):
    """Ask an interpreter (pvpython or a python) about itself."""
    code = _PROBE % (list(DEPENDENCIES),)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    try:
        res = subprocess.run([*command, "-c", code], capture_output=True, text=True,
                             timeout=300, env=env)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise InputError(f"{command[0]}: cannot run it ({exc}).") from None
    for line in res.stdout.splitlines():
        if line.startswith("MESHCAD-PROBE "):
            return json.loads(line[len("MESHCAD-PROBE "):])
    raise InputError(f"{command[0]}: could not ask it for its Python (exit {res.returncode}): "
                     f"{(res.stderr or res.stdout).strip()[-400:]}")


def _python_for(version, given):
    """The interpreter that pip runs under: the one given, else /usr/bin/pythonX.Y."""
    if given:
        return given
    for name in (f"python{version[0]}.{version[1]}", f"python{version[0]}"):
        for folder in ("/usr/bin", "/usr/local/bin"):
            path = os.path.join(folder, name)
            if os.path.isfile(path):
                return path
    found = shutil.which(f"python{version[0]}.{version[1]}")
    if found:
        return found
    raise InputError(f"no python{version[0]}.{version[1]} found to run pip for ParaView's "
                     f"Python {version[0]}.{version[1]}; give one with --python.")


def _copy_package(site):
    """meshcad_vtk into site (what pip install --no-deps --target would put there)."""
    src = os.path.dirname(os.path.abspath(__file__))
    dst = os.path.join(site, "meshcad_vtk")
    if os.path.isdir(dst):
        shutil.rmtree(dst)
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


def _shell_quote_dq(text):
    """text inside a double-quoted shell string (so ${...} after it still expands)."""
    return "".join("\\" + c if c in '\\"$`' else c for c in text)


def paraview_setup(prefix, *, pvpython="pvpython", python=None, system_packages=True,
                   check=True, log=None):
    """Install meshcad for a ParaView's Python into ``prefix`` (see the module docstring).

    Parameters
    ----------
    prefix : str
        Folder to install into (created).
    pvpython : str or None
        ParaView's pvpython, asked for its Python version and for what it can import.
        None: trust ``python`` for both.
    python : str, optional
        Interpreter of the same version as ParaView's that runs pip (needs pip). Default:
        ``/usr/bin/pythonX.Y`` for pvpython's X.Y.
    system_packages : bool
        Keep what ParaView's Python already imports (Debian's python3-meshio, ...). False:
        install meshio and rich into ``prefix`` even so (never numpy, scipy, h5py or
        netCDF4: see :data:`KEEP_SYSTEM`).
    check : bool
        Load the plugin in pvpython through ``env.sh`` at the end.
    log : callable(str), optional
        Progress lines.

    Returns
    -------
    SetupResult
    """
    log = log or (lambda line: None)
    src = plugin_source_dir()
    prefix = os.path.abspath(prefix)
    if os.path.exists(prefix) and not os.path.isdir(prefix):
        raise InputError(f"{prefix}: exists and is not a folder.")
    pv = shutil.which(pvpython) if pvpython else None
    if pvpython and pv is None:
        raise InputError(f"{pvpython}: not found; install ParaView (Debian: apt-get install "
                         f"paraview python3-paraview) or give --pvpython PATH.")
    if pv is None and python is None:
        raise InputError("give --pvpython, or --python for ParaView's interpreter.")
    info = _probe([pv] if pv else [python])
    version = info["version"]
    python = _python_for(version, python)
    if pv is not None:
        mine = _probe([python])
        if mine["version"][:2] != version[:2]:
            raise InputError(f"{python} is Python {mine['version'][0]}.{mine['version'][1]} but "
                             f"ParaView runs {version[0]}.{version[1]}; give --python of that version.")
    if subprocess.run([python, "-m", "pip", "--version"], capture_output=True).returncode != 0:
        raise InputError(f"{python} has no pip (Debian: apt-get install python3-pip).")
    site = os.path.join(prefix, "site-packages")
    plugins = os.path.join(prefix, "plugins")
    os.makedirs(site, exist_ok=True)
    os.makedirs(plugins, exist_ok=True)
    result = SetupResult(prefix=prefix, env_sh=os.path.join(prefix, "env.sh"),
                         plugin=os.path.join(plugins, "meshcad_plugin.py"), python=python)

    log(f"ParaView's Python: {version[0]}.{version[1]}.{version[2]} (numpy {info['numpy']}); "
        f"pip through {python}")
    _copy_package(site)
    log(f"meshcad_vtk -> {site}")

    reqs = []
    for module, pins in DEPENDENCIES.items():
        if module in KEEP_SYSTEM or system_packages:
            if info["have"].get(module):
                result.from_system.append(module)
                continue
        if module in ("h5py", "netCDF4"):
            log(f"warning: ParaView's Python has no {module}; the pip wheel bundles its own "
                f"HDF5, which clashes with a ParaView linked to the system HDF5 (Debian's "
                f"aborts on import): prefer the distribution's package (Debian: "
                f"python3-{module.lower()})")
        reqs.extend(pins)
    reqs.append(_ocp_requirement())
    cmd = [python, "-m", "pip", "install", "--no-deps", "--upgrade", "--no-warn-conflicts",
           "--disable-pip-version-check", "--target", site, *reqs]
    result.pip_commands.append(cmd)
    log("$ " + " ".join(cmd))
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise MeshcadError(f"pip failed (exit {res.returncode}): {res.stderr.strip()[-800:]}")
    if not info["getargspec"]:
        shutil.copy2(os.path.join(src, "sitecustomize.py"), os.path.join(site, "sitecustomize.py"))
        result.shim = True
        log("getargspec shim -> " + os.path.join(site, "sitecustomize.py"))

    shutil.copy2(os.path.join(src, "meshcad_plugin.py"), result.plugin)
    examples = os.path.join(prefix, "examples")
    if os.path.isdir(examples):
        shutil.rmtree(examples)
    shutil.copytree(os.path.join(src, "examples"), examples,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    with open(os.path.join(src, "env.sh.in"), encoding="utf-8") as f:
        text = f.read()
    text = (text.replace("@SITE@", _shell_quote_dq(site))
            .replace("@PLUGINS@", _shell_quote_dq(plugins)).replace("@PREFIX@", prefix))
    with open(result.env_sh, "w", encoding="utf-8") as f:
        f.write(text)
    log(f"wrote {result.env_sh}")

    if check and pv is not None:
        probe = ("from paraview.simple import LoadPlugin; "
                 f"LoadPlugin({result.plugin!r}, ns=globals()); "
                 # h5py/netCDF4 too: a clash of HDF5 builds aborts pvpython right there.
                 "import meshcad_vtk, meshio, OCP, numpy, scipy, h5py, netCDF4; "
                 "print('MESHCAD-OK', meshcad_vtk.__version__, numpy.__version__)")
        res = subprocess.run(["bash", "-c", 'set -u; source "$1"; shift; exec "$@"', "bash",
                              result.env_sh, pv, "-c", probe],
                             capture_output=True, text=True, timeout=300)
        if "MESHCAD-OK" not in res.stdout:
            raise MeshcadError(f"the plugin does not load in {pv} through {result.env_sh}: "
                               f"{(res.stderr or res.stdout).strip()[-800:]}")
        log(res.stdout.strip().splitlines()[-1].replace("MESHCAD-OK", "check: meshcad", 1)
            + " in pvpython (numpy as shown)")
    return result
