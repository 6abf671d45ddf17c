"""The package as pip builds it: no warnings from our own metadata, and the files that
``meshcad paraview-setup`` copies (the plugin, its examples and the state) inside."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_builds_without_warnings_and_ships_the_plugin(tmp_path):
    # Built from a copy: pip builds in the source tree (build/, *.egg-info).
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "meshcad_vtk", "paraview_plugin"):
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copyfile(ROOT / name, src / name)
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps",
                          "--quiet", "-w", str(tmp_path)], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    # pip's notices about this machine's index settings are not our metadata's.
    machine = ("WARNING: Location ", "WARNING: Retrying ", "WARNING: There was an error checking")
    noise = [ln for ln in (res.stdout + res.stderr).splitlines()
             if ("warning" in ln.lower() or "deprecat" in ln.lower())
             and not ln.strip().startswith(machine)]
    assert not noise, "\n".join(noise[:20])
    wheel, = tmp_path.glob("meshcad_vtk-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("paraview_plugin/meshcad_plugin.py", "paraview_plugin/sitecustomize.py",
              "paraview_plugin/env.sh.in", "paraview_plugin/examples/reconstruct_pvpython.py",
              "paraview_plugin/examples/morph_pvpython.py",
              "paraview_plugin/examples/bracket_state.py", "paraview_plugin/examples/bracket.pvsm"):
        assert f in names, f
