# Sourced by the bench scripts (bash): the instruction set a run uses, the
# machine record that heads every result file, and the writing of
# bench/results/NAME.$ISA.jsonl (NAME.avx2-forced.jsonl for avx2 forced on an
# AVX-512 CPU).
#
#   . bench/lib/machine.sh           (from the repository root)
#   J=$(results_open NAME [key=value ...])   # a part file, its first line the machine record
#   ... append result rows (one JSON object a line) to "$J" ...
#   results_close NAME                        # moves it onto results/NAME.$ISA.jsonl
#
# A run overwrites only its own instruction set's file, and only when it
# ends: a failed run leaves the last figures (and its part file, to read).
#
# ISA: $OCRAY_ISA if set (avx2 or avx512), else avx512 where /proc/cpuinfo
# has avx512f, avx512bw, avx512cd, avx512dq and avx512vl (the renderer's
# rule for its AVX-512 copy, src/cpu/mod.rs), else avx2. ISA_ARGS is the
# matching ocray-bench flag (--isa baseline for avx2, --isa best for
# avx512), so that a forced avx2 run on an AVX-512 CPU times the baseline
# copy. `ocray render` (and `batch`, `view`, ...) read OCRAY_ISA
# themselves (src/backends.rs `cpu_isa`), so the scripts export it.
#
# Environment: OCRAY_ISA (above); BENCH_RESULTS, the folder of the result
# files (default bench/results); OCRAY_GIT, the commit to record where the
# tree has no git (else .device/git, written by bench/device-prep.sh).
# Needs nothing beyond bash and coreutils (the device machine has no python).

BENCH_RESULTS=${BENCH_RESULTS:-bench/results}

bench_cpu_flags() {
  grep -m1 '^flags' /proc/cpuinfo 2>/dev/null | cut -d: -f2- | tr ' ' '\n' |
    grep -E '^(avx2|fma|avx512f|avx512bw|avx512cd|avx512dq|avx512vl)$' | sort | tr '\n' ' ' | sed 's/ $//' || true
}

bench_has_avx512() {
  local f
  f=" $(bench_cpu_flags) "
  for x in avx512f avx512bw avx512cd avx512dq avx512vl; do
    [[ $f == *" $x "* ]] || return 1
  done
}

bench_isa() {
  case ${OCRAY_ISA:-} in
    avx2) echo avx2 ;;
    avx512)
      if ! bench_has_avx512; then
        echo "machine.sh: OCRAY_ISA=avx512, but this CPU lacks AVX-512 (F, BW, CD, DQ, VL)" >&2
        return 1
      fi
      echo avx512 ;;
    "") if bench_has_avx512; then echo avx512; else echo avx2; fi ;;
    *) echo "machine.sh: OCRAY_ISA must be avx2 or avx512, not '$OCRAY_ISA'" >&2; return 1 ;;
  esac
}

ISA=$(bench_isa) || { return 1 2>/dev/null || exit 1; }
if [ "$ISA" = avx2 ]; then ISA_ARGS=(--isa baseline); else ISA_ARGS=(--isa best); fi
if [ "$ISA" = avx2 ] && bench_has_avx512; then
  echo "machine.sh: ISA avx2 forced on an AVX-512 CPU: ocray-bench runs --isa baseline," \
    "ocray render the baseline copy (OCRAY_ISA=avx2)" >&2
fi
# Whether the user chose the ISA (kept for the scripts this one starts,
# which see OCRAY_ISA set below); then `ocray` itself reads OCRAY_ISA (its
# CPU backend's copy of the march).
if [ -z "${OCRAY_ISA_FORCED:-}" ]; then
  if [ -n "${OCRAY_ISA:-}" ]; then OCRAY_ISA_FORCED=true; else OCRAY_ISA_FORCED=false; fi
  export OCRAY_ISA_FORCED
fi
export OCRAY_ISA=$ISA

# The commit, read once when sourced (the run's own result files would make
# the tree dirty later).
if git rev-parse --git-dir > /dev/null 2>&1; then
  BENCH_GIT=$(git rev-parse --short HEAD 2> /dev/null || echo unknown)
  if [ -n "$(git status --porcelain --untracked-files=no -- . ':!bench/results' ':!docs/performance.md' 2> /dev/null)" ]; then
    BENCH_DIRTY=true
  else
    BENCH_DIRTY=false
  fi
elif [ -n "${OCRAY_GIT:-}" ]; then
  BENCH_GIT=${OCRAY_GIT% (dirty)}
  [[ $OCRAY_GIT == *"(dirty)" ]] && BENCH_DIRTY=true || BENCH_DIRTY=false
