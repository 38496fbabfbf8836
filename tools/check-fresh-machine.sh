#!/usr/bin/env bash
# Runs the README's two set-up commands on a fresh Debian 12 (bookworm, minbase) in a chroot,
# from a clean clone of this repository's HEAD: nothing installed by hand, only what
# tools/install-deps.sh installs. Needs root, debootstrap and a Debian mirror; takes 30-60 minutes
# on 2 cores (package downloads, two builds). Not part of CI (CI's machine is not fresh).
#   bash tools/check-fresh-machine.sh [ROOT_DIR]      (default /tmp/topoplan-fresh)
# Logs: ROOT_DIR.demo.log and ROOT_DIR.tests.log; exit status 0 only if both commands succeed.
set -uo pipefail
cd "$(dirname "$0")/.."
root=${1:-/tmp/topoplan-fresh}
command -v debootstrap >/dev/null || { echo "check-fresh-machine: needs debootstrap (apt-get install debootstrap)" >&2; exit 2; }
if [ ! -x "$root/bin/bash" ]; then
  debootstrap --variant=minbase bookworm "$root" http://deb.debian.org/debian || exit 1
fi
rm -rf "$root/root/topoplan"
git clone -q "$(pwd)" "$root/root/topoplan" || exit 1
mount -t proc proc "$root/proc"
mount --bind /dev "$root/dev"
trap 'umount "$root/dev" "$root/proc"' EXIT
chroot "$root" /bin/bash -c 'cd /root/topoplan && apt-get update -q && bash tools/demo.sh' >"$root.demo.log" 2>&1
demo=$?
chroot "$root" /bin/bash -c 'cd /root/topoplan && bash tools/run-tests.sh' >"$root.tests.log" 2>&1
tests=$?
echo "check-fresh-machine: tools/demo.sh exit $demo ($root.demo.log), tools/run-tests.sh exit $tests ($root.tests.log)"
[ $demo -eq 0 ] && [ $tests -eq 0 ]
