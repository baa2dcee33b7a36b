#!/usr/bin/env bash
# Hardware in the loop on vcan (docs/can.md): the controller and the drive emulator on a real
# SocketCAN bus, each scenario compared with the simulated HAL, each bus fault checked to end
# safe within one period, the candump capture decoded with the DBC by cantools.
#
#   tools/hil.sh [BUILD]            (make hil)
#   HIL_CASES="telemanipulation fault_emcy" tools/hil.sh   only those cases (test/hil/run_cases.sh)
#
# Where the running kernel has CAN (a controller box, a stock distribution kernel) the cases run
# here on vcan0/vcan1 (created with modprobe vcan / ip link when missing, which needs root).
# Otherwise Debian's kernel boots under QEMU (TCG) with an initramfs of busybox, the CAN modules,
# the programs and their libraries; the results come back over a second serial port (the guest's
# machinery is tools/vm.sh, shared with tools/two_hosts.sh). Everything the VM needs comes from
# Debian packages at run time, kept under BUILD/hil, never committed.
#
# Exit 0: every check passed; 77: skipped (a tool is missing; the reason is printed); else 1.
# The last line is "HIL: N passed, N failed" (or "HIL skipped: why").
set -uo pipefail
build=${1:-build}
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
work=$build/hil
suture=$build/bin/suture
controller=$build/hil/hil_controller
config=config/hil_can.json
dbc=config/can/suture.dbc
fd_config=config/hil_canfd.json   # the CAN FD cases (run_cases.sh finds it beside $config)
fd_dbc=config/can/suture_fd.dbc

skip() { echo "HIL skipped: $*"; exit 77; }
fail() { echo "hil: $*"; echo "HIL: 0 passed, 1 failed"; exit 1; }

[ -x "$suture" ] && [ -x "$controller" ] || fail "build $suture and $controller first (make hil)"
python3 -c 'import cantools' 2>/dev/null || skip "python3 has no cantools module (make deps installs it)"
command -v candump >/dev/null || skip "candump missing (Debian package can-utils)"

# The committed DBCs are the generator's output for the shipped configurations.
for pair in "$config:$dbc" "$fd_config:$fd_dbc"; do
  c=${pair%%:*} d=${pair#*:}
  if ! python3 test/hil/gen_dbc.py "$c" | cmp -s - "$d"; then
    fail "$d is out of date with $c: python3 test/hil/gen_dbc.py $c $d"
  fi
done

rm -rf "$work/out" "$work/ref"
mkdir -p "$work/out" "$work/ref"

# The reference: each scenario on the simulated HAL, in this process's kernel.
for scenario in telemanipulation stitch; do
  "$controller" --config "$config" --backend sim --scenario "$scenario" --log "$work/ref/$scenario.csv" \
    > "$work/ref/$scenario.out" 2>&1 || fail "reference run of $scenario on the simulated HAL failed: $(cat "$work/ref/$scenario.out")"
done
"$controller" --config "$fd_config" --backend sim --scenario telemanipulation --log "$work/ref/fd_telemanipulation.csv" \
  > "$work/ref/fd_telemanipulation.out" 2>&1 || fail "reference run of the CAN FD configuration failed: $(cat "$work/ref/fd_telemanipulation.out")"

kernel_has_can() { python3 -c 'import socket; socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW)' 2>/dev/null; }

if kernel_has_can; then
  for dev in vcan0 vcan1; do
    if ! ip link show "$dev" >/dev/null 2>&1; then
      modprobe vcan 2>/dev/null
      ip link add dev "$dev" type vcan 2>/dev/null || skip "no $dev and cannot create it (as root: modprobe vcan; ip link add dev $dev type vcan; ip link set $dev up)"
    fi
    # MTU 72 carries CAN FD frames (the fd_ cases); classic sockets on it see the classic frames.
    ip link set "$dev" down 2>/dev/null; ip link set "$dev" mtu 72 2>/dev/null; ip link set "$dev" up 2>/dev/null
  done
  echo "hil: this kernel has CAN: running on vcan0/vcan1 here"
  test/hil/run_cases.sh "$suture" "$controller" "$config" "$work/out" ${HIL_CASES:-}
else
  . tools/vm.sh
  vm_kernel "$work/kernel"
  # The initramfs: busybox, the CAN modules, the programs with their libraries, the configuration.
  rd=$work/initramfs
  vm_initramfs_begin "$rd"
  for mod in net/can/can.ko drivers/net/can/dev/can-dev.ko net/can/can-raw.ko; do
    vm_add_module "$rd" "$mod" >/dev/null   # built in where the package lacks it
  done
  why=$(vm_add_module "$rd" drivers/net/can/vcan.ko) || fail "$why"
  vm_add_program "$rd" /bin "$suture" "$controller" "$(command -v candump)" "$(command -v cansend)"
  mkdir -p "$rd/hil/config/urdf"
  cp "$config" "$fd_config" "$rd/hil/config/"
  cp config/urdf/*.urdf "$rd/hil/config/urdf/"
  cp test/hil/run_cases.sh "$rd/hil/"
  vm_write_init "$rd" <<INIT
for d in vcan0 vcan1; do ip link add dev \$d type vcan && ip link set \$d mtu 72 && ip link set \$d up; done
echo "hil-guest: vcan up (MTU \$(cat /sys/class/net/vcan0/mtu)), running the cases"
/hil/run_cases.sh /bin/suture /bin/hil_controller /hil/config/hil_can.json /out ${HIL_CASES:-}
INIT
  echo "hil: booting $(vm_kernel_name) under qemu (TCG)"
  VM_SMP=${HIL_SMP:-2} vm_boot "$work" "$rd" "$work/out"
  grep -E '^(hil|guest)' "$work/guest-console.txt"
  echo "hil: guest ran $VM_GUEST_S s"
fi
python3 test/hil/check_hil.py "$work/out" "$work/ref" "$dbc" "$config" "$fd_dbc" "$fd_config"
