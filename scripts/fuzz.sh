#!/usr/bin/env bash
# Runs every fuzz target (fuzz/, cargo-fuzz + libFuzzer on the nightly
# toolchain) until RUNS executions (default 1000000) or SECONDS (default
# 60) have passed, whichever comes first; seeded from the headers of
# ../shared/data (and the DICOM fixtures); 512 MiB RSS limit, 1 s per
# input; the DICOM target 1024 MiB RSS, no single allocation over 512 MiB
# (DICOM_RSS_MB, DICOM_MALLOC_MB) and no leak report. Prints one table
# row per target: executions, seconds, edge coverage (libFuzzer's `cov`),
# features, corpus size, crashes. CI does not run it.
#   scripts/fuzz.sh [SECONDS] [RUNS]        TARGETS="nrrd dicom" to pick
# Needs `cargo install cargo-fuzz` once. Corpora, crashes and the full
# logs stay in fuzz/corpus, fuzz/artifacts and fuzz/logs (ignored by git).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:-60}
RUNS=${2:-1000000}
SHARED=${SHARED:-../shared}
TARGETS=${TARGETS:-raw nrrd nifti dicom tf conformance manifest view_request}
command -v cargo-fuzz >/dev/null || { echo "fuzz.sh: cargo install cargo-fuzz first" >&2; exit 2; }
for t in raw nrrd nifti dicom tf conformance manifest view_request; do mkdir -p "fuzz/corpus/$t"; done
mkdir -p fuzz/logs
# Seeds: the first KiB of each data file (headers), whole conformance
# volumes, TFs and suites. raw and nifti take a leading byte that picks
# the file name.
seed() { # target name prefix-byte file
  { [ -n "$3" ] && printf "$3"; head -c 4096 "$4"; } > "fuzz/corpus/$1/seed-$2"
}
i=0
for f in "$SHARED"/data/*.nrrd; do [ -f "$f" ] && seed nrrd $((i++)) "" "$f"; done
for f in "$SHARED"/data/*.nii; do [ -f "$f" ] && seed nifti $((i++)) '\x00' "$f"; done
for f in "$SHARED"/data/*.nii.gz; do [ -f "$f" ] && seed nifti $((i++)) '\x01' "$f"; done
for f in "$SHARED"/data/mr_t1_sag_dicom/*; do [ -f "$f" ] && seed dicom $((i++)) "" "$f"; done
# The fixtures add what the real series lacks: sequences, encapsulated
# and RLE pixel data, files without preamble or meta group.
for f in tests/fixtures/dicom/*.dcm tests/fixtures/dicom/*/*.dcm; do [ -f "$f" ] && seed dicom $((i++)) "" "$f"; done
for f in "$SHARED"/conformance/volumes/*.raw; do [ -f "$f" ] && seed raw $((i++)) '\x00' "$f"; done
cp "$SHARED"/conformance/tfs/*.json "$SHARED"/peers/tfs/*.json fuzz/corpus/tf/ 2>/dev/null || true
cp "$SHARED"/conformance/cases.json fuzz/corpus/conformance/axis.json
cp "$SHARED"/conformance/oblique/cases.json fuzz/corpus/conformance/oblique.json
cp examples/*.json fuzz/corpus/manifest/
for f in "$SHARED"/peers/tfs/*.json; do [ -f "$f" ] && printf '{"tf": %s, "view-dir": [1, 0.6, 2], "N": 5, "clip": [1, 2, 3, 0, 0, 1]}' "$(cat "$f")" > "fuzz/corpus/view_request/seed-$((i++))"; done
# libFuzzer's memory limits. The DICOM target also caps every single
# allocation: dicom-rs allocates an element's claimed length before it
# reads it, which ocray's length walk must prevent (an address-space cap
# would not do: ASan reserves terabytes of shadow memory). It does not
# report leaks: openjp2 0.6.1 leaks a few hundred bytes on some corrupt
# JPEG 2000 streams (opj_pi_create), which would end every run.
limits() {
  case "$1" in
    dicom) echo "-rss_limit_mb=${DICOM_RSS_MB:-1024} -malloc_limit_mb=${DICOM_MALLOC_MB:-512} -detect_leaks=0" ;;
    *) echo "-rss_limit_mb=512" ;;
  esac
}
printf '| target | executions | seconds | cov | ft | corpus | crashes |\n|---|---:|---:|---:|---:|---:|---:|\n'
for t in $TARGETS; do
  log="fuzz/logs/$t.log"
  start=$(date +%s)
  status=0
  # shellcheck disable=SC2046 # the limits are separate words
  cargo +nightly fuzz run "$t" "fuzz/corpus/$t" -- -runs="$RUNS" -max_total_time="$SECONDS_EACH" \
    $(limits "$t") -timeout=1 -print_final_stats=1 >"$log" 2>&1 || status=$?
  secs=$(( $(date +%s) - start ))
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  execs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$' || echo "?")
  cov=$(echo "$last" | grep -oE 'cov: [0-9]+' | grep -oE '[0-9]+' || echo "?")
  ft=$(echo "$last" | grep -oE 'ft: [0-9]+' | grep -oE '[0-9]+' || echo "?")
  corp=$(echo "$last" | grep -oE 'corp: [0-9]+' | grep -oE '[0-9]+' || echo "?")
  crashes=$([ "$status" -eq 0 ] && echo 0 || echo "exit $status, see $log")
  echo "| $t | ${execs:-?} | $secs | ${cov:-?} | ${ft:-?} | ${corp:-?} | $crashes |"
done
