#!/usr/bin/env bash
# matplotlib for the Python on PATH (the one that has PyPI's lcm, see install_lcm_python.sh):
# tools/plot_log.py draws the study's figures with it. Debian's python3-matplotlib serves
# /usr/bin/python3; a pyenv or venv Python needs its own from PyPI.
set -uo pipefail
python=${PYTHON:-python3}
if "$python" -c 'import matplotlib' >/dev/null 2>&1; then
  exit 0
fi
echo "install_plot_deps: $python -m pip install matplotlib"
if ! out=$("$python" -m pip install --quiet --disable-pip-version-check --no-input matplotlib 2>&1); then
  # A distribution's own interpreter refuses pip installs (PEP 668) unless told otherwise.
  if grep -q externally-managed <<<"$out"; then
    "$python" -m pip install --quiet --disable-pip-version-check --no-input --break-system-packages matplotlib || true
  fi
fi
if command -v pyenv >/dev/null 2>&1; then pyenv rehash >/dev/null 2>&1 || true; fi
if "$python" -c 'import matplotlib' >/dev/null 2>&1; then exit 0; fi
echo "install_plot_deps: could not install matplotlib for $python (is PyPI reachable?)" >&2
exit 1
