# Sourced by scripts/demo and scripts/test: make sure .venv/ exists at the repo root and holds
# requirements.txt plus this package (editable). Re-installs only when requirements.txt or
# setup.py changed since the last install.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$REPO/.venv"
PY="${PYTHON:-python3}"
STAMP="$VENV/.vortex-installed"
want="$(cat "$REPO/requirements.txt" "$REPO/setup.py" | sha256sum | cut -d' ' -f1)"
# The installer: uv (a pip-compatible installer), put into the venv by the system's pip once;
# it installs requirements.txt in about a third of pip's time.
UV_VERSION=0.13.15
if [ ! -x "$VENV/bin/python" ]; then
  echo "creating $VENV" >&2
  # (no pip in the venv: uv installs into it; ensurepip alone took 8 s)
  "$PY" -m venv --without-pip "$VENV"
fi
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$want" ]; then
  echo "installing requirements.txt and the package into $VENV (once)" >&2
  if [ ! -x "$VENV/bin/uv" ]; then
    # (a pip configuration may name local package folders that do not exist; pip's
    # "Location ... is ignored" warnings about them are noise and filtered out)
    "$PY" -m pip --python "$VENV/bin/python" install -q --disable-pip-version-check \
      "uv==$UV_VERSION" 2> >(grep -v "^WARNING: Location" >&2)
  fi
  # (the system's certificate store, as pip uses it; bytecode compiled on every core, so that
  # none of the hundreds of processes the tests start compiles a module again)
  export UV_NATIVE_TLS=1
  "$VENV/bin/uv" pip install -q --python "$VENV/bin/python" --compile-bytecode \
    -r "$REPO/requirements.txt"
  "$VENV/bin/uv" pip install -q --python "$VENV/bin/python" --no-deps -e "$REPO"
  echo "$want" > "$STAMP"
fi
export PATH="$VENV/bin:$PATH"
# Every ROS process started from here stays on loopback. The domain: vortex-sil takes a free one
# and locks it (scripts/demo, so that two runs at once do not hear each other); scripts/test
# gives its processes one of their own.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export MPLBACKEND=Agg
cd "$REPO"
