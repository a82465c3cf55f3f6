#!/usr/bin/env bash
# Installs exactly what psm needs to build, test and benchmark on Debian 12 (idempotent).
# Usage: sudo scripts/setup.sh   (or as root)
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config   # toolchain
  libtbb-dev libeigen3-dev libnanoflann-dev      # engine
  libcli11-dev libfast-float-dev nlohmann-json3-dev libpng-dev  # io, cli
  libgtest-dev libgmock-dev libbenchmark-dev     # tests, benchmarks
  gnuplot-nox                                    # plots of the quality experiment (bench/quality/plot.py)
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if ((${#missing[@]} == 0)); then
  echo "setup: all ${#packages[@]} packages already installed"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  echo "setup: missing packages: ${missing[*]}" >&2
  echo "setup: run as root (sudo $0) to install them with apt-get" >&2
  exit 1
fi

echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "setup: done"
