#!/usr/bin/env bash
# The one place that installs system packages for swimcap (Debian 12 "bookworm", as root).
# Idempotent: apt-get install of packages already present is a no-op. Every target in
# the tree depends only on what this script installs.
set -euo pipefail

if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then exec sudo -E "$0" "$@"; fi
  echo "install-deps.sh: must run as root (or with sudo available)" >&2
  exit 1
fi

export DEBIAN_FRONTEND=noninteractive

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git ccache
  # fuzzing (libFuzzer) and sanitizer runtimes
  clang libclang-rt-14-dev
  # common/: logging, config, manifests, CLI
  libspdlog-dev libfmt-dev libtoml11-dev nlohmann-json3-dev libcli11-dev
  # proto/: protobuf, HMAC, networking
  libprotobuf-dev protobuf-compiler libssl-dev libboost-dev
  # geometry, vision, processing
  libeigen3-dev libopencv-dev opencv-doc libnanoflann-dev libceres-dev
  # media: libav* for DV/FFV1/Matroska, ffmpeg/ffprobe as independent readers
  ffmpeg libavcodec-dev libavformat-dev libavutil-dev libavfilter-dev libswscale-dev
  libavdevice-dev
  # camera backends: GigE/USB3 Vision, FireWire DV, USB hotplug, V4L2 headers
  libaravis-dev aravis-tools libiec61883-dev libraw1394-dev libusb-1.0-0-dev
  linux-libc-dev
  # daemons: sd_notify
  libsystemd-dev
  # tests: GoogleTest, Google Benchmark, network namespaces
  libgtest-dev libgmock-dev libbenchmark-dev iproute2 procps psmisc python3
  # formatting (.clang-format)
  clang-format-14
  # server/console: browser end-to-end test (headless Chromium driven by playwright-core)
  chromium
  # processing/pipeline: report plots (PNG/SVG) without a display
  gnuplot-nox
)

stamp=/var/lib/swimcap-deps.stamp
want=$(printf '%s\n' "${packages[@]}" | sort | sha256sum | cut -d' ' -f1)
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && dpkg -s "${packages[@]}" >/dev/null 2>&1; then
  echo "install-deps.sh: all ${#packages[@]} packages already installed"
  exit 0
fi

apt-get update
apt-get install -y --no-install-recommends "${packages[@]}"
echo "$want" >"$stamp"
echo "install-deps.sh: installed ${#packages[@]} packages"
