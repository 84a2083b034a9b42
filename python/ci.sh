#!/usr/bin/env bash
# CI of the Python half of the bridge: installs what the tests need (Debian's OpenGL libraries
# for MuJoCo's offscreen rendering, then `pip install -e 'python/[test,metaworld,lerobot,rerun]'`),
# then runs ruff check, ruff format --check and pytest. Assumes only python3 with pip; exits
# non-zero on any failure. Run from anywhere: `bash python/ci.sh`.
set -euo pipefail
cd "$(dirname "$0")/.."

PY="${PYTHON:-python3}"

echo "== python: system libraries for MuJoCo rendering (EGL, osmesa fallback)"
# libegl1/libgl1: the GL dispatch libraries; libegl-mesa0 + libgl1-mesa-dri: Mesa's software
# (llvmpipe) EGL driver; libosmesa6: the fallback when EGL cannot start.
packages=(libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libosmesa6)
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
    if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
        echo "installing ${missing[*]}"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
    else
        echo "warning: missing ${missing[*]} and cannot apt-get install them (not root or no apt)"
    fi
fi

# An interpreter that refuses pip installs (PEP 668, e.g. Debian's own python3) gets a venv.
if "$PY" - <<'EOF'
import pathlib, sys, sysconfig
managed = pathlib.Path(sysconfig.get_path("stdlib"), "EXTERNALLY-MANAGED").exists()
sys.exit(0 if managed and sys.prefix == sys.base_prefix else 1)
EOF
then
    echo "== python: $PY is externally managed; using the venv python/.venv"
    if ! "$PY" -m venv --help >/dev/null 2>&1 || ! "$PY" -c "import ensurepip" 2>/dev/null; then
        apt-get update -qq && apt-get install -y -qq --no-install-recommends python3-venv
    fi
    [ -x python/.venv/bin/python ] || "$PY" -m venv python/.venv
    PY=python/.venv/bin/python
fi

echo "== python: pip install -e 'python/[test,metaworld,lerobot,rerun]'"
"$PY" -m pip install --quiet --disable-pip-version-check -e 'python/[test,metaworld,lerobot,rerun]'

echo "== python: ruff check"
"$PY" -m ruff check python/
echo "== python: ruff format --check"
"$PY" -m ruff format --check python/

echo "== python: pytest"
"$PY" -m pytest -q python/tests
