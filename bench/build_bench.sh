#!/usr/bin/env bash
# Pyramid-building benchmark (issue 3): softcam beside the reference tools, in one invocation,
# on the same inputs and the same machine.
#
#   bench/build_bench.sh [-s SOFTCAM] [-t TMPDIR] LDR_INPUT HDR_INPUT
#
#   LDR_INPUT  an 8-bit image (JPEG, TIFF, ...): `vips dzsave` vs `softcam build --format dzi`,
#              both with their defaults (254 + 1 overlap, JPEG quality 75, 4:2:0).
#   HDR_INPUT  a float image (EXR, HDR): `maketx` vs `softcam build` (tiled mip-mapped EXR),
#              both 256x256 tiles, half, zip.
#
# Every run is under /usr/bin/time -v and prints one JSON line: tool, input, megapixels,
# seconds (wall clock), Mpx/s, CPU seconds (user + system: steadier than the wall clock on a
# shared machine), peak RSS in MiB. Outputs go to TMPDIR (default: a fresh folder
# under /tmp) and are removed after each run. Needs vips (libvips-tools), maketx
# (openimageio-tools), /usr/bin/time (time) and python3. See docs/benchmarks.md.
set -euo pipefail

softcam=build/viewer/softcam
tmp=""
while getopts "s:t:" opt; do
  case $opt in
    s) softcam=$OPTARG ;;
    t) tmp=$OPTARG ;;
    *) echo "usage: $0 [-s SOFTCAM] [-t TMPDIR] LDR_INPUT HDR_INPUT" >&2; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
[ $# -eq 2 ] || { echo "usage: $0 [-s SOFTCAM] [-t TMPDIR] LDR_INPUT HDR_INPUT" >&2; exit 2; }
ldr=$1
hdr=$2
for tool in vips vipsheader maketx /usr/bin/time python3 "$softcam"; do
  command -v "$tool" > /dev/null || { echo "$0: $tool not found" >&2; exit 1; }
done
[ -n "$tmp" ] || tmp=$(mktemp -d /tmp/build-bench.XXXXXX)
mkdir -p "$tmp"

megapixels() {  # vips reads JPEG, TIFF, PNG and OpenEXR headers
  python3 -c "print(round($(vipsheader -f width "$1") * $(vipsheader -f height "$1") / 1e6, 3))"
}

# run TOOL INPUT COMMAND...: one timed run, one JSON line.
run() {
  local tool=$1 input=$2
  shift 2
  rm -rf "$tmp/out" && mkdir -p "$tmp/out"
  cat "$input" > /dev/null  # the same warm page cache for every tool
  if ! /usr/bin/time -v -o "$tmp/time.txt" "$@" > "$tmp/log.txt" 2>&1; then
    echo "$0: failed: $*" >&2
    cat "$tmp/log.txt" >&2
    exit 1
  fi
  python3 - "$tool" "$input" "$(megapixels "$input")" "$tmp/time.txt" <<'PY'
import json, sys
tool, path, mpx, timefile = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
fields = dict(line.strip().rsplit(": ", 1) for line in open(timefile) if ": " in line)
wall = fields["Elapsed (wall clock) time (h:mm:ss or m:ss)"].split(":")
seconds = sum(float(v) * 60 ** i for i, v in enumerate(reversed(wall)))
cpu = float(fields["User time (seconds)"]) + float(fields["System time (seconds)"])
rss = int(fields["Maximum resident set size (kbytes)"]) / 1024
print(json.dumps({"tool": tool, "input": path, "megapixels": mpx, "seconds": round(seconds, 2),
                  "mpx_per_s": round(mpx / seconds, 1), "cpu_seconds": round(cpu, 2), "peak_rss_mib": round(rss, 1)}),
      flush=True)
PY
  rm -rf "$tmp/out"
}

run "vips dzsave" "$ldr" vips dzsave "$ldr" "$tmp/out/vips"
run "softcam build --format dzi" "$ldr" "$softcam" build "$ldr" -o "$tmp/out/softcam.dzi" -q
run "maketx" "$hdr" maketx "$hdr" -o "$tmp/out/maketx.exr" --tile 256 256 -d half --compression zip
run "softcam build" "$hdr" "$softcam" build "$hdr" -o "$tmp/out/softcam.exr" -q
