#!/usr/bin/env bash
# Installs exactly what psm needs to build, test and benchmark on Debian 12 (idempotent).
# Usage: sudo scripts/setup.sh           (or as root)
#        sudo scripts/setup.sh --peers   also the optional benchmark peers (OpenMesh, VTK)
#        sudo scripts/setup.sh --fuzz    also clang and LLVM (fuzzers, sanitizer phases of .ci/run)
set -euo pipefail

with_peers=0
with_fuzz=0
for arg in "$@"; do
  case "$arg" in
    --peers) with_peers=1 ;;
    --fuzz) with_fuzz=1 ;;
    -h|--help) sed -n '2,5p' "$0"; exit 0 ;;
    *) echo "setup: unknown argument: $arg (try --help)" >&2; exit 2 ;;
  esac
done

packages=(
  build-essential cmake ninja-build pkg-config   # toolchain
  libtbb-dev libeigen3-dev libnanoflann-dev      # engine
  libcli11-dev libfast-float-dev nlohmann-json3-dev libpng-dev  # io, cli
  libgtest-dev libgmock-dev libbenchmark-dev     # tests, benchmarks
  valgrind                                       # test vector_clones_same_bits (the AVX2 clones)
  gnuplot-nox                                    # plots of the quality experiment (bench/quality/plot.py)
  python3                                        # bench/run.sh, ab.sh, quality/ (stdlib only)
)

# Optional, only with --peers: the peer smoothers of bench/bench_peers.cpp (configure with
# -DPSM_BENCH_PEERS=ON). Heavy (VTK pulls in a few hundred packages), so never by default.
peer_packages=(
  libopenmesh-dev   # OpenMesh::Smoother::JacobiLaplaceSmootherT
  libvtk9-dev       # vtkWindowedSincPolyDataFilter, vtkSmoothPolyDataFilter
)
if ((with_peers)); then
  packages+=("${peer_packages[@]}")
fi
# Optional, only with --fuzz: libFuzzer and ThreadSanitizer need clang; llvm-14 has the
# llvm-symbolizer the sanitizers' reports name their frames with.
fuzz_packages=(clang libclang-rt-14-dev llvm-14)
if ((with_fuzz)); then
  packages+=("${fuzz_packages[@]}")
fi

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
