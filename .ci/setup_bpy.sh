#!/usr/bin/env bash
# Create a separate venv with Blender's Python module, for tests/io/test_blender.py.
# bpy 5.0.1 is the last release built for Python 3.11 and carries its own USD,
# so it must not share a venv with usd-core. Usage: .ci/setup_bpy.sh VENV_DIR
set -euo pipefail
venv="${1:?usage: setup_bpy.sh VENV_DIR}"
python="${PYTHON:-python3.11}"
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c "import bpy" >/dev/null 2>&1; then
    echo "bpy already installed in $venv"
    exit 0
fi
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet "bpy==5.0.1" "numpy<2"
"$venv/bin/python" -c "import bpy; print('bpy', bpy.app.version_string)"
