#!/bin/sh
# Installs the EUROBENCH entry points into DIR: run_pi, and one link
# run_<id> to it per PI definition in DEFINITIONS (default pi_definitions).
# The Dockerfile runs this; so does the test that executes tests/test_plan.xml.
set -eu
dir=$1
defs=${2:-pi_definitions}
here=$(dirname "$0")
mkdir -p "$dir"
cp "$here/run_pi" "$dir/run_pi"
chmod 755 "$dir/run_pi"
for f in "$defs"/*.yaml; do
  id=$(basename "$f" .yaml)
  ln -sf run_pi "$dir/run_$id"
done
