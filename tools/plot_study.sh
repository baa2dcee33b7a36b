#!/usr/bin/env bash
# The study's plots from its LCM log (tools/plot_log.py), when Python has matplotlib and lcm;
# otherwise says how to get them and leaves the study's results as they are.
set -uo pipefail
dir=${1:-out/study}
here=$(cd "$(dirname "$0")" && pwd)
python=${PYTHON:-python3}
if ! "$python" -c 'import matplotlib, lcm' >/dev/null 2>&1; then
  "$here/install_plot_deps.sh" >/dev/null 2>&1 || true
fi
if ! "$python" -c 'import matplotlib, lcm' >/dev/null 2>&1; then
  echo "plots skipped: $python cannot import matplotlib and lcm (tools/install_lcm_python.sh and tools/install_plot_deps.sh install them)" >&2
  exit 0
fi
exec "$python" "$here/plot_log.py" "$dir/study.lcmlog" --out "$dir"
