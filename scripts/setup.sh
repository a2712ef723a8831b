#!/usr/bin/env bash
# Sets up .venv on a fresh clone: Debian's headless GL libraries and Chromium (when root), torch CPU first,
# then the package with every extra the tests and `make bench` use (dev, ray, tune, assets).
# Idempotent: a stamp keyed on pyproject.toml makes a second run cost seconds.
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

# Headless Chromium opens report.html in tests/test_report_html.py (which skips, saying why, without it).
if ! command -v chromium >/dev/null && ! command -v chromium-browser >/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        echo "setup: installing chromium (headless check of report.html)"
        (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
            || echo "setup: could not install chromium; the report.html browser test will skip"
    else
        echo "setup: chromium missing; the report.html browser test skips (as root: apt-get install chromium)"
    fi
fi

stamp="$VENV/.pace-twin-setup-$(cat pyproject.toml scripts/setup.sh | sha1sum | cut -c1-12)"
if [ -f "$stamp" ] && "$VENV/bin/python" -c "import pace_twin" 2>/dev/null; then
    exit 0
fi
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip 2>&1 | grep -v "^WARNING: Location" || true
# torch first, CPU build, before anything else pulls the CUDA one. The exact version lives here, not in the
# package metadata: here `torch==2.13.0` resolves to the CPU wheel; TORCH_INDEX_URL picks another index
# (e.g. https://download.pytorch.org/whl/cpu on a machine whose default index serves the CUDA build).
"$VENV/bin/python" -m pip install -q "torch==2.13.0" ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"} 2>&1 | grep -v "^WARNING: Location" || true
"$VENV/bin/python" -m pip install -q -e ".[dev,ray,tune,assets]" 2>&1 | grep -v "^WARNING: Location" || true
"$VENV/bin/python" -c "import pace_twin, torch, mujoco, numba" || { echo "setup: install failed"; exit 1; }
rm -f "$VENV"/.pace-twin-setup-*
touch "$stamp"
echo "setup: $VENV ready"
