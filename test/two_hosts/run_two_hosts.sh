#!/bin/sh
# The two-hosts run inside the QEMU guest (tools/two_hosts.sh writes /init to call this; POSIX sh,
# the guest has busybox plus iproute2's ip and tc and coreutils' date in /sbin):
#
#   run_two_hosts.sh SUTURE CONFIG OPERATOR_SCRIPT OUT_DIR
#
# Two network namespaces, "master" (10.18.0.1) and "slave" (10.18.0.2), joined by a veth pair;
# in each the loopback up with multicast on and the multicast route 224.0.0.0/4 through the veth
# end (docs/lcm.md, two hosts), so LCM's udpm with ttl=1 crosses the link. `suture slave` runs in
# "slave", `suture master` with the operator script in "master", each recording the bus (--log).
# The link is then changed by netem on both veth ends: a schedule in seconds after the master's
# first MTMR/state reached the slave (the anchor), and after the two outages waits for what the
# slave reports in its log ("slaves hold", "hold released"), so that the outages fit the operator
# script's resets (tools/two_hosts.sh: master HAL time, which under TCG falls behind the wall clock
# but never runs ahead of it). Every change is written to OUT_DIR/phases.txt as
# "<CLOCK_REALTIME s before> <after> <phase> <netem arguments or ->" for test/two_hosts/check_two_hosts.py.
suture=$1; config=$2; script=$3; out=$4
IP=/sbin/ip TC=/sbin/tc DATE=/sbin/date
url="udpm://239.255.76.67:7667?ttl=1"
mkdir -p "$out"
: > "$out/phases.txt"

now() { $DATE +%s.%N; }
# A change of the link: netem ARGS (or - for none) on both ends, written to phases.txt with the
# times before the first end changed and after the second one did.
change() {
  before=$(now); netem "$2"
  echo "$before $(now) $1 $2" >> "$out/phases.txt"
  echo "two-hosts-guest: $1 ($2) at uptime $(cut -d" " -f1 /proc/uptime) s"
}
phase() { t=$(now); echo "$t $t $1 -" >> "$out/phases.txt"; echo "two-hosts-guest: $1 at uptime $(cut -d" " -f1 /proc/uptime) s"; }
# Sleeps until SECONDS after the anchor (the first MTMR/state in the slave's log).
at() { sleep "$(awk -v a="$anchor" -v t="$1" -v n="$(now)" 'BEGIN { d = a + t - n; printf "%.3f", (d > 0 ? d : 0) }')"; }
# netem on both ends (each end shapes what it sends: master -> slave and slave -> master).
netem() {
  for side in master slave; do
    if [ "$1" = "-" ]; then
      $IP netns exec $side $TC qdisc del dev veth-$side root 2>/dev/null
    else
      $IP netns exec $side $TC qdisc replace dev veth-$side root netem $1 || echo "two-hosts-guest: tc netem $1 failed on $side"
    fi
  done
}

$IP netns add master && $IP netns add slave || { echo "two-hosts-guest: ip netns add failed"; exit 1; }
$IP link add veth-master type veth peer name veth-slave || { echo "two-hosts-guest: no veth"; exit 1; }
n=1
for side in master slave; do
  $IP link set veth-$side netns $side
  $IP netns exec $side $IP addr add 10.18.0.$n/24 dev veth-$side
  $IP netns exec $side $IP link set veth-$side up
  $IP netns exec $side $IP link set lo up
  $IP netns exec $side $IP link set lo multicast on
  $IP netns exec $side $IP route add 224.0.0.0/4 dev veth-$side
  n=$((n + 1))
done
$IP netns exec master ping -c 1 -W 2 10.18.0.2 > "$out/ping.txt" 2>&1 || echo "two-hosts-guest: ping across the veth failed"
echo "two-hosts-guest: namespaces master/slave joined by veth ($(grep -o 'time=[0-9.]* ms' "$out/ping.txt"))"

$IP netns exec slave "$suture" slave --config "$config" --lcm-url "$url" --duration 300 --log "$out/slave.lcmlog" \
  > "$out/slave.out" 2>&1 &
slave=$!
sleep 1
$IP netns exec master "$suture" master --config "$config" --lcm-url "$url" --duration 26.5 --script "$script" \
  --log "$out/master.lcmlog" > "$out/master.out" 2>&1 &
master=$!
i=0
while ! grep -q 'MTMR/state' "$out/slave.lcmlog" 2>/dev/null && [ $i -lt 300 ]; do sleep 0.1; i=$((i + 1)); done
anchor=$(now)
phase start

# The slave log's size now, and whether TEXT is in what was appended after SIZE (fault_t texts are
# plain bytes in it; only the new bytes are read: grepping the whole log under TCG takes seconds).
size() { wc -c < "$out/slave.lcmlog"; }
# Waits until TEXT appears after SIZE (at most 30 s of the clock); 1 when it did not.
await() {
  deadline=$(awk -v n="$(now)" 'BEGIN { printf "%.0f", n + 30 }')
  until tail -c +"$(($2 + 1))" "$out/slave.lcmlog" | grep -q "$1"; do
    sleep 0.2
    [ "$($DATE +%s)" -lt "$deadline" ] || { echo "two-hosts-guest: no new '$1' in the slave's log after 30 s"; return 1; }
  done
}
jitter="delay 20ms 10ms distribution normal loss 5%"
at 5; change jitter "$jitter"
at 9
mark=$(size); change delay_past_limit "delay 2000ms"
await 'slaves hold' "$mark" && sleep 1.5
mark=$(size); change link_back_1 -      # the operator's reset at HAL time 16.0
await 'hold released' "$mark"
mark=$(size); change loss_all "loss 100%"
await 'slaves hold' "$mark" && sleep 1.5
change link_back_2 -                    # the reset at 23.0, coag and a move after
wait $master
echo $? > "$out/master.rc"
kill -TERM $slave
wait $slave
echo $? > "$out/slave.rc"
phase end
echo "two-hosts-guest: master exit $(cat "$out/master.rc"), slave exit $(cat "$out/slave.rc")"
