# The QEMU guest of the hardware-in-the-loop runs (tools/hil.sh, tools/two_hosts.sh): Debian's
# kernel booted under TCG with an initramfs of busybox, the kernel modules, the programs and their
# libraries, and an /init that runs one guest script and sends the guest's /out back over a second
# serial port. Sourced, not run: the caller defines skip() (exit 77 with a reason) and fail().
#
#   . tools/vm.sh
#   vm_kernel "$build/hil/kernel"                    downloads the kernel once; sets VM_KDIR
#   vm_initramfs_begin "$rd"                         busybox and the directory tree
#   vm_add_module "$rd" net/sched/sch_netem.ko ...   modules (kernel/ paths) into /lib/mod, in order
#   vm_add_program "$rd" /bin "$suture" ...          programs with every library ldd names
#   vm_write_init "$rd" <<'BODY' ... BODY            /init: mounts, insmod, BODY, results, poweroff
#   vm_boot "$work" "$rd" "$out"                     packs, boots, unpacks the guest's /out into $out
#
# Everything comes from Debian packages at run time (qemu-system-x86, busybox-static, cpio, the
# linux-image package by apt-get download), kept under the build folder, never committed.

vm_tools_or_skip() {
  local tool
  for tool in qemu-system-x86_64 cpio gzip; do
    command -v "$tool" >/dev/null || skip "$tool is missing (make deps installs qemu-system-x86, cpio)"
  done
  VM_BUSYBOX=$(command -v busybox || true)
  [ -n "$VM_BUSYBOX" ] && file -L "$VM_BUSYBOX" 2>/dev/null | grep -q 'statically linked' ||
    skip "there is no static busybox (Debian package busybox-static)"
}

# Debian's kernel (linux-image-amd64's dependency), downloaded once into KDIR.
vm_kernel() {
  VM_KDIR=$1
  vm_tools_or_skip
  if [ ! -f "$VM_KDIR/vmlinuz" ]; then
    rm -rf "$VM_KDIR" && mkdir -p "$VM_KDIR"
    local pkg
    pkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
    if [ -z "$pkg" ] && [ "$(id -u)" = 0 ]; then
      apt-get update -q >/dev/null 2>&1
      pkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
    fi
    [ -n "$pkg" ] || skip "apt knows no linux-image-amd64 package to boot"
    (cd "$VM_KDIR" && apt-get download "$pkg" >/dev/null 2>&1) || skip "apt-get download $pkg failed"
    dpkg -x "$VM_KDIR"/*.deb "$VM_KDIR/root" || fail "dpkg -x of $pkg failed"
    cp "$VM_KDIR"/root/boot/vmlinuz-* "$VM_KDIR/vmlinuz"
    rm -f "$VM_KDIR"/*.deb
  fi
}

vm_kernel_name() { basename "$(ls "$VM_KDIR"/root/boot/vmlinuz-*)"; }

vm_initramfs_begin() {
  local rd=$1
  rm -rf "$rd" && mkdir -p "$rd"/{bin,sbin,dev,proc,sys,tmp,run,out,lib/mod}
  cp "$VM_BUSYBOX" "$rd/bin/busybox"
  : > "$rd/lib/mod/order"
}

# Modules by their path under the kernel's kernel/ folder, decompressed; /init loads them in the
# order given (the caller lists a module's dependencies before it: the unpacked package has no
# modules.dep). Returns 1 naming the first one the package lacks.
vm_add_module() {
  local rd=$1 mod found name
  shift
  for mod in "$@"; do
    found=$(find "$VM_KDIR/root/lib/modules" -path "*/kernel/$mod*" | head -n 1)
    [ -n "$found" ] || { echo "the kernel package has no $mod"; return 1; }
    name=$(basename "${found%.xz}"); name=${name%.zst}
    case "$found" in
      *.xz) xz -dc "$found" > "$rd/lib/mod/$name" ;;
      *.zst) zstd -dqc "$found" > "$rd/lib/mod/$name" ;;
      *) cp "$found" "$rd/lib/mod/$name" ;;
    esac
    echo "$name" >> "$rd/lib/mod/order"
  done
}

# Programs into DIR (inside the initramfs) with the libraries ldd names, at their own paths.
vm_add_program() {
  local rd=$1 dir=$2 prog lib
  shift 2
  mkdir -p "$rd$dir"
  for prog in "$@"; do
    cp "$prog" "$rd$dir/"
    ldd "$prog" | awk '/=> \//{print $3} /^\t\/lib/{print $1}' | while read -r lib; do
      mkdir -p "$rd$(dirname "$lib")"
      cp -L "$lib" "$rd$lib"
    done
  done
}

# /init: busybox's applets, the pseudo file systems, the modules, then the body read from stdin,
# then the guest's /out over the second serial port and power off.
vm_write_init() {
  local rd=$1
  {
    cat <<'HEAD'
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev; mount -t tmpfs run /run
while read -r m; do insmod /lib/mod/$m || echo "guest: insmod $m failed"; done < /lib/mod/order
ip link set lo up
HEAD
    cat
    cat <<'TAIL'
(cd /out && tar cf - . | gzip | base64) > /dev/ttyS1
echo "guest: done"
poweroff -f
TAIL
  } > "$rd/init"
  chmod +x "$rd/init"
}

# Packs RD, boots it (console in WORK/guest-console.txt) and unpacks the guest's /out into OUT.
# VM_SMP (2) CPUs, VM_MEM_MB (768) of memory, VM_TIMEOUT_S (900).
vm_boot() {
  local work=$1 rd=$2 out=$3 start
  (cd "$rd" && find . | cpio -o -H newc --quiet | gzip -1) > "$work/initrd.gz"
  rm -f "$work/guest-data.txt"
  start=$(date +%s)
  timeout "${VM_TIMEOUT_S:-900}" qemu-system-x86_64 -accel tcg -m "${VM_MEM_MB:-768}" -smp "${VM_SMP:-2}" \
    -display none -no-reboot -monitor none \
    -kernel "$VM_KDIR/vmlinuz" -initrd "$work/initrd.gz" -append "console=ttyS0 quiet panic=-1" \
    -serial stdio -serial "file:$work/guest-data.txt" < /dev/null > "$work/guest-console.txt" 2>&1
  VM_GUEST_S=$(( $(date +%s) - start ))
  [ -s "$work/guest-data.txt" ] || fail "the guest sent no results (console: $work/guest-console.txt)"
  mkdir -p "$out"
  tr -d '\r' < "$work/guest-data.txt" | base64 -d | tar xzf - -C "$out" || fail "cannot unpack the guest's results"
}
