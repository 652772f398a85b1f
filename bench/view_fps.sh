#!/usr/bin/env bash
# Frames per second of softcam view under Xvfb at 1280x720, while it turns and zooms
# (bench/view-pan-zoom.txt at real time), one JSON line per input:
#
#   bench/view_fps.sh [--repeat N] [BUILD_DIR] [INPUT...]
#       (default: build, the sample and procedural:65536x32768)
#
# With --repeat N each input runs N times (one line each) and then a line of their median, least
# and greatest fps: the machine's speed drifts between runs, so one run says little.
#
# "fps" counts frames presented back to back (within 0.25 s of the one before) over the time
# they took; "slowest_second_frames" is the fewest frames presented in one second from any
# frame (seconds of continuous drawing only; 0: none) and "longest_interval_ms" the longest wait
# between two such frames (viewer/frame_rate.h); the render thread's stage times are means over
# all presented frames.
set -euo pipefail
cd "$(dirname "$0")/.."
repeat=1
if [ "${1:-}" = "--repeat" ]; then
  repeat="${2:?--repeat needs a count}"
  [[ "$repeat" =~ ^[1-9][0-9]*$ ]] || { echo "view_fps.sh: --repeat needs a positive count, not '$repeat'" >&2; exit 2; }
  shift 2
fi
build="${1:-build}"
shift || true
inputs=("$@")
[ ${#inputs[@]} -gt 0 ] || inputs=(data/sample-courtyard.exr procedural:65536x32768)
command -v Xvfb >/dev/null || { echo "view_fps.sh: Xvfb is not installed (scripts/install-deps.sh --ci)" >&2; exit 1; }
display=""
for n in $(seq 150 250); do
  [ -e "/tmp/.X$n-lock" ] || [ -e "/tmp/.X11-unix/X$n" ] || { display=":$n"; break; }
done
Xvfb "$display" -screen 0 1920x1080x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb 2>/dev/null; wait 2>/dev/null || true' EXIT
for _ in $(seq 50); do [ -e "/tmp/.X11-unix/X${display#:}" ] && break; sleep 0.1; done
for input in "${inputs[@]}"; do
 lines=()
 for _run in $(seq "$repeat"); do
  log=$(DISPLAY="$display" SDL_VIDEODRIVER=x11 "$build/viewer/softcam" view "$input" --size 1280x720 \
          --script bench/view-pan-zoom.txt 2>&1 >/dev/null)
  line=$(python3 - "$input" "$log" <<'PY'
import json, re, sys
name, log = sys.argv[1], sys.argv[2]
m = re.search(r"(\d+) frames presented in ([\d.]+) s; ([\d.]+) fps while drawing; mean frame ([\d.]+) ms on the "
              r"render thread \(render ([\d.]+), meter ([\d.]+), tone ([\d.]+), encode ([\d.]+)\); (\d+) frames "
              r"predicted, (\d+) redrawn", log)
mem = re.search(r"peak memory (\d+) MiB(?:; tile cache peak (\d+) MiB of a (\d+) MiB budget, (\d+) tiles loaded)?", log)
if not m:
    sys.exit("view_fps.sh: no summary from softcam view on " + name + ":\n" + log)
out = {"bench": "softcam view", "input": name, "size": "1280x720", "frames": int(m[1]), "seconds": float(m[2]),
       "fps": float(m[3]), "frame_ms": float(m[4]),
       "stages_ms": {"render": float(m[5]), "meter": float(m[6]), "tone": float(m[7]), "encode": float(m[8])},
       "predicted_frames": int(m[9]), "redrawn_frames": int(m[10])}
slow = re.search(r"slowest second (\d+) frames, longest interval ([\d.]+) ms", log)
if slow:
    out["slowest_second_frames"] = int(slow[1])
    out["longest_interval_ms"] = float(slow[2])
if mem:
    out["peak_memory_mib"] = int(mem[1])
    if mem[4]: out["tiles_loaded"] = int(mem[4])
print(json.dumps(out))
PY
  )
  echo "$line"
  lines+=("$line")
 done
 if [ "$repeat" -gt 1 ]; then
  python3 - "$input" "${lines[@]}" <<'PY'
import json, statistics, sys
runs = [json.loads(line) for line in sys.argv[2:]]
fps = [run["fps"] for run in runs]
slowest = [run["slowest_second_frames"] for run in runs if "slowest_second_frames" in run]
summary = {"bench": "softcam view", "input": sys.argv[1], "size": "1280x720", "runs": len(fps),
           "fps_median": statistics.median(fps), "fps_min": min(fps), "fps_max": max(fps)}
if slowest:
    summary["slowest_second_frames_min"] = min(slowest)
print(json.dumps(summary))
PY
 fi
done