elif [ -f .device/git ]; then
  BENCH_GIT=$(sed 's/ (dirty)$//' .device/git)
  grep -q '(dirty)$' .device/git && BENCH_DIRTY=true || BENCH_DIRTY=false
else
  BENCH_GIT=unknown
  BENCH_DIRTY=null
fi

# A JSON string of $1.
bench_json_str() {
  local s=$1
  s=${s//\\/\\\\}
  s=${s//\"/\\\"}
  s=${s//$'\t'/ }
  s=${s//$'\n'/ }
  printf '"%s"' "$s"
}

# A JSON value of $1: numbers, true, false and null as they are, the rest a string.
bench_json_val() {
  if [[ $1 =~ ^-?[0-9]+(\.[0-9]+)?$ || $1 == true || $1 == false || $1 == null ]]; then
    printf '%s' "$1"
  else
    bench_json_str "$1"
  fi
}

bench_cpu_model() {
  local m
  m=$(grep -m1 'model name' /proc/cpuinfo 2> /dev/null | cut -d: -f2- | sed 's/^ *//')
  [ -n "$m" ] || m=$(lscpu 2> /dev/null | sed -n 's/^Model name: *//p' | head -n1)
  echo "${m:-unknown}"
}

bench_mem_gib() {
  awk '/^MemTotal/ {printf "%.1f", $2 / 1048576}' /proc/meminfo 2> /dev/null || echo null
}

# The machine record: {"machine": {...}} on one line, extra key=value pairs last.
machine_record() {
  local kv rustc
  rustc=$(rustc --version 2> /dev/null || echo unknown)
  printf '{"machine": {'
  printf '"cpu": %s, ' "$(bench_json_str "$(bench_cpu_model)")"
  printf '"isa": "%s", ' "$ISA"
  printf '"isa_forced": %s, ' "$OCRAY_ISA_FORCED"
  printf '"cpu_flags": %s, ' "$(bench_json_str "$(bench_cpu_flags)")"
  printf '"cores": %s, ' "$(nproc)"
  printf '"mem_gib": %s, ' "$(bench_mem_gib)"
  printf '"date": "%s", ' "$(date -u +%Y-%m-%dT%H:%M:%SZ)"
  printf '"git": %s, ' "$(bench_json_str "$BENCH_GIT")"
  printf '"dirty": %s, ' "$BENCH_DIRTY"
  printf '"kernel": %s, ' "$(bench_json_str "$(uname -srm)")"
  printf '"rustc": %s, ' "$(bench_json_str "$rustc")"
  printf '"loadavg_start": "%s"' "$(cut -d' ' -f1-3 /proc/loadavg)"
  for kv in "$@"; do
    printf ', %s: %s' "$(bench_json_str "${kv%%=*}")" "$(bench_json_val "${kv#*=}")"
  done
  printf '}}\n'
}

# The final file of benchmark $1 for this run's instruction set.
# A forced avx2 run on an AVX-512 CPU writes NAME.avx2-forced.jsonl, so
# that it never replaces an AVX2-only machine's NAME.avx2.jsonl.
ISA_TAG=$ISA
if [ "$ISA" = avx2 ] && bench_has_avx512; then ISA_TAG=avx2-forced; fi
results_file() { echo "$BENCH_RESULTS/$1.$ISA_TAG.jsonl"; }

# Starts benchmark $1's part file with the machine record (extra key=value
# pairs after the name) and prints its path.
results_open() {
  local name=$1 part
  shift
  mkdir -p "$BENCH_RESULTS"
  part="$BENCH_RESULTS/$name.$ISA_TAG.jsonl.part"
  machine_record "$@" > "$part"
  echo "$part"
}

# Ends benchmark $1: the load average at the end into the machine record,
# then the part file onto results/NAME.$ISA.jsonl.
results_close() {
  local name=$1 part final head
  part="$BENCH_RESULTS/$name.$ISA_TAG.jsonl.part"
  final=$(results_file "$name")
  head=$(head -n1 "$part")
  {
    printf '%s, "loadavg_end": "%s"}}\n' "${head%\}\}}" "$(cut -d' ' -f1-3 /proc/loadavg)"
    tail -n +2 "$part"
  } > "$part.new"
  mv "$part.new" "$final"
  rm -f "$part"
  echo "machine.sh: wrote $final ($(($(wc -l < "$final") - 1)) rows)" >&2
}

# The tables of docs/performance.md rewritten from bench/results, and
# benchmark $1's printed (needs python3; skipped without it).
results_tables() {
  if command -v python3 > /dev/null && [ -f bench/tables.py ] && [ "$BENCH_RESULTS" = bench/results ]; then
    python3 bench/tables.py && python3 bench/tables.py --print "$@"
  fi
}
