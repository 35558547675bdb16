#!/usr/bin/env bash
# Runs the shipped pipelines with two r2m binaries at a tiny size for a few frames and compares
# what they wrote: stats.json without its timings, the videos, saved frames and dumps, byte for
# byte. A refactoring must leave all of it unchanged; the lead builds the pre-merge main and
# the merged tree and runs
#
#   tests/output_identity.sh <reference r2m> <new r2m> [pipeline.yaml ...]
#
# (every pipelines/*.yaml by default, except the streaming ones, which only `r2m serve` runs).
# A dump file only the new run has is reported but accepted: the new binary may write the dumps
# of cached frames that an older one skipped. Anything else missing, extra or different fails.
#
# Scenes whose assets are absent fail to load with both binaries alike and are skipped (set
# R2M_ASSETS as for `r2m run`). Options (environment): R2M_IDENTITY_FRAMES (3), R2M_IDENTITY_RESOLUTION (32x32),
# R2M_IDENTITY_THREADS_REF / R2M_IDENTITY_THREADS_NEW (2 and 2; the ctest form runs one binary
# with 1 and 2 threads), R2M_IDENTITY_STRICT=1 (a dump only one side has fails too),
# R2M_IDENTITY_KEEP=dir (keep the runs there instead of a temporary directory),
# R2M_IDENTITY_REUSE_REF=1 (with KEEP: reuse the reference runs found there, so one reference
# serves several new builds).
set -uo pipefail

if [[ $# -lt 2 ]]; then
  echo "usage: $0 <reference r2m> <new r2m> [pipeline.yaml ...]" >&2
  exit 2
fi
ref_bin=$1
new_bin=$2
shift 2
here=$(cd "$(dirname "$0")/.." && pwd)
if [[ $# -gt 0 ]]; then
  pipelines=("$@")
else
  pipelines=()
  for p in "$here"/pipelines/*.yaml; do
    [[ $p == *-stream*.yaml ]] || pipelines+=("$p")
  done
fi
frames=${R2M_IDENTITY_FRAMES:-3}
resolution=${R2M_IDENTITY_RESOLUTION:-32x32}
threads_ref=${R2M_IDENTITY_THREADS_REF:-2}
threads_new=${R2M_IDENTITY_THREADS_NEW:-2}
strict=${R2M_IDENTITY_STRICT:-0}
reuse_ref=${R2M_IDENTITY_REUSE_REF:-0}
if [[ -n ${R2M_IDENTITY_KEEP:-} ]]; then
  work=$R2M_IDENTITY_KEEP
  mkdir -p "$work"
else
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
fi

# stats.json without what measures time (wall and CPU times, shares, the critical path,
# counters named *_ms): those differ from run to run, everything else must not.
normalise_stats() {
  python3 - "$1" <<'PY'
import json, re, sys
timing = re.compile(r'(^|_)(ms|s)$|seconds|^share$|^parallelism$|^critical_path$')
def strip(x):
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items() if not timing.search(k)}
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x
print(json.dumps(strip(json.load(open(sys.argv[1]))), indent=1, sort_keys=True))
PY
}

failures=0
for pipeline in "${pipelines[@]}"; do
  name=$(basename "$pipeline" .yaml)
  status=()
  for side in ref new; do
    bin=$ref_bin threads=$threads_ref
    [[ $side == new ]] && bin=$new_bin threads=$threads_new
    out="$work/$side/$name"
    if [[ $side == ref && $reuse_ref == 1 && -f "$work/ref-$name.status" ]]; then
      status+=("$(cat "$work/ref-$name.status")")
      continue
    fi
    rm -rf "$out"
    "$bin" run "$pipeline" --frames "$frames" --resolution "$resolution" --threads "$threads" --save-frames \
      --dump aux,maps --quiet --out "$out" >"$work/$side-$name.log" 2>&1
    status+=($?)
    echo "${status[-1]}" >"$work/$side-$name.status"
  done
  if [[ ${status[0]} -ne ${status[1]} ]]; then
    echo "FAIL $name: exit status ${status[0]} (reference) against ${status[1]} (new)"
    failures=$((failures + 1))
    continue
  fi
  if [[ ${status[0]} -ne 0 ]]; then
    # Both refuse it the same way (assets absent): say so, compare nothing.
    echo "skip $name: both runs failed ($(tail -n 1 "$work/ref-$name.log"))"
    continue
  fi
  problems=()
  new_dumps=0
  ref_files=$(cd "$work/ref/$name" && find . -type f ! -name trace.json | sort)
  new_files=$(cd "$work/new/$name" && find . -type f ! -name trace.json | sort)
  while read -r file; do
    [[ -z $file ]] && continue
    if [[ ! -f "$work/new/$name/$file" ]]; then
      problems+=("missing in the new run: $file")
    elif [[ $file == ./stats.json ]]; then
      if ! diff <(normalise_stats "$work/ref/$name/$file") <(normalise_stats "$work/new/$name/$file") \
        >"$work/$name-stats.diff"; then
        problems+=("stats.json differs: $(head -n 6 "$work/$name-stats.diff" | tr '\n' ' ')")
      fi
    elif ! cmp -s "$work/ref/$name/$file" "$work/new/$name/$file"; then
      problems+=("differs: $file")
    fi
  done <<<"$ref_files"
  while read -r file; do
    [[ -z $file || -f "$work/ref/$name/$file" ]] && continue
    if [[ $strict != 1 && ($file == ./aux/* || $file == ./maps/* || $file == ./frames/*) ]]; then
      new_dumps=$((new_dumps + 1))
    else
      problems+=("only in the new run: $file")
    fi
  done <<<"$new_files"
  count=$(wc -l <<<"$ref_files")
  if [[ ${#problems[@]} -gt 0 ]]; then
    echo "FAIL $name"
    printf '  %s\n' "${problems[@]}"
    failures=$((failures + 1))
  else
    extra=""
    [[ $new_dumps -gt 0 ]] && extra=", $new_dumps dumps only in the new run (cached frames)"
    echo "same $name: $count files$extra"
  fi
done
if [[ $failures -gt 0 ]]; then
  echo "$failures pipeline(s) differ"
  exit 1
fi
echo "all identical"
