#!/usr/bin/env bash
# Install what the tests need and run them: in a venv (current numpy/scipy, OCP), then the
# suite again under Debian's own /usr/bin/python3 (numpy 1.24, scipy 1.10: what Debian's
# ParaView runs with), all but the OCP tests. Fresh Debian/Ubuntu, as root or with sudo.
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
    python3 python3-venv python3-pip \
    python3-numpy python3-scipy python3-meshio python3-h5py python3-netcdf4 python3-pytest \
    libgl1 libx11-6 \
    libglu1-mesa libxrender1 libxcursor1 libxfixes3 libxext6 libxft2 libfontconfig1 \
    libxinerama1 libgomp1 \
    paraview python3-paraview xvfb xauth openmpi-bin >/dev/null
# libGL/libX11: the OCP wheel links them; libGLU ... libgomp: the gmsh wheel links them
# (gmsh is in the test extra: tests/test_corpus.py builds its cases with it). ParaView 5.11
# (pvpython, pvbatch, the GUI under xvfb-run, mpirun): tests/test_paraview.py, run from
# the venv.
python3 -m venv .venv
.venv/bin/pip install -q --upgrade pip
.venv/bin/pip install -q -e '.[test]'
echo "== tests, venv: $(.venv/bin/python -c 'import numpy, scipy; print("numpy", numpy.__version__, "scipy", scipy.__version__)')"
.venv/bin/python -m pytest -q -p no:cacheprovider tests
echo "== corpus: the CI subset (20 quick cases, seed 2; floors in bench/corpus/ci_floors.json)"
ci_dir="$(mktemp -d)"
.venv/bin/python -m bench.corpus ci "$ci_dir" --floors bench/corpus/ci_floors.json
rm -rf "$ci_dir"
echo "== tests, Debian /usr/bin/python3: $(/usr/bin/python3 -c 'import numpy, scipy; print("numpy", numpy.__version__, "scipy", scipy.__version__)')"
# OCP (cad/) and gmsh are not in Debian's Python; their tests run in the venv above.
/usr/bin/python3 -m pytest -q -p no:cacheprovider tests --ignore=tests/test_cad.py --ignore=tests/test_brep.py --ignore=tests/test_digests.py --ignore=tests/test_vtk_convert.py --ignore=tests/test_vtk_filters.py --ignore=tests/test_paraview.py --ignore=tests/test_corpus.py --ignore=tests/test_coarse_samples.py --ignore=tests/test_morph.py --ignore=tests/test_readme.py --ignore=tests/test_packaging.py
