#!/usr/bin/env bash
# Runs tools/install_deps.sh only when something the build needs is missing.
set -uo pipefail
missing=()
for pkg in eigen3 urdfdom tinyxml ccd lcm glib-2.0 nlohmann_json libsodium libwebsockets; do
  pkg-config --exists "$pkg" 2>/dev/null || missing+=("pkg-config:$pkg")
done
for header in /usr/include/gtest/gtest.h /usr/include/benchmark/benchmark.h; do
  [ -f "$header" ] || missing+=("$header")
done
python3 -c 'import lcm' >/dev/null 2>&1 || missing+=("python3-module:lcm")
python3 -c 'import matplotlib' >/dev/null 2>&1 || missing+=("python3-module:matplotlib")
for tool in check_urdf lcm-gen javac npm; do
  command -v "$tool" >/dev/null 2>&1 || missing+=("command:$tool")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "suture: missing ${missing[*]}; running make deps"
  exec "$(dirname "$0")/install_deps.sh"
fi
