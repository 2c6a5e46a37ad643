#!/usr/bin/env bash
# Builds the fuzz targets of fuzz/ and runs each, seeded from the project's
# own files; fails on any crash, hang (one input over 5 s) or memory blow-up.
#
#   scripts/fuzz.sh                     every target, the CI length each
#   scripts/fuzz.sh 600                 every target for 600 s each
#   scripts/fuzz.sh --runs 1000000      every target for 10^6 inputs each
#   scripts/fuzz.sh 60 record plan      those targets only
#
# It needs the nightly toolchain (installed if missing) but not cargo-fuzz:
# it builds with the flags cargo-fuzz uses. Targets run FUZZ_JOBS at a time
# (default: one per core). Inputs found that grow coverage are kept in
# fuzz/corpus/<target>/, crashing inputs in fuzz/artifacts/<target>/ (both
# ignored by git); replay one with fuzz/target/<triple>/release/<target> FILE.
set -euo pipefail
cd "$(dirname "$0")/.."

# The CI length, 10 s a target: with the build (about 100 s on two cores)
# the whole run takes about 3 minutes of CI. (20 s a target would be 4.)
length=(-max_total_time=10)
if [[ $# -gt 0 && $1 == --runs ]]; then
  length=(-runs="${2:?--runs needs a number}")
  shift 2
elif [[ $# -gt 0 && $1 =~ ^[0-9]+$ ]]; then
  [[ $1 -gt 0 ]] || { echo "fuzz.sh: SECONDS must be at least 1" >&2; exit 2; }
  length=(-max_total_time="$1")
  shift
fi
all=$(sed -n 's/^name = "\(.*\)"$/\1/p' fuzz/Cargo.toml | grep -v '^lsmdp-fuzz$')
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || mapfile -t targets <<<"$all"
for t in "${targets[@]}"; do
  grep -qx "$t" <<<"$all" || { echo "fuzz.sh: no target $t (targets: $(echo $all))" >&2; exit 2; }
done

toolchain=${FUZZ_TOOLCHAIN:-nightly}
if ! cargo "+$toolchain" --version >/dev/null 2>&1; then
  rustup toolchain install "$toolchain" --profile minimal >/dev/null
fi
triple=$(rustc "+$toolchain" -vV | sed -n 's/^host: //p')

# cargo-fuzz's instrumentation (its src/project.rs), without a sanitizer:
# these targets are safe Rust, and a panic, an overflow or a failed assertion
# is what they look for. fuzz/rustc-wrapper.sh adds it to the crates the
# targets exercise (ours, the parsers, the targets) and to nothing else;
# `--target` keeps it off build scripts and proc macros.
export LSMDP_FUZZ_FLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares -Cllvm-args=-sanitizer-coverage-stack-depth \
-Cllvm-args=-simplifycfg-branch-fold-threshold=0 --cfg fuzzing"
# The crates fuzz/Cargo.toml optimises.
export LSMDP_FUZZ_CRATES="world agents solver runtime bench bus_schemas toml toml_parser toml_datetime serde_spanned \
winnow serde_json csv csv_core memchr serde_core itoa ryu zmij lsmdp_fuzz $(echo $all)"
export RUSTC_WRAPPER="$PWD/fuzz/rustc-wrapper.sh"
bins=()
for t in "${targets[@]}"; do bins+=(--bin "$t"); done
echo "fuzz.sh: building ${#targets[@]} targets (cargo +$toolchain, release, $triple)"
start=$SECONDS
cargo "+$toolchain" build --manifest-path fuzz/Cargo.toml --release --locked --target "$triple" \
  -j "${CARGO_BUILD_JOBS:-$(nproc)}" "${bins[@]}"
echo "fuzz.sh: built in $((SECONDS - start)) s"

# Seeds: the project's real files, copied fresh each run.
work=$(mktemp -d -t lsmdp-fuzz.XXXXXX)
stop() {
  local f
  for f in "$work"/*.pid; do [[ -e $f ]] && kill "$(cat "$f")" 2>/dev/null; done
  rm -rf "$work"
}
trap stop EXIT
seed() {
  local target=$1
  shift
  mkdir -p "$work/seeds/$target"
  local f
  for f in "$@"; do cp "$f" "$work/seeds/$target/"; done
}
seed layout scenarios/layouts/*.toml
seed scenario scenarios/examples/*.toml
seed plan examples/plans/*.toml
seed launch_file examples/*.toml
seed record cli/tests/data/tiny-record.jsonl
mkdir -p "$work/seeds/paper_csv"
head -n 6 scenarios/paper-180.csv >"$work/seeds/paper_csv/head.csv"
(head -n 1 scenarios/paper-180.csv && tail -n 5 scenarios/paper-180.csv) >"$work/seeds/paper_csv/tail.csv"
mkdir -p "$work/seeds/frame"
# An empty frame of host reports, behind the byte that sets the count allowed.
printf '\x02\x5a\x4d\x53\x4c\x04\x00\x00\x00\x04\x00\x00\x00\x00\x00\x00\x00' >"$work/seeds/frame/empty.bin"
mkdir -p "$work/seeds/mix"
printf 'levels = [0, 1, 2]\n' >"$work/seeds/mix/three.toml"
printf 'levels = [2]\n' >"$work/seeds/mix/one.toml"

run() {
  local t=$1
  mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t" "$work/seeds/$t" "$work/tmp/$t"
  local began=$EPOCHREALTIME status=0
  TMPDIR="$work/tmp/$t" "fuzz/target/$triple/release/$t" "${length[@]}" \
    -timeout=5 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="fuzz/artifacts/$t/" "fuzz/corpus/$t" "$work/seeds/$t" >"$work/$t.log" 2>&1 &
  echo $! >"$work/$t.pid"
  wait $! || status=$?
  echo "$began $EPOCHREALTIME" >"$work/$t.time"
  return $status
}

echo "fuzz.sh: running ${targets[*]} (${length[*]}, ${FUZZ_JOBS:-$(nproc)} at a time)"
start=$SECONDS
for t in "${targets[@]}"; do
  while [[ $(jobs -rp | wc -l) -ge ${FUZZ_JOBS:-$(nproc)} ]]; do wait -n || true; done
  (
    set +e
    run "$t"
    echo $? >"$work/$t.rc"
    rm "$work/$t.pid"
  ) &
done
wait
stat() { sed -n "s/^stat::$2: *//p" "$work/$1.log" | tail -n 1; }
failed=()
printf '%-14s %10s %8s %10s %6s %7s %8s %7s  %s\n' target inputs seconds "inputs/s" cov corpus slowest rss_mb result
for t in "${targets[@]}"; do
  status=$(cat "$work/$t.rc")
  # libFuzzer's last status line: "#N DONE cov: C ft: F corp: K/..." (or INITED, pulse...).
  last=$(grep -E '^#[0-9]+' "$work/$t.log" | tail -n 1 || true)
  inputs=$(stat "$t" number_of_executed_units)
  read -r began ended <"$work/$t.time"
  seconds=$(awk -v a="$began" -v b="$ended" 'BEGIN { printf "%.1f", b - a }')
  result=ok
  if [[ $status -ne 0 ]]; then
    result="FAILED (exit $status)"
    failed+=("$t")
  fi
  printf '%-14s %10s %8s %10s %6s %7s %8s %7s  %s\n' "$t" "${inputs:-?}" "$seconds" \
    "$(awk -v n="${inputs:-0}" -v s="$seconds" 'BEGIN { if (s > 0) printf "%d", n / s; else print "?" }')" \
    "$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")" "$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<<"$last")" \
    "$(stat "$t" slowest_unit_time_sec)" "$(stat "$t" peak_rss_mb)" "$result"
done
echo "fuzz.sh: ran in $((SECONDS - start)) s"
for t in "${failed[@]}"; do
  echo "---- $t (the crashing input is in fuzz/artifacts/$t/):"
  tail -n 40 "$work/$t.log"
done
[[ ${#failed[@]} -eq 0 ]]
