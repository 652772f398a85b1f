#!/usr/bin/env bash
# The README's first command: installs the dependencies, builds softcam (Release) and runs the
# main job on the bundled sample: the viewer (softcam view) when there is a display; without one,
# a headless render that writes sample.png (a 1280x720 view, auto exposure, with the exposure HUD)
# and sample-360.png (the whole panorama, compressive tone mapping).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build --target softcam
./build/viewer/softcam version
if [[ -n "${DISPLAY:-}${WAYLAND_DISPLAY:-}" ]]; then
  # The viewer exits 1 when SDL finds no usable video device; fall back to the headless render.
  if ./build/viewer/softcam view data/sample-courtyard.exr --lens auto --fov 100 --yaw -60; then exit 0; fi
  echo "quickstart: the viewer could not open a window; rendering headless instead"
fi
./build/viewer/softcam render data/sample-courtyard.exr --lens auto --fov 100 --yaw -60 --tonemap auto --hud \
  --size 1280x720 -o sample.png
./build/viewer/softcam render data/sample-courtyard.exr --lens spherical --fov 360 --tonemap compressive \
  --size 1024x512 -o sample-360.png
echo "quickstart: wrote $(pwd)/sample.png and $(pwd)/sample-360.png"
