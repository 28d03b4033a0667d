#!/usr/bin/env bash
# Runs on the device machine (one NVIDIA GPU) after bench/device-prep.sh
# here: device list, conformance in both GPU modes (with the validation
# layer), the Vulkan benchmark in both modes and the CPU baseline on that
# machine's cores. Results land in $OUT.
set -uo pipefail
for f in .gl/*.deb; do dpkg -x "$f" /; done
ldconfig
if [ -f /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json ]; then
  export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
fi
B=.device/bin
S=.device/shared
OUT=${OUT:-/tmp/ocray-device}
mkdir -p "$OUT"
{
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>&1
  "$B/ocray" devices 2>&1
} | tee "$OUT/devices.txt"
for m in fused slices; do
  "$B/ocray" conformance "$S/conformance/cases.json" --backend vulkan --gpu-mode "$m" --validate >"$OUT/conformance_$m.txt" 2>&1
  echo "conformance $m: $(tail -n 1 "$OUT/conformance_$m.txt")"
done
for m in fused slices; do
  timeout 200 "$B/ocray-bench" --backend vulkan --gpu-mode "$m" --workload phantom,engine,mni -N 1,2,5 \
    --shading off,on --frames 10 --json --shared "$S" >"$OUT/vulkan_$m.jsonl" 2>"$OUT/vulkan_$m.err"
  echo "bench $m: $(wc -l <"$OUT/vulkan_$m.jsonl") configurations"
done
timeout 120 "$B/ocray-bench" --backend cpu --workload phantom,engine,mni -N 1,5 --correction classic,ctf \
  --shading off,on --frames 5 --json --shared "$S" >"$OUT/cpu.jsonl" 2>"$OUT/cpu.err"
"$B/ocray" render --backend vulkan --gpu-mode slices --validate --profile "$OUT/profile.json" --trace "$OUT/trace.json" \
  -o "$OUT/default.png" 2>&1 | tee "$OUT/render.txt"
