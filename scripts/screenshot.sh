#!/usr/bin/env bash
# The README's screenshot of the viewer, taken by the project: softcam view on the bundled sample
# under Xvfb, with the HUD and the mode icons, turned by a real mouse drag (xdotool), then
# captured from the X server by tests/tools/xshot.cpp (softcam-xshot).
#
#   scripts/screenshot.sh [BUILD_DIR] [OUT.png]     (default: build, docs/images/viewer-hud.png)
#
# Needs Xvfb and xdotool (scripts/install-deps.sh --ci installs them) and a built tree.
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
out="${2:-docs/images/viewer-hud.png}"
for tool in Xvfb xdotool; do
  command -v "$tool" >/dev/null || { echo "screenshot.sh: $tool is not installed (scripts/install-deps.sh --ci)" >&2; exit 1; }
done
[ -x "$build/viewer/softcam" ] && [ -x "$build/tests/softcam-xshot" ] ||
  { echo "screenshot.sh: build first (cmake -S . -B $build && cmake --build $build)" >&2; exit 1; }

display=""
for n in $(seq 150 250); do
  [ -e "/tmp/.X$n-lock" ] || [ -e "/tmp/.X11-unix/X$n" ] || { display=":$n"; break; }
done
[ -n "$display" ] || { echo "screenshot.sh: no free X display number" >&2; exit 1; }
Xvfb "$display" -screen 0 1280x800x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
viewer=""
cleanup() { [ -n "$viewer" ] && kill "$viewer" 2>/dev/null; kill "$xvfb" 2>/dev/null; wait 2>/dev/null || true; }
trap cleanup EXIT
for _ in $(seq 50); do [ -e "/tmp/.X11-unix/X${display#:}" ] && break; sleep 0.1; done

export DISPLAY="$display" SDL_VIDEODRIVER=x11
"$build/viewer/softcam" view data/sample-courtyard.exr --size 960x540 --hud --view lens=auto,fov=100,yaw=-40,pitch=5 -q &
viewer=$!
# A real drag to the left (the map pan follows the mouse), then time for the tiles and the
# exposure's hysteresis to settle.
xdotool search --sync --name "softcam view" windowfocus --sync mousemove --window %1 600 300 \
  mousedown 1 mousemove --window %1 560 300 sleep 0.1 mousemove --window %1 520 290 sleep 0.1 mouseup 1 >/dev/null
sleep 4
"$build/tests/softcam-xshot" "softcam view" "$out"
xdotool key Escape
wait "$viewer"
viewer=""
echo "screenshot.sh: wrote $out"
