#!/usr/bin/env bash
# Pyramids over HTTP (issue 8): how long a coarse frame and a complete frame take when the tiles
# come from nginx on loopback, unthrottled and throttled with limit_rate, against the same files
# read locally. Each figure is the wall time of one `softcam render` process (start-up included):
#   coarse    64x32, the whole sphere: only the coarsest levels (what a viewer shows first)
#   complete  1280x720, perspective 90: every tile of the view at the level it needs (complete mode)
#
# Over HTTP each frame is measured with each count of parallel requests (--http-connections);
# nginx's limit_rate applies per connection, as a server's per-client bandwidth share does.
#
#   bench/http_stream.sh [-b BUILD_DIR] [-r "8k 64k"] [-c "1 2 6"]   (needs nginx: apt install nginx-light)
#
# Prints one JSON line per case.
set -euo pipefail
build=build
rates="8k 64k"
connections="1 2 6"
while getopts "b:r:c:" opt; do
  case $opt in
    b) build=$OPTARG ;;
    r) rates=$OPTARG ;;
    c) connections=$OPTARG ;;
    *) echo "usage: $0 [-b BUILD_DIR] [-r \"8k 64k\"] [-c \"1 2 6\"]" >&2; exit 2 ;;
  esac
done
softcam=$(realpath "$build/viewer/softcam")
nginx=$(command -v nginx || echo /usr/sbin/nginx)
[ -x "$nginx" ] || { echo "$0: nginx not found (apt install nginx-light)" >&2; exit 1; }
work=$(mktemp -d "${TMPDIR:-/tmp}/softcam-http-bench-XXXXXX")
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$work"; }
trap cleanup EXIT
mkdir -p "$work/www"
"$softcam" pattern grid --size 8192x4096 --half -o "$work/g8k.exr" > /dev/null
"$softcam" build "$work/g8k.exr" -o "$work/www/g8k.dzi" -q

# serve PORT RATE: nginx on 127.0.0.1:PORT, limit_rate RATE (0 = none), in its own folder.
serve() {
  local port=$1 rate=$2 dir="$work/nginx-$1"
  mkdir -p "$dir"
  cat > "$dir/nginx.conf" <<CONF
daemon off; master_process off; worker_processes 1; pid $dir/nginx.pid; error_log $dir/error.log;
events { worker_connections 64; }
http { access_log off; client_body_temp_path $dir/b; proxy_temp_path $dir/p; fastcgi_temp_path $dir/f;
  uwsgi_temp_path $dir/u; scgi_temp_path $dir/s;
  server { listen 127.0.0.1:$port; root $work/www; limit_rate $rate; } }
CONF
  "$nginx" -c "$dir/nginx.conf" -p "$dir" > /dev/null 2>&1 &
  pids+=($!)
  for _ in $(seq 50); do curl -s -o /dev/null "http://127.0.0.1:$port/g8k.dzi" && return 0; sleep 0.1; done
  echo "$0: nginx did not start on port $port" >&2
  exit 1
}

# timed LABEL INPUT SIZE VIEW CONNECTIONS: one render, one JSON line.
timed() {
  local start end
  start=$(date +%s.%N)
  "$softcam" render "$2" -o "$work/out.png" --size "$3" --view "$4" --http-connections "$5" -q 2> /dev/null
  end=$(date +%s.%N)
  printf '{"bench":"http_stream","source":"%s","frame":"%s","size":"%s","connections":%s,"seconds":%.3f}\n' "$1" \
    "$([ "$3" = 64x32 ] && echo coarse || echo complete)" "$3" "$5" "$(echo "$end - $start" | bc)"
}

port=$((20000 + $$ % 20000))
serve "$port" 0
sources=("local $work/www/g8k.dzi" "http-unthrottled http://127.0.0.1:$port/g8k.dzi")
for rate in $rates; do
  port=$((port + 1))
  serve "$port" "$rate"
  sources+=("http-limit_rate-$rate http://127.0.0.1:$port/g8k.dzi")
done
for s in "${sources[@]}"; do
  set -- $s
  counts=$connections
  [ "$1" = local ] && counts=1  # no requests: the flag does nothing
  for c in $counts; do
    timed "$1" "$2" 64x32 "lens=spherical,fov=360" "$c"
    timed "$1" "$2" 1280x720 "lens=perspective,fov=90,yaw=30" "$c"
  done
done
