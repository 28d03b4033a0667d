#!/usr/bin/env bash
# Runs every fuzz target (fuzz/, cargo-fuzz + libFuzzer on the nightly
# toolchain) for SECONDS each (default 60), seeded from the headers of
# ../shared/data, 512 MiB RSS limit, 1 s per input. CI does not run it.
#   scripts/fuzz.sh [SECONDS]
# Needs `cargo install cargo-fuzz` once. Corpora and crashes stay in
# fuzz/corpus and fuzz/artifacts (ignored by git).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:-60}
SHARED=${SHARED:-../shared}
command -v cargo-fuzz >/dev/null || { echo "fuzz.sh: cargo install cargo-fuzz first" >&2; exit 2; }
mkdir -p fuzz/corpus/volume fuzz/corpus/tf fuzz/corpus/conformance
# Seeds: the first KiB of each data file (headers), prefixed with the byte
# the volume target uses to pick the format; TFs and suites whole.
i=0
for f in "$SHARED"/data/*.nrrd "$SHARED"/data/*.nii* "$SHARED"/data/mr_t1_sag_dicom/* "$SHARED"/conformance/volumes/*.raw; do
  [ -f "$f" ] || continue
  case "$f" in
    *.nrrd) p='\x02' ;; *.nii) p='\x03' ;; *.nii.gz) p='\x04' ;; *.raw) p='\x00' ;; *) p='\x05' ;;
  esac
  { printf "$p"; head -c 1024 "$f"; } > "fuzz/corpus/volume/seed$i"
  i=$((i + 1))
done
cp "$SHARED"/conformance/tfs/*.json "$SHARED"/peers/tfs/*.json fuzz/corpus/tf/ 2>/dev/null || true
cp "$SHARED"/conformance/cases.json fuzz/corpus/conformance/axis.json
cp "$SHARED"/conformance/oblique/cases.json fuzz/corpus/conformance/oblique.json
for t in volume tf conformance; do
  echo "fuzz.sh: $t for ${SECONDS_EACH}s" >&2
  cargo +nightly fuzz run "$t" "fuzz/corpus/$t" -- -max_total_time="$SECONDS_EACH" -rss_limit_mb=512 -timeout=1 \
    2>&1 | grep -E "^#[0-9]+.*(DONE|pulse)|Done|ERROR|SUMMARY|panicked" | tail -3
done
