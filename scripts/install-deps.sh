#!/usr/bin/env bash
# Installs the Debian 12 packages the workstation builds and tests with.
# Idempotent: does nothing (and needs no network) when everything is present.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config ninja-build
  qtbase5-dev qtbase5-dev-tools libqt5opengl5-dev
  libopencv-dev libopencv-contrib-dev
  libeigen3-dev
  libusb-1.0-0-dev
  linux-libc-dev
  libgtest-dev libgmock-dev googletest
  libbenchmark-dev
  nlohmann-json3-dev                 # JSON: session.json, summary.json, info --json
  libyaml-cpp-dev                    # ROS camera_info YAML (tracking)
  clang libclang-rt-dev              # libFuzzer targets (tests/fuzz); the runtimes are only recommended by clang
  locales                            # the decimal-comma locale tests
  dpkg-dev file                      # cpack's Debian package: dpkg-shlibdeps for Depends
  xauth xvfb
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

# A decimal-comma locale for the locale tests (they also run, with a C++ locale only, where
# this cannot be done).
generate_comma_locale() {
  if locale -a 2>/dev/null | grep -qi '^de_DE\.utf-\?8$'; then return 0; fi
  if command -v localedef >/dev/null 2>&1; then
    $SUDO localedef -i de_DE -f UTF-8 de_DE.UTF-8 2>/dev/null ||
      echo "install-deps: could not generate de_DE.UTF-8 (the locale tests use a C++ locale instead)"
  fi
}

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  generate_comma_locale
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
generate_comma_locale
