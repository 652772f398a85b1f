#!/usr/bin/env bash
# Installs everything softcam needs on Debian 12 (bookworm). Idempotent and non-interactive.
# Usage: scripts/install-deps.sh [--ci]   (--ci adds the tools CI uses: clang, Xvfb, nginx, Chromium,
# ... and the web test's npm packages in tests/web/node_modules)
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
  packages+=(clang libclang-rt-14-dev xvfb xdotool nginx-light chromium)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages already installed"
else
  SUDO=""
  if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  echo "install-deps: installing ${missing[*]}"
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The web test (tests/web): OpenSeadragon and playwright-core at the versions package-lock.json pins.
# playwright-core downloads no browser; the test drives Debian's /usr/bin/chromium.
if [[ "${1:-}" == "--ci" ]]; then
  web_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/tests/web"
  if [[ -d "$web_dir/node_modules" ]]; then
    echo "install-deps: tests/web/node_modules already installed"
  else
    if ! command -v npm >/dev/null; then
      # No Node.js on the machine: Debian's (a Node.js from elsewhere brings its own npm).
      SUDO=""
      if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
      DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends nodejs npm ||
        echo "install-deps: warning: could not install npm; the web test will be skipped" >&2
    fi
    echo "install-deps: npm ci in tests/web"
    # A registry that cannot be reached leaves the web test skipped (it says why), not CI broken.
    PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --prefix "$web_dir" --no-audit --no-fund ||
      echo "install-deps: warning: npm ci in tests/web failed; the web test will be skipped" >&2
  fi
fi
