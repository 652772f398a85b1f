#!/usr/bin/env bash
# End-to-end web test (issue 8, "The web"): an 8-bit DZI that softcam builds opens in OpenSeadragon
# in Debian's headless Chromium, served by nginx on loopback, and a screenshot shows the image.
#
#   1. softcam writes a 2048x1024 grid pattern (sRGB PNG) and builds an 8-bit JPEG DZI of it (12
#      levels, 254-texel tiles with 1 texel overlap: 9x5 tiles on the finest level).
#   2. A generated page (OpenSeadragon from tests/web/node_modules, a 1024x512 viewer, the canvas
#      drawer, no animation, no controls) and the DZI are served by nginx in the foreground on
#      loopback; OpenSeadragon draws the finest level's 45 tiles at half size.
#   3. playwright-core drives /usr/bin/chromium headless (openseadragon_test.mjs): it waits until
#      OpenSeadragon reports the image fully loaded and drawn, and screenshots the viewer element.
#   4. The screenshot must match the source image resized to 1024x512 (oiiotool, box filter):
#      PSNR >= MIN_PSNR and mean |d| <= MAX_MEAN over the whole image, and mean |d| <=
#      MAX_BLOCK_MEAN in every 32x32 block (a wrong or empty tile). As a check of the check, the same
#      screenshot must fail the bounds against the mirrored reference, and a black image too.
#      Any response >= 400 (seen by the page or in nginx's access log), failed request, console
#      error, page error, OpenSeadragon tile-load failure, or a load that does not finish within
#      LOAD_TIMEOUT_MS fails the test.
#
# Usage: openseadragon_test.sh SOFTCAM_EXE OUTPUT_DIR [DOCS_COPY]
#   OUTPUT_DIR receives openseadragon.png (the screenshot), openseadragon-reference.png,
#   openseadragon-diff.png (softcam compare's heat map) and report.json; DOCS_COPY
#   (docs/images/openseadragon.png) gets the screenshot when the test passes and the bytes differ.
#   Everything else lives in a mktemp -d folder removed at the end.
# SOFTCAM_WEB_TEST_BREAK=missing-tile|black-tile|wrong-image|blank breaks a run on purpose (it must
#   fail): missing-tile deletes the finest level's tile 4_2 (404), black-tile replaces it with a
#   black JPEG (served fine, wrong pixels), wrong-image builds the DZI from the mirrored pattern,
#   blank serves a page that never opens the image.
# Exit codes: 0 pass, 1 fail, 77 skipped (a tool is missing: the message names it).
# shellcheck disable=SC2016  # the single-quoted programs are JavaScript for node -e
set -uo pipefail

# Bounds, against the source resized to the viewer with a 2x2 average of its sRGB code values (what
# Chromium's canvas does when OpenSeadragon draws the finest level at half size). Measured with
# Chromium 156 and OpenSeadragon 6.1.1 (docs/web-viewers.md): a correct display 48.0 dB, mean |d|
# 0.0025, worst block 0.0054; the mirrored image 13.8 dB / 0.145; black 4.9 dB / 0.51; one black
# tile 22.6 dB / 0.014 / block 0.40. The bounds leave room for the other plausible correct display,
# the next coarser level drawn 1:1 (softcam's linear-light average; minPixelRatio 0.9 makes
# OpenSeadragon do that): 30.2 dB / 0.0097 / block 0.046.
readonly MIN_PSNR=27          # dB, whole screenshot
readonly MAX_MEAN=0.015       # mean |d| of R,G,B in [0, 1], whole screenshot
readonly MAX_BLOCK_MEAN=0.1   # mean |d| of R,G,B in the worst 32x32 block
readonly LOAD_TIMEOUT_MS=20000
readonly WIDTH=2048 HEIGHT=1024 VIEW_W=1024 VIEW_H=512

