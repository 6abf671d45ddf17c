#!/usr/bin/env bash
# Quick start: install meshcad into ./.venv and run the main job on a shipped sample.
# Fresh Debian/Ubuntu, as root or with sudo; PEP 668 respected (a venv, no system pip).
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "== 1/3 apt: python3, python3-venv, python3-pip"
$SUDO apt-get update -qq
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3 python3-venv python3-pip >/dev/null
echo "== 2/3 pip: meshcad and OCP (cadquery-ocp-novtk) into ./.venv"
python3 -m venv .venv
.venv/bin/pip install -q --upgrade pip
.venv/bin/pip install -q -e ".[cad]"
mkdir -p out
status=0
echo "== 3/3 meshcad reconstruct sample_data/l_bracket_tet4.msh (under a minute)"
.venv/bin/meshcad reconstruct sample_data/l_bracket_tet4.msh -o out/l_bracket.step \
    --vtk out/l_bracket_faces.vtm --report out/l_bracket_report.json || status=$?
# Exit 3: some faces failed; the rest is written and the report says which and why.
[ "$status" -eq 0 ] || [ "$status" -eq 3 ] || exit "$status"
echo "Wrote out/l_bracket.step (open it in any CAD system), out/l_bracket_faces.vtm"
echo "(open it in ParaView: coloured by fit_deviation, the fit's own error) and"
echo "out/l_bracket_report.json. The command is .venv/bin/meshcad"
echo "(source .venv/bin/activate puts it on PATH)."
