#!/usr/bin/env bash
# A distributed run must code the very bytes of the single-process run: the same pipeline,
# once without mpirun and once on PROCESSES processes over TCP loopback (the transport
# between machines), and the two videos compared byte for byte.
#   bit_identical.sh R2M MPIRUN PROCESSES PIPELINE [r2m run options...]
set -euo pipefail
r2m="$1"; mpirun="$2"; processes="$3"; pipeline="$4"; shift 4
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
# Few photons and frames keep the test fast; the bands still split every frame.
common=(--frames 4 --resolution 64x96 --threads 1 --quiet --set photons.photons=20000 "$@")
"$r2m" run "$pipeline" "${common[@]}" --out "$work/single"
root=()
[ "$(id -u)" -eq 0 ] && root=(--allow-run-as-root)
"$mpirun" "${root[@]}" --oversubscribe --mca btl self,tcp -np "$processes" \
  "$r2m" run "$pipeline" "${common[@]}" --out "$work/distributed"
grep -q "\"processes\": $processes" "$work/distributed/distributed.json"
if ! cmp "$work/single/video.mpg" "$work/distributed/video.mpg"; then
  echo "the video of $processes processes differs from the single-process one" >&2
  exit 1
fi
echo "$(basename "$pipeline") $*: $processes processes code the single-process bytes ($(stat -c %s "$work/single/video.mpg") bytes)"