softcam=${1:?usage: openseadragon_test.sh SOFTCAM_EXE OUTPUT_DIR [DOCS_COPY]}
out_dir=${2:?usage: openseadragon_test.sh SOFTCAM_EXE OUTPUT_DIR [DOCS_COPY]}
docs_copy=${3:-}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
brk=${SOFTCAM_WEB_TEST_BREAK:-}

case $brk in
  '' | missing-tile | black-tile | wrong-image | blank) ;;
  *) echo "FAIL web.openseadragon: unknown SOFTCAM_WEB_TEST_BREAK=$brk" >&2; exit 1 ;;
esac

skip() { echo "SKIP web.openseadragon: $*" >&2; exit 77; }
fail() { echo "FAIL web.openseadragon: $*" >&2; exit 1; }

# --- What the test needs (skip, naming what is missing) ---------------------------------------
chromium_exe=${CHROMIUM:-/usr/bin/chromium}
nginx_exe=/usr/sbin/nginx
[[ -x $chromium_exe ]] ||
  skip "$chromium_exe is missing (Debian package chromium): run scripts/install-deps.sh --ci"
[[ -x $nginx_exe ]] ||
  skip "$nginx_exe is missing (Debian package nginx-light): run scripts/install-deps.sh --ci"
command -v node >/dev/null ||
  skip "node is missing (Node.js >= 20 with npm): install it, then run scripts/install-deps.sh --ci"
node_major=$(node -p 'process.versions.node.split(".")[0]' 2>/dev/null)
((${node_major:-0} >= 20)) ||
  skip "node $(node --version 2>/dev/null) is too old: playwright-core needs Node.js >= 20"
command -v oiiotool >/dev/null ||
  skip "oiiotool is missing (Debian package openimageio-tools): run scripts/install-deps.sh"
for m in openseadragon playwright-core; do
  [[ -f $here/node_modules/$m/package.json ]] ||
    skip "tests/web/node_modules/$m is missing: run scripts/install-deps.sh --ci (npm ci --prefix tests/web)"
done
osd_dir=$here/node_modules/openseadragon/build/openseadragon
[[ -f $osd_dir/openseadragon.min.js ]] || fail "$osd_dir/openseadragon.min.js is missing"
[[ -x $softcam ]] || fail "softcam executable '$softcam' is missing"

# --- A fresh temporary folder; nginx is stopped and the folder removed however this ends --------
tmp=$(mktemp -d "${TMPDIR:-/tmp}/softcam-web.XXXXXX") || fail "mktemp -d failed"
nginx_pid=
cleanup() {
  if [[ -n $nginx_pid ]]; then kill "$nginx_pid" 2>/dev/null; wait "$nginx_pid" 2>/dev/null; fi
  rm -rf "$tmp"
}
trap cleanup EXIT
trap 'exit 1' INT TERM
mkdir -p "$tmp/www" "$tmp/nginx" "$tmp/profile" "$tmp/home" "$out_dir" || fail "cannot create folders"
rm -f "$out_dir"/openseadragon*.png "$out_dir/report.json"

# --- 1. The image and its DZI ------------------------------------------------------------------
"$softcam" pattern grid --size ${WIDTH}x${HEIGHT} -o "$tmp/grid.png" >"$tmp/softcam.log" 2>&1 ||
  fail "softcam pattern failed: $(cat "$tmp/softcam.log")"
dzi_source=$tmp/grid.png
if [[ $brk == wrong-image ]]; then
  oiiotool "$tmp/grid.png" --flop -o "$tmp/grid-mirrored.png" || fail "oiiotool --flop failed"
  dzi_source=$tmp/grid-mirrored.png
fi
"$softcam" build "$dzi_source" -o "$tmp/www/grid.dzi" --quality 90 -q >"$tmp/softcam.log" 2>&1 ||
  fail "softcam build failed: $(cat "$tmp/softcam.log")"
