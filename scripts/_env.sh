# Sourced by scripts/demo and scripts/test: make sure .venv/ exists at the repo root and holds
# requirements.txt plus this package (editable). Re-installs only when requirements.txt or
# setup.py changed since the last install.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$REPO/.venv"
PY="${PYTHON:-python3}"
STAMP="$VENV/.vortex-installed"
want="$(cat "$REPO/requirements.txt" "$REPO/setup.py" | sha256sum | cut -d' ' -f1)"
if [ ! -x "$VENV/bin/python" ]; then
  echo "creating $VENV" >&2
  "$PY" -m venv "$VENV"
fi
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$want" ]; then
  echo "installing requirements.txt and the package into $VENV (once)" >&2
  # (a pip configuration may name local package folders that do not exist; pip's
  # "Location ... is ignored" warnings about them are noise and filtered out)
  # (pip compiles every module it installs in one process; compileall does the same on all
  # cores, about 10 s less of the two-core machine's install)
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-compile \
    -r "$REPO/requirements.txt" 2> >(grep -v "^WARNING: Location" >&2)
  # (like pip, a module that does not compile is left for Python to report if it is imported)
  site="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
  "$VENV/bin/python" -m compileall -q -j 0 "$site" > /dev/null || true
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps -e "$REPO" \
    2> >(grep -v "^WARNING: Location" >&2)
  echo "$want" > "$STAMP"
fi
export PATH="$VENV/bin:$PATH"
# Every ROS process started from here stays on loopback. The domain: vortex-sil takes a free one
# and locks it (scripts/demo, so that two runs at once do not hear each other); scripts/test
# gives its processes one of their own.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export MPLBACKEND=Agg
cd "$REPO"
