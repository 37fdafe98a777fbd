#!/usr/bin/env bash
# Installs the Debian packages yieldscale needs, only those that are missing.
# Used by `make demo` and `make test`; safe to run again (it does nothing when all are present).
set -euo pipefail
packages=(
  build-essential cmake pkg-config clang-format
  libeigen3-dev libhdf5-dev hdf5-tools libceres-dev libboost-program-options-dev
  libgtest-dev libgmock-dev libbenchmark-dev libtomlplusplus-dev nlohmann-json3-dev
  python3 python3-matplotlib python3-h5py
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "installing missing packages: ${missing[*]}" >&2
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null 2>&1 || { echo "error: need root (or sudo) to install: ${missing[*]}" >&2; exit 1; }
  sudo="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
