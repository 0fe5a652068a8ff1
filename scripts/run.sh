#!/usr/bin/env bash
# Install what is missing, build, and launch the workstation on the simulated rig.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
BUILD_DIR="${BUILD_DIR:-build}"
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$BUILD_DIR" --target palpation-workstation palpation -j"$(nproc)"
exec "$BUILD_DIR/app/palpation-workstation" "$@"
