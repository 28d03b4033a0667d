#!/usr/bin/env bash
# Runs on the device machine (one NVIDIA GPU) after bench/device-prep.sh
# here: device list, conformance in both GPU modes (with the validation
# layer), the Vulkan benchmark in both modes and the CPU baseline on that
# machine's cores. Logs land in $OUT; the result files, machine record
# first, in $OUT/results:
#   device_vulkan.$ISA.jsonl  fused and slices ("run"), phantom, engine, MNI,
#                             N 1, 2, 5, every correction, shading off/on
#   device_cpu.$ISA.jsonl     the CPU backend on the same workloads, N 1, 5,
#                             classic and CTF, shading off/on
# Copy those into bench/results/ here and run python3 bench/tables.py.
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
export BENCH_RESULTS=$OUT/results
. bench/lib/machine.sh || exit 1
{
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>&1
  "$B/ocray" devices 2>&1
} | tee "$OUT/devices.txt"
GPU=$(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2> /dev/null | head -n1)
DEVICE=$("$B/ocray" devices 2> /dev/null | head -n1)
for m in fused slices; do
  "$B/ocray" conformance "$S/conformance/cases.json" --backend vulkan --gpu-mode "$m" --validate >"$OUT/conformance_$m.txt" 2>&1
  echo "conformance $m: $(tail -n 1 "$OUT/conformance_$m.txt")"
done
J=$(results_open device_vulkan command="bench/device.sh" gpu="${GPU:-unknown}" vulkan_device="${DEVICE:-unknown}" frames=10)
for m in fused slices; do
  timeout 200 "$B/ocray-bench" --backend vulkan --gpu-mode "$m" --workload phantom,engine,mni -N 1,2,5 \
    --shading off,on --frames 10 --json --shared "$S" 2>"$OUT/vulkan_$m.err" | sed "s/^{/{\"run\": \"$m\", /" >>"$J"
  echo "bench $m: $(grep -c "\"run\": \"$m\"" "$J") configurations"
done
results_close device_vulkan
J=$(results_open device_cpu command="bench/device.sh" gpu="${GPU:-unknown}" frames=5)
timeout 120 "$B/ocray-bench" --backend cpu --workload phantom,engine,mni -N 1,5 --correction classic,ctf \
  --shading off,on --frames 5 "${ISA_ARGS[@]}" --json --shared "$S" >>"$J" 2>"$OUT/cpu.err"
results_close device_cpu
"$B/ocray" render --backend vulkan --gpu-mode slices --validate --profile "$OUT/profile.json" --trace "$OUT/trace.json" \
  -o "$OUT/default.png" 2>&1 | tee "$OUT/render.txt"
