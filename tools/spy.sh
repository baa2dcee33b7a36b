#!/usr/bin/env bash
# Starts lcm-spy with the project's message types on its CLASSPATH, so it decodes every
# suture_msgs channel (without the jar it shows "Found 0 LCM types" and raw bytes).
#
#   tools/spy.sh [--jar PATH] [--url URL] [--build DIR] [--check]
#   make spy [LCM_URL=udpm://239.255.76.67:7667?ttl=0]
#
# --jar    the types jar (default BUILD/lcm/suture_msgs.jar; built with `make msgs-jar` if missing)
# --url    the LCM URL to listen on (default: $LCM_DEFAULT_URL, else LCM's default)
# --check  do not start the GUI: check that the jar, Java and an lcm-spy that runs here exist and
#          that the Spy class and every message class load, print the command, exit 0 / 1
#
# Which lcm-spy: Debian's (liblcm-java 1.3.1) script passes -Xincgc, an option JDK 9+ removed,
# and needs libjchart2d-java, so it does not start on the JDK 17 installed here. PyPI's `lcm`
# (tools/install_lcm_python.sh) ships a lcm-spy with its jars that does; it is used first.
# Failing that, Debian's jars are started directly without -Xincgc when jchart2d is installed.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD:-build}
jar=""
url=${LCM_DEFAULT_URL:-}
check=0
while [ $# -gt 0 ]; do
  case "$1" in
    --jar) jar=$2; shift 2 ;;
    --url) url=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --check) check=1; shift ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "spy.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$jar" ] || jar="$root/$build/lcm/suture_msgs.jar"
case "$jar" in /*) ;; *) jar="$(pwd)/$jar" ;; esac
if [ ! -f "$jar" ]; then
  echo "spy.sh: $jar missing, building it"
  make -C "$root" --no-print-directory BUILD="$build" msgs-jar
fi

if ! command -v java >/dev/null 2>&1; then
  echo "spy.sh: no java on PATH (apt-get install default-jdk)" >&2
  exit 1
fi

# 1. PyPI's lcm-spy, found through the module (its console script may not be on PATH).
spy=""
classpath=""
python=${PYTHON:-python3}
if command -v "$python" >/dev/null 2>&1; then
  bindir=$("$python" -c 'import lcm, os; print(os.path.realpath(lcm.LCM_BIN_DIR))' 2>/dev/null || true)
  if [ -n "$bindir" ] && [ -x "$bindir/lcm-spy" ]; then
    spy="$bindir/lcm-spy"
    javadir=$(cd "$bindir/../share/java" 2>/dev/null && pwd || true)
    classpath="$javadir/lcm.jar:$javadir/jchart2d-3.2.2.jar:$javadir/xmlgraphics-commons-1.3.1.jar:$javadir/jide-oss-2.9.7.jar"
  fi
fi
# 2. Debian's jars, started without the script's -Xincgc.
debian_direct=0
if [ -z "$spy" ]; then
  chart=$(ls /usr/share/java/jchart2d*.jar 2>/dev/null | head -n1 || true)
  if [ -f /usr/share/java/lcm.jar ] && [ -n "$chart" ]; then
    debian_direct=1
    classpath="/usr/share/java/lcm.jar:$chart"
  else
    cat >&2 <<EOF
spy.sh: no lcm-spy that runs on this Java. Either
    tools/install_lcm_python.sh                 (PyPI's lcm, its lcm-spy runs on JDK 17), or
    apt-get install liblcm-java libjchart2d-java (Debian's jars, started here without -Xincgc)
EOF
    exit 1
  fi
fi

url_arg=()
[ -n "$url" ] && url_arg=("--lcm-url=$url")
if [ "$debian_direct" -eq 1 ]; then
  cmd=(java -server -Djava.net.preferIPv4Stack=true -Xmx128m -Xms64m -ea -cp "$classpath:$jar" lcm.spy.Spy "${url_arg[@]}")
else
  cmd=(env "CLASSPATH=$jar${CLASSPATH:+:$CLASSPATH}" "$spy" "${url_arg[@]}")
fi

if [ "$check" -eq 1 ]; then
  classes=$(cd "$root" && ls msgs/*.lcm | sed 's|msgs/\(.*\)\.lcm|suture_msgs.\1_t|')
  if ! command -v javap >/dev/null 2>&1; then
    echo "spy.sh: javap missing (a JDK, not only a JRE, is needed to check)" >&2
    exit 1
  fi
  # shellcheck disable=SC2086
  if ! javap -cp "$classpath:$jar" lcm.spy.Spy $classes >/dev/null; then
    echo "spy.sh: classes do not load from $classpath:$jar" >&2
    exit 1
  fi
  echo "spy.sh: ok: lcm-spy and $(echo $classes | wc -w) message types load; would run:"
  printf '  %q' "${cmd[@]}"
  echo
  exit 0
fi

if [ -z "${DISPLAY:-}" ] && [ -z "${WAYLAND_DISPLAY:-}" ]; then
  echo "spy.sh: no DISPLAY: lcm-spy is a GUI. Use ssh -X, or xvfb-run (apt-get install xvfb);" >&2
  echo "        to record headless: lcm-logger --lcm-url=URL FILE, then read FILE with the Python types." >&2
fi
echo "spy.sh: ${cmd[*]}"
exec "${cmd[@]}"
