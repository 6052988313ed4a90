#!/usr/bin/env bash
# Builds the Fast DDS test peer (tests/fastdds/peer.cpp) into OUT (default
# target/fastdds-peer): the IDL's types by fastddsgen, then g++ against
# Debian's libfastrtps-dev 2.9 and libfastcdr-dev. Does nothing when the
# binary is newer than its sources. Needs: fastddsgen, libfastrtps-dev,
# libfastcdr-dev, g++.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-$here/../../target/fastdds-peer}"
bin="$out/fastdds-peer"
if [ -x "$bin" ] && [ "$bin" -nt "$here/peer.cpp" ] && [ "$bin" -nt "$here/ros2.idl" ] && [ "$bin" -nt "$0" ]; then
  exit 0
fi
mkdir -p "$out/gen"
fastddsgen -replace -d "$out/gen" "$here/ros2.idl" >"$out/fastddsgen.log"
g++ -std=c++17 -O1 -o "$bin.tmp" -I"$out/gen" "$here/peer.cpp" \
  "$out/gen/ros2.cxx" "$out/gen/ros2PubSubTypes.cxx" -lfastrtps -lfastcdr -lpthread
mv "$bin.tmp" "$bin"
