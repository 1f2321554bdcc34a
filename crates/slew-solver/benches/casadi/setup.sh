#!/usr/bin/env bash
# The Python environment of the CasADi comparison bench (benches/casadi.rs): a virtual
# environment under target/ with the pinned CasADi and NumPy from PyPI.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$here/../../../../target/casadi-venv"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
"$venv/bin/python" -c 'import casadi, numpy; print("casadi", casadi.__version__, "numpy", numpy.__version__)'