levels=$(find "$tmp/www/grid_files" -mindepth 1 -maxdepth 1 -type d | wc -l)
finest=$(find "$tmp/www/grid_files/$((levels - 1))" -name '*.jpeg' | wc -l)
((levels >= 3 && finest >= 4)) || fail "the DZI has $levels levels and $finest tiles on the finest (want >= 3 and >= 4)"
finest_centre=$tmp/www/grid_files/$((levels - 1))/4_2.jpeg
if [[ $brk == missing-tile ]]; then rm -f "$finest_centre"; fi
if [[ $brk == black-tile ]]; then
  oiiotool "$finest_centre" --mulc 0 -d uint8 -o "$tmp/black-tile.jpeg" || fail "cannot make the black tile"
  mv "$tmp/black-tile.jpeg" "$finest_centre" || fail "cannot replace the tile"
fi

# --- 2. The page and nginx -----------------------------------------------------------------------
tile_source="'/grid.dzi'"
[[ $brk == blank ]] && tile_source="[]"
cat >"$tmp/www/index.html" <<EOF
<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>softcam DZI in OpenSeadragon</title>
<link rel="icon" href="data:,">
<style>html, body { margin: 0; background: #000; } #viewer { width: ${VIEW_W}px; height: ${VIEW_H}px; }</style>
<script src="/openseadragon/openseadragon.min.js"></script>
</head>
<body>
<div id="viewer"></div>
<script>
const t = window.softcamTest = { done: false, fullyLoaded: false, error: null, tileFailures: [],
  version: OpenSeadragon.version.versionStr, drawer: null, drawn: [] };
const viewer = OpenSeadragon({
  id: 'viewer', prefixUrl: '/openseadragon/images/', tileSources: ${tile_source},
  drawer: 'canvas', animationTime: 0, blendTime: 0, immediateRender: true,
  showNavigator: false, showNavigationControl: false
});
viewer.addHandler('open-failed', (e) => { t.error = 'open failed: ' + e.message; t.done = true; });
viewer.addHandler('tile-load-failed', (e) =>
  t.tileFailures.push(e.tile.level + '/' + e.tile.x + '_' + e.tile.y + ': ' + e.message));
viewer.addHandler('open', () => {
  const item = viewer.world.getItemAt(0);
  t.drawer = viewer.drawer.getType();
  // Done when fully loaded and nothing left to draw for three frames in a row.
  let calm = 0;
  const poll = () => {
    calm = item.getFullyLoaded() && !viewer.world.needsDraw() ? calm + 1 : 0;
    if (calm < 3) { requestAnimationFrame(poll); return; }
    t.fullyLoaded = true;
    t.drawn = item.getTilesToDraw().map((d) => d.tile.level + '/' + d.tile.x + '_' + d.tile.y);
    t.done = true;
  };
  item.whenFullyLoaded(() => requestAnimationFrame(poll));
});
</script>
</body>
</html>
EOF

port_answers() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
write_nginx_conf() {
  local d=$tmp/nginx
  {
    echo "daemon off;"
    echo "master_process off;"
    echo "worker_processes 1;"
    echo "pid $d/nginx.pid;"
    echo "error_log $d/error.log;"
    echo "events { worker_connections 64; }"
    echo "http {"
    echo "  types { text/html html; application/javascript js; application/json json map;"
    echo "          application/xml dzi xml; image/jpeg jpeg jpg; image/png png; image/svg+xml svg; }"
    echo "  default_type application/octet-stream;"
    echo "  log_format softcam '\$status \$request_uri';"
    echo "  access_log $d/access.log softcam;"
    for t in client_body proxy fastcgi uwsgi scgi; do echo "  ${t}_temp_path $d/$t;"; done
    echo "  server {"
    echo "    listen 127.0.0.1:$1;"
    echo "    root $tmp/www;"
    echo "    location /openseadragon/ { alias $osd_dir/; }"
    echo "  }"
    echo "}"
  } >"$d/nginx.conf"
}
port=0
for ((p = 20000 + $$ % 20000, tries = 0; tries < 40 && port == 0; ++p, ++tries)); do
  port_answers "$p" && continue
  write_nginx_conf "$p"
  "$nginx_exe" -c "$tmp/nginx/nginx.conf" -p "$tmp/nginx" &
  nginx_pid=$!
  for ((i = 0; i < 100; ++i)); do
    if ! kill -0 "$nginx_pid" 2>/dev/null; then break; fi  # lost the port: try the next
    if port_answers "$p"; then port=$p; break; fi
    sleep 0.05
  done
  if ((port == 0)); then kill "$nginx_pid" 2>/dev/null; wait "$nginx_pid" 2>/dev/null; nginx_pid=; fi
done
((port > 0)) || fail "could not start nginx: $(cat "$tmp/nginx/error.log" 2>/dev/null)"

# --- 3. Chromium, the screenshot and the report -------------------------------------------------
shot=$out_dir/openseadragon.png
report=$out_dir/report.json
HOME=$tmp/home XDG_CONFIG_HOME=$tmp/home XDG_CACHE_HOME=$tmp/home \
  PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 PLAYWRIGHT_BROWSERS_PATH=$tmp/no-browsers CHROMIUM=$chromium_exe \
  timeout 120 node "$here/openseadragon_test.mjs" "http://127.0.0.1:$port/index.html" "$shot" "$report" \
  "$tmp/profile" "$LOAD_TIMEOUT_MS" || fail "the browser could not be driven (see above)"
failures=()
while IFS= read -r line; do failures+=("$line"); done < <(node -e '
  const r = JSON.parse(require("fs").readFileSync(process.argv[1], "utf8"));
  for (const f of r.failures) console.log(f);' "$report")
node -e '
  const r = JSON.parse(require("fs").readFileSync(process.argv[1], "utf8"));
  const o = r.osd || {};
  const levels = {};
  for (const d of o.drawn || []) { const l = d.split("/")[0]; levels[l] = (levels[l] || 0) + 1; }
  console.log(`browser: Chromium ${r.browserVersion}, OpenSeadragon ${o.version}, drawer ${o.drawer}`);
  console.log(`loaded: ${r.fullyLoaded}, ${r.loadMs} ms from launching the browser; ` +
              `${r.requests.length} requests; tiles drawn per level: ${JSON.stringify(levels)}`);' "$report"
# nginx's own view: every request it answered with 400 or more.
bad_log=$(awk '$1 >= 400' "$tmp/nginx/access.log" 2>/dev/null | sort | uniq | tr '\n' ' ')
[[ -n $bad_log ]] && failures+=("nginx answered with errors: $bad_log")
tiles_served=$(grep -c '^200 /grid_files/' "$tmp/nginx/access.log" 2>/dev/null)
echo "nginx: port $port, $(wc -l <"$tmp/nginx/access.log") requests, $tiles_served tiles served with 200"

# --- 4. The screenshot against the source image -------------------------------------------------
[[ -f $shot ]] || fail "no screenshot was taken; ${failures[*]}"
shot_size=$(oiiotool --info "$shot" 2>/dev/null | awk '{ sub(",", "", $5); print $3 "x" $5; exit }')
[[ $shot_size == "${VIEW_W}x${VIEW_H}" ]] ||
  fail "the screenshot is ${shot_size:-unreadable}, not ${VIEW_W}x${VIEW_H} (device scale factor?); ${failures[*]}"
ref=$out_dir/openseadragon-reference.png
oiiotool "$tmp/grid.png" --resize:filter=box ${VIEW_W}x${VIEW_H} -d uint8 -o "$ref" ||
  fail "oiiotool could not make the reference"
oiiotool "$ref" --flop -o "$tmp/mirrored.png" || fail "oiiotool --flop failed"
oiiotool --pattern constant:color=0,0,0 ${VIEW_W}x${VIEW_H} 3 -d uint8 -o "$tmp/black.png" ||
  fail "oiiotool could not make a black image"
# "PSNR MEAN" of two images (softcam compare; its exit code is its own R26 rule, not ours).
measure() {
  "$softcam" compare "$1" "$2" --json ${3:+--diff "$3"} 2>/dev/null | node -e '
    let s = ""; process.stdin.on("data", (c) => s += c).on("end", () => {
      try { const c = JSON.parse(s).color; console.log(`${c.psnrDb ?? 99} ${c.meanAbsDelta}`); }
      catch (e) { console.log("0 1"); } });'  # unreadable: a result that fails
}
# passes PSNR MEAN: within MIN_PSNR and MAX_MEAN?
passes() {
  node -e 'const [p, m, minP, maxM] = process.argv.slice(1).map(Number); process.exit(p >= minP && m <= maxM ? 0 : 1)' \
    "$1" "$2" "$MIN_PSNR" "$MAX_MEAN"
}
read -r psnr mean < <(measure "$shot" "$ref" "$out_dir/openseadragon-diff.png")
read -r psnr_mirror mean_mirror < <(measure "$shot" "$tmp/mirrored.png")
read -r psnr_black mean_black < <(measure "$tmp/black.png" "$ref")
# The worst 32x32 block: the mean |d| of R,G,B over each block (box-filtered |difference|), its max.
# A tile that is missing with nothing behind it, wrong or misplaced shows here even when the
# whole-image figures still pass.
worst_block() {
  oiiotool "$1" --ch R,G,B "$2" --ch R,G,B --absdiff \
    --resize:filter=box $((VIEW_W / 32))x$((VIEW_H / 32)) --chsum --divc 3 --printstats \
    -o "$tmp/blocks.exr" 2>/dev/null | awk '/Stats Max:/ { print $3; exit }'
}
block=$(worst_block "$shot" "$ref")
[[ -n $block ]] || fail "oiiotool could not measure the blocks"
printf 'screenshot vs reference:          PSNR %6.2f dB, mean |d| %.4f (need >= %s dB, <= %s)\n' \
  "$psnr" "$mean" "$MIN_PSNR" "$MAX_MEAN"
printf 'screenshot vs mirrored reference: PSNR %6.2f dB, mean |d| %.4f (must fail)\n' "$psnr_mirror" "$mean_mirror"
printf 'black image vs reference:         PSNR %6.2f dB, mean |d| %.4f (must fail)\n' "$psnr_black" "$mean_black"
printf 'worst 32x32 block:                mean |d| %.4f (need <= %s)\n' "$block" "$MAX_BLOCK_MEAN"
node -e 'process.exit(+process.argv[1] <= +process.argv[2] ? 0 : 1)' "$block" "$MAX_BLOCK_MEAN" ||
  failures+=("part of the screenshot does not show the image: a 32x32 block has mean |d| $block")
if passes "$psnr" "$mean"; then
  passes "$psnr_mirror" "$mean_mirror" &&
    failures+=("the screenshot matches the mirrored reference too: the check cannot tell them apart")
else
  failures+=("the screenshot does not show the image: PSNR $psnr dB, mean |d| $mean")
fi
passes "$psnr_black" "$mean_black" && failures+=("a black image passes the bounds: the check is too weak")

if ((${#failures[@]})); then
  for f in "${failures[@]}"; do echo "FAIL web.openseadragon: $f" >&2; done
  echo "(screenshot, reference, diff heat map and report in $out_dir)" >&2
  exit 1
fi
if [[ -n $docs_copy && -z $brk ]] && ! cmp -s "$shot" "$docs_copy"; then
  cp "$shot" "$docs_copy" && echo "updated $docs_copy"
fi
[[ -n $brk ]] && fail "SOFTCAM_WEB_TEST_BREAK=$brk was set but the test did not notice the breakage"
echo "PASS web.openseadragon (screenshot: $shot)"
