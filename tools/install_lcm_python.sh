#!/usr/bin/env bash
# Installs PyPI's `lcm` (the Python module, lcm-logger/lcm-spy and their jars) for the python3 on
# PATH (or $PYTHON). The generated Python message types (build/gen/python) need only the module;
# test_lcm_messages uses it for the Python <-> C interop test (LCM event logs) and tools/spy.sh
# prefers its lcm-spy, which runs on JDK 17 where Debian's 1.3.1 script does not.
#
# Idempotent: does nothing when `import lcm` already works. Exit 0 on success, 1 if the module
# still cannot be imported afterwards (no network, no pip): callers then skip with that reason.
set -uo pipefail
python=${PYTHON:-python3}
if ! command -v "$python" >/dev/null 2>&1; then
  echo "install_lcm_python: no $python on PATH" >&2
  exit 1
fi
if "$python" -c 'import lcm' >/dev/null 2>&1; then
  echo "install_lcm_python: lcm already importable by $(command -v "$python")"
  exit 0
fi
echo "install_lcm_python: $python -m pip install lcm"
"$python" -m pip install --quiet --disable-pip-version-check lcm || true
# pyenv keeps console scripts behind shims that must be refreshed to appear on PATH.
if command -v pyenv >/dev/null 2>&1; then pyenv rehash >/dev/null 2>&1 || true; fi
if "$python" -c 'import lcm' >/dev/null 2>&1; then
  echo "install_lcm_python: lcm $("$python" -c 'import importlib.metadata as m; print(m.version("lcm"))' 2>/dev/null) installed for $(command -v "$python")"
  exit 0
fi
echo "install_lcm_python: could not install the lcm module for $python (is PyPI reachable?)" >&2
exit 1
