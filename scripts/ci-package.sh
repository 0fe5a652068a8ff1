#!/usr/bin/env bash
# The Debian package, as a user gets it: built with cpack from an existing build folder
# (BUILD_DIR, default build), unpacked into a fresh prefix (dpkg -x, outside the repository),
# then the installed programs run from a temporary folder with the source tree out of reach
# (a private mount namespace covers the repository with an empty tmpfs, so a path baked in at
# build time cannot be read; where unshare is not permitted the resolved paths are checked
# instead): palpation --help, simulate + analyze, live (the default calibration), and the
# workstation offscreen for a few seconds. Called by scripts/test.sh; runs on its own too.
set -euo pipefail
cd "$(dirname "$0")/.."
SRC="$(pwd -P)"
BUILD_DIR="${BUILD_DIR:-build}"
export QT_QPA_PLATFORM=offscreen
unset PALPATION_DATA_DIR  # the programs must find their data by themselves
if [ -n "${PACKAGE_TEST_DATA_DIR:-}" ]; then export PALPATION_DATA_DIR="$PACKAGE_TEST_DATA_DIR"; fi  # (to see the test fail)

rm -rf "$BUILD_DIR/package"
(cd "$BUILD_DIR" && cpack -G DEB >cpack.log 2>&1) || { cat "$BUILD_DIR/cpack.log" >&2; exit 1; }
DEB="$(ls "$BUILD_DIR"/package/palpation_*.deb)"
DEPENDS="$(dpkg-deb -f "$DEB" Depends)"
echo "package: $(basename "$DEB") ($(du -k "$DEB" | cut -f1) kB), Depends: $DEPENDS"
for need in libqt5widgets5 libopencv-core libyaml-cpp; do
  case "$DEPENDS" in *"$need"*) ;; *) echo "package: Depends lacks $need" >&2; exit 1 ;; esac
done

WORK="$(mktemp -d /tmp/palpation-package.XXXXXX)"
trap 'rm -rf "$WORK"' EXIT
dpkg -x "$DEB" "$WORK/root"
mkdir -p "$WORK/cwd"
# Every Depends is installed here (dpkg checks them without installing anything; needs root).
if [ "$(id -u)" -eq 0 ]; then dpkg --dry-run -i "$DEB" >/dev/null; fi

smoke() {
  set -eEuo pipefail
  trap 'echo "package: smoke step failed: $BASH_COMMAND" >&2' ERR
  local root="$1" src="$2" bin="$1/usr/bin" data="$1/usr/share/palpation"
  cd "$root/../cwd"
  if [ -e "$src/data/calib/sim_rig.yaml" ]; then echo "(source tree still visible: $src)"; fi
  local missing
  missing="$(ldd "$bin/palpation" "$bin/palpation-workstation" | grep "not found" || true)"
  if [ -n "$missing" ]; then echo "$missing" >&2; return 1; fi
  "$bin/palpation" --help >/dev/null
  "$bin/palpation" live --help | grep -F "(default $data/calib/sim_rig.yaml)" >/dev/null
  "$bin/palpation" simulate --scenario phantom --tumor oval --seed 1 --seconds 6 --out s1 >/dev/null
  "$bin/palpation" analyze --session s1 --out a1 2>/dev/null
  test -s a1/summary.json && test -s a1/map.png
  # live loads the default calibration first (exit 2 when it cannot).
  "$bin/palpation" live --sim-seconds 3 --click 209.8746,177.6440@0 --seconds 2 --out live >/dev/null
  test -s live/track.csv
  "$bin/palpation-workstation" --quit-after 3 --no-right-eye --print-stats >ws.txt 2>ws.err || {
    cat ws.err >&2
    return 1
  }
  grep -qx "calibration_file=$data/calib/sim_rig.yaml" ws.txt
  grep -qx "calibration_error=" ws.txt || { grep calibration ws.txt >&2; return 1; }
  awk -F= '$1 == "pairs" && $2 > 0 { ok = 1 } END { exit !ok }' ws.txt
  echo "package: installed programs ran from $root (help, simulate + analyze, live, workstation $(grep -m1 '^pairs=' ws.txt))"
}
export -f smoke

if unshare -m true 2>/dev/null; then
  # Private mount namespace: the repository (and the build tree inside it) is an empty folder.
  unshare -m bash -c 'mount -t tmpfs -o size=1m tmpfs "$2" || exit 1; test ! -e "$2/data/calib" || exit 1; smoke "$1" "$2"' \
    _ "$WORK/root" "$SRC"
  echo "package: the source tree ($SRC) was hidden during the run"
else
  echo "package: unshare -m is not permitted here: running with the source tree present (checked paths only)"
  smoke "$WORK/root" "$SRC"
fi
