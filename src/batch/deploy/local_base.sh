#!/bin/sh
# Makes IMAGE, a stand-in for the Dockerfiles' default base
# (gcr.io/distroless/cc-debian12) where no public registry is reachable,
# from Debian's own packages: glibc and libgcc_s (all the exobench binary
# links), /etc/passwd and /etc/group with root and nonroot (65532), an
# empty /tmp, and nothing else: no shell, no package manager.
# Run as root (docker, apt-get); CI runs it before the tests.
#   sh src/batch/deploy/local_base.sh exobench-base:bookworm
set -eu
image=${1:?usage: local_base.sh IMAGE}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
# apt's download user cannot write here; it downloads as root instead.
if ! apt-get download libc6 libgcc-s1 >apt.log 2>&1; then
  apt-get update -qq && apt-get download libc6 libgcc-s1 >apt.log 2>&1
fi
mkdir rootfs
for deb in ./*.deb; do dpkg-deb -x "$deb" rootfs; done
rm -rf rootfs/usr/share/doc rootfs/usr/share/lintian rootfs/usr/share/locale
mkdir -p rootfs/etc rootfs/tmp
chmod 1777 rootfs/tmp
printf 'root:x:0:0:root:/root:/sbin/nologin\nnonroot:x:65532:65532:nonroot:/home/nonroot:/sbin/nologin\n' >rootfs/etc/passwd
printf 'root:x:0:\nnonroot:x:65532:\n' >rootfs/etc/group
tar -C rootfs --numeric-owner --owner=0 --group=0 -c . |
  docker import --message "libc6 $(dpkg-deb -f libc6_*.deb Version) and libgcc-s1 from Debian" - "$image" >/dev/null
echo "$image"
