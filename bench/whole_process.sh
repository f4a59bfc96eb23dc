#!/bin/bash
# Whole-process time of `colonray render` on both ray paths (bench/README.md, "Whole
# process"). For each scene and path: one warm-up run (it fills the phantom cache), then
# RUNS measured runs under /usr/bin/time, one line each:
#   scene path run wall_s user_s sys_s peak_rss_kb load=<1-minute load average>
# usage: bench/whole_process.sh BUILD_DIR OUT.txt SCENE...   (SCENE: a name in scenes/,
#        or "default" for the built-in scene); RUNS=3 by default.
set -euo pipefail
build=$(cd "$1" && pwd); out=$(realpath -m "$2"); shift 2
src=$(cd "$(dirname "$0")/.." && pwd)
runs=${RUNS:-3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export XDG_CACHE_HOME="$work/cache"  # the phantom cache of this measurement only
cd "$work"
for s in "$@"; do
  scene=()
  [ "$s" != default ] && scene=("$src/scenes/$s.toml")
  for p in mesh implicit; do
    "$build/src/app/colonray" render "${scene[@]}" --path "$p" -q > /dev/null
    for r in $(seq "$runs"); do
      load=$(cut -d' ' -f1 /proc/loadavg)
      /usr/bin/time -f "$s $p $r %e %U %S %M load=$load" -a -o "$out" \
        "$build/src/app/colonray" render "${scene[@]}" --path "$p" -q > /dev/null
    done
  done
done
