"""The two guest init scripts (busybox ``sh``), baked into the initramfs.

Their text is part of the initramfs cache key, so editing either one rebuilds the initramfs.

Protocol with the harness (virtio-serial ports, see ``guest.py``):

- ``vcan-guest.ctl``: one line per event: ``READY <uptime>``, ``EXIT <rc> <uptime>`` or ``FAIL <message>``.
- ``vcan-guest.out`` / ``vcan-guest.err``: the command's stdout / stderr, byte for byte.
- The kernel console (ttyS0) goes to ``<out>/vcan-guest-console.log`` on the host, never into the streams.

Per-run input comes from the read-only 9p share ``job`` (written by the harness):

- ``mounts``: lines ``tmpfs <mode> <path>``, ``overlay <mode> <path>`` (host dir as lower, tmpfs upper)
  or ``9p <tag> <path>``, mounted in this order below the new root.
- ``ifaces``: lines ``<name> <mtu>``: vcan interfaces to create.
- ``job.sh``: cd + ``/usr/bin/env -i ... CMD ARGS`` (arguments quoted by the harness with ``shlex.quote``).
"""

from __future__ import annotations

STAGE1_INIT = r"""#!/bin/busybox sh
# vcan-guest stage 1 (initramfs): load modules, mount the 9p shares, switch_root into the host root.
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev 2>/dev/null
CTL=/dev/virtio-ports/vcan-guest.ctl
die() {
    echo "vcan-guest-init: FATAL: $*" >/dev/console
    [ -e "$CTL" ] && echo "FAIL $*" >"$CTL"
    sync; poweroff -f; sleep 5; exit 1
}
while read -r m; do
    insmod "/lib/modules/$m.ko" || die "insmod $m failed"
done </modules.order
# udev's /dev/virtio-ports/<name> links, by hand; ports show up shortly after virtio_console loads
mkdir -p /dev/virtio-ports
n=0
while [ ! -e "$CTL" ]; do
    for p in /sys/class/virtio-ports/*; do
        [ -r "$p/name" ] && ln -sf "../${p##*/}" "/dev/virtio-ports/$(cat "$p/name")"
    done
    [ -e "$CTL" ] && break
    n=$((n + 1))
    [ "$n" -gt 100 ] && die "no virtio-serial port vcan-guest.ctl"
    usleep 50000
done
for p in /sys/class/virtio-ports/*; do
    [ -r "$p/name" ] && ln -sf "../${p##*/}" "/dev/virtio-ports/$(cat "$p/name")"
done
O=trans=virtio,version=9p2000.L,msize=262144
mount -t 9p -o "$O,ro,cache=loose" host /newroot || die "cannot mount the host root over 9p"
mount -t 9p -o "$O,ro" job /job || die "cannot mount the job share"
mkdir -p /ovl
mount -t tmpfs -o mode=0755 tmpfs /ovl || die "cannot mount the overlay tmpfs"
n=0
while read -r kind arg path; do
    case "$kind" in
        tmpfs) mkdir -p "/newroot$path" 2>/dev/null
               mount -t tmpfs -o "mode=$arg" tmpfs "/newroot$path" || die "cannot mount tmpfs on $path" ;;
        overlay)
            # the host's files stay visible, writes land in guest RAM; a plain tmpfs if overlay fails
            n=$((n + 1))
            mkdir -p "/ovl/$n/upper" "/ovl/$n/work"
            chmod "$arg" "/ovl/$n/upper"
            mount -t overlay -o "lowerdir=/newroot$path,upperdir=/ovl/$n/upper,workdir=/ovl/$n/work" \
                overlay "/newroot$path" 2>/dev/null || {
                echo "vcan-guest-init: overlay on $path failed, using an empty tmpfs" >/dev/console
                mount -t tmpfs -o "mode=$arg" tmpfs "/newroot$path" || die "cannot mount tmpfs on $path"
            } ;;
        9p)    mkdir -p "/newroot$path" 2>/dev/null
               mount -t 9p -o "$O,rw" "$arg" "/newroot$path" || die "cannot mount share $arg on $path" ;;
    esac
done </job/mounts
mkdir -p /newroot/run/vcan-guest/job || die "/run is not writable in the guest"
cp /bin/busybox /stage2 /newroot/run/vcan-guest/ || die "cannot copy busybox to /run"
mount --move /job /newroot/run/vcan-guest/job
mount --move /dev /newroot/dev
mount --move /proc /newroot/proc
mount --move /sys /newroot/sys
exec switch_root /newroot /run/vcan-guest/busybox sh /run/vcan-guest/stage2
"""

STAGE2_INIT = r"""# vcan-guest stage 2: PID 1 in the host root. Create vcan0, run the job, report, power off.
B=/run/vcan-guest/busybox
J=/run/vcan-guest/job
P=/dev/virtio-ports
CTL=$P/vcan-guest.ctl
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
die() { echo "FAIL $*" >"$CTL"; "$B" sync; "$B" poweroff -f; "$B" sleep 5; exit 1; }
"$B" hostname vcan-guest
"$B" mkdir -p /dev/pts /dev/shm
"$B" mount -t devpts devpts /dev/pts 2>/dev/null
"$B" mount -t tmpfs -o mode=1777 tmpfs /dev/shm 2>/dev/null
[ -e /dev/fd ] || "$B" ln -s /proc/self/fd /dev/fd
# busybox is built with standalone applets: name the host's iproute2 by path, else use busybox ip
IP="$B ip"
for c in /usr/sbin/ip /sbin/ip /usr/bin/ip /bin/ip; do [ -x "$c" ] && IP=$c && break; done
$IP link set lo up
while read -r name mtu; do
    [ -n "$name" ] || continue
    $IP link add dev "$name" type vcan || die "ip link add dev $name type vcan failed"
    $IP link set dev "$name" mtu "$mtu" || die "ip link set dev $name mtu $mtu failed"
    $IP link set up "$name" || die "ip link set up $name failed"
done <"$J/ifaces"
echo "READY $("$B" cut -d' ' -f1 /proc/uptime)" >"$CTL"
"$B" sh "$J/job.sh" </dev/null >"$P/vcan-guest.out" 2>"$P/vcan-guest.err"
rc=$?
"$B" sync
echo "EXIT $rc $("$B" cut -d' ' -f1 /proc/uptime)" >"$CTL"
"$B" poweroff -f
"$B" sleep 5
"""
