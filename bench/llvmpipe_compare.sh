#!/usr/bin/env bash
# Rasterizer comparison (issue 4): Mesa llvmpipe (bench/llvmpipe_peer.cpp) on the reference scene
# (16,384-triangle textured inside-sphere, trilinear) for each thread count, in one invocation on
# the same machine. RASTER_RULES §4.3, §6, R25.
#
#   bench/llvmpipe_compare.sh [-b BUILD_DIR] [-n FRAMES] [-t "1 2"] [-- PEER_ARGS...]
#
#   -b  the build directory (default build); the peer is BUILD_DIR/bench/softcam_llvmpipe_peer
#   -n  timed frames per run (default 20)
#   -t  thread counts, space-separated (default "1 2"): LP_NUM_THREADS for llvmpipe
#   PEER_ARGS go through to every run, e.g. -- --texture rgba8 --readback --size 3840x2160
#
# Every run prints one JSON line. llvmpipe runs under LP_NUM_THREADS=N, GALLIVM_PERF= (pinned
# empty: the default sampling paths) and EGL_PLATFORM=surfaceless. Timings on a 2-vCPU machine
# are noisy: run nothing else meanwhile and compare only numbers from one invocation (§6).
set -euo pipefail

build=build
frames=20
threads="1 2"
usage="usage: $0 [-b BUILD_DIR] [-n FRAMES] [-t \"1 2\"] [-- PEER_ARGS...]"
while getopts "b:n:t:" opt; do
  case $opt in
    b) build=$OPTARG ;;
    n) frames=$OPTARG ;;
    t) threads=$OPTARG ;;
    *) echo "$usage" >&2; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
peer=$build/bench/softcam_llvmpipe_peer
[ -x "$peer" ] || {
  echo "$0: $peer not found: build it with 'ninja -C $build softcam_llvmpipe_peer' (needs libegl-dev libgles-dev)" >&2
  exit 1
}

# run_llvmpipe THREADS PEER_ARGS...: one llvmpipe run, one JSON line.
run_llvmpipe() {
  local n=$1
  shift
  LP_NUM_THREADS=$n GALLIVM_PERF='' EGL_PLATFORM=surfaceless "$peer" --json --frames "$frames" "$@"
}

# run_softcam THREADS PEER_ARGS...: the softcam side, the same kind of scene in the same run: a
# 2048x1024 half-float texture on the inside of the unit sphere, perspective at the peer's field
# of view (90 degrees), trilinear, in complete mode; softcam's mesh is its own adaptive proxy
# (D13), not the peer's fixed 16,384 triangles. Only --size and --fov of PEER_ARGS apply.
texture=""
run_softcam() {
  local n=$1
  shift
  local size=1920x1080 fov=90
  while [ $# -gt 0 ]; do
    case $1 in
      --size) size=$2; shift ;;
      --fov) fov=$2; shift ;;
    esac
    shift
  done
  local softcam=$build/viewer/softcam
  [ -x "$softcam" ] || { echo "$0: $softcam not found" >&2; exit 1; }
  if [ -z "$texture" ]; then
    texture=$(mktemp -d)/sphere-2048x1024.exr
    "$softcam" pattern grid --size 2048x1024 --half -o "$texture" >/dev/null
  fi
  "$softcam" bench "$texture" --size "$size" --lens perspective --fov "$fov" --frames "$frames" \
    --threads "$n" --json
}

for n in $threads; do
  run_llvmpipe "$n" "$@"
  run_softcam "$n" "$@"
done
