#!/usr/bin/env bash
# Installs everything softcam needs on Debian 12 (bookworm). Idempotent and non-interactive.
# Usage: scripts/install-deps.sh [--ci]   (--ci adds the tools CI uses: clang, Xvfb, ...)
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libopenimageio-dev openimageio-tools
  libopenexr-dev openexr
  libopencolorio-dev
  libtbb-dev libhwy-dev libglm-dev libsdl2-dev
  doctest-dev libcli11-dev liblcms2-dev nlohmann-json3-dev libjpeg-dev
  libegl-dev libgles-dev libegl-mesa0 libgl1-mesa-dri
  libcurl4-openssl-dev
)
if [[ "${1:-}" == "--ci" ]]; then
  packages+=(clang libclang-rt-14-dev xvfb xdotool nginx-light)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
echo "install-deps: installing ${missing[*]}"
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
