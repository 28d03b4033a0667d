#!/usr/bin/env bash
# Renders a fixed set of a few hundred images (axis and oblique views, every
# correction, N = 1, 2, 5, shading off and on, four data types; the CPU
# backend and both Vulkan pipelines on lavapipe) with one ocray binary, as
# float .npy files, so that two builds can be compared byte for byte:
#
#   scripts/byte-compare.sh render OCRAY_BIN OUT_DIR      # writes OUT_DIR/*.npy
#   scripts/byte-compare.sh compare OUT_DIR_A OUT_DIR_B   # exit 1 on any difference
#
# A change that only moves code must leave every file identical.
# Environment: SHARED (default ../shared next to the repository), VULKAN
# (1 by default; 0 skips the Vulkan jobs).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
SHARED=${SHARED:-$root/../shared}
SHARED=$(cd "$SHARED" && pwd)
VULKAN=${VULKAN:-1}

case "${1:-}" in
render)
  bin=$(realpath "$2")
  out=$(mkdir -p "$3" && cd "$3" && pwd)
  d=$SHARED/data
  vols=("$d/engine_256x256x128_uint8.raw:engine" "$d/cthead_256x256x113_uint16.raw:ct-bone"
        "$d/hydrogen3d_64x64x64_float32.raw:grey-ramp" "$d/T2w.nii.gz:mri-brain")
  jobs=()
  for v in "${vols[@]}"; do
    file=${v%%:*} tf=${v##*:} stem=$(basename "${file%%.*}")
    jobs+=("{\"volume\": \"$file\", \"tf-preset\": \"$tf\", \"view\": [\"+z\", \"-z\", \"+x\", \"-y\"],
      \"N\": [1, 2, 5], \"correction\": [\"none\", \"classic\", \"ctf-quadratic\", \"ctf\"],
      \"shading\": [\"off\", \"on\"], \"output\": \"$out/cpu_axis_${stem}_{index}.npy\"}")
    jobs+=("{\"volume\": \"$file\", \"tf-preset\": \"$tf\", \"view-dir\": [[1, 0.6, 2], [-0.3, 1, -0.2]],
      \"N\": [1, 5], \"correction\": [\"none\", \"classic\", \"ctf-quadratic\", \"ctf\"],
      \"shading\": [\"off\", \"on\"], \"output\": \"$out/cpu_oblique_${stem}_{index}.npy\"}")
    if [ "$VULKAN" = 1 ] && [ "$stem" != T2w ]; then
      jobs+=("{\"volume\": \"$file\", \"tf-preset\": \"$tf\", \"backend\": \"vulkan\",
        \"gpu-mode\": [\"fused\", \"slices\"], \"view\": [\"+z\", \"-x\"], \"N\": [1, 5],
        \"correction\": [\"classic\", \"ctf\"], \"shading\": [\"off\", \"on\"],
        \"output\": \"$out/vk_axis_${stem}_{index}.npy\"}")
      jobs+=("{\"volume\": \"$file\", \"tf-preset\": \"$tf\", \"backend\": \"vulkan\",
        \"gpu-mode\": [\"fused\", \"slices\"], \"view-dir\": [[1, 0.6, 2]], \"N\": [1, 5],
        \"correction\": [\"classic\", \"ctf\"], \"shading\": [\"off\", \"on\"],
        \"output\": \"$out/vk_oblique_${stem}_{index}.npy\"}")
    fi
  done
  jobs+=("{\"output\": \"$out/phantom_{index}.npy\", \"N\": [1, 8], \"correction\": [\"none\", \"classic\", \"ctf\"]}")
  manifest=$(mktemp --suffix=.json)
  (IFS=,; printf '{"defaults": {}, "jobs": [%s]}\n' "${jobs[*]}") > "$manifest"
  "$bin" batch --quiet "$manifest"
  rm -f "$manifest"
  echo "byte-compare: $(ls "$out" | wc -l) images in $out" >&2
  ;;
compare)
  a=$2 b=$3
  na=$(ls "$a" | wc -l) nb=$(ls "$b" | wc -l)
  if [ "$na" != "$nb" ] || [ "$na" = 0 ]; then
    echo "byte-compare: $na images in $a, $nb in $b" >&2
    exit 1
  fi
  diff -rq "$a" "$b" >&2 || { echo "byte-compare: images differ" >&2; exit 1; }
  echo "byte-compare: all $na images identical" >&2
  ;;
*)
  echo "usage: $0 render OCRAY_BIN OUT_DIR | compare DIR_A DIR_B" >&2
  exit 2
  ;;
esac
