#!/usr/bin/env bash
# Sets up .venv on a fresh clone: Debian's headless GL libraries (when root), torch CPU first, then the
# package with its dev extra. Idempotent: a stamp keyed on pyproject.toml makes a second run cost seconds.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}

need_libs=()
for lib in libEGL.so.1 libGL.so.1 libOSMesa.so.8; do
    ldconfig -p 2>/dev/null | grep -q "$lib" || need_libs+=("$lib")
done
if [ ${#need_libs[@]} -gt 0 ]; then
    pkgs="libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 libosmesa6"
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        echo "setup: installing headless GL libraries ($pkgs)"
        (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $pkgs >/dev/null) \
            || echo "setup: could not install $pkgs; off-screen rendering needs them (apt-get install $pkgs)"
    else
        echo "setup: missing ${need_libs[*]}; for off-screen rendering run as root: apt-get install $pkgs"
    fi
fi

stamp="$VENV/.pace-twin-setup-$(cat pyproject.toml scripts/setup.sh | sha1sum | cut -c1-12)"
if [ -f "$stamp" ] && "$VENV/bin/python" -c "import pace_twin" 2>/dev/null; then
    exit 0
fi
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip 2>&1 | grep -v "^WARNING: Location" || true
# torch first, CPU build, before anything else pulls a larger one.
"$VENV/bin/python" -m pip install -q "torch==2.13.0" 2>&1 | grep -v "^WARNING: Location" || true
"$VENV/bin/python" -m pip install -q -e ".[dev]" 2>&1 | grep -v "^WARNING: Location" || true
"$VENV/bin/python" -c "import pace_twin, torch, mujoco, numba" || { echo "setup: install failed"; exit 1; }
rm -f "$VENV"/.pace-twin-setup-*
touch "$stamp"
echo "setup: $VENV ready"
