#!/usr/bin/env bash
# The RUSTC_WRAPPER of scripts/fuzz.sh: adds the coverage flags
# ($LSMDP_FUZZ_FLAGS) to the crates the fuzz targets exercise
# ($LSMDP_FUZZ_CRATES: ours and the parsers they call) when built for the
# target, and to nothing else. The rest (wgpu, naga, iceoryx2, ratatui and
# the like, linked in but never fuzzed) builds plain, which saves minutes on
# two cores; build scripts and proc macros (built without --target) always
# build plain, as with cargo-fuzz.
rustc=$1
shift
name=
target=
prev=
for arg in "$@"; do
  [[ $prev == --crate-name ]] && name=$arg
  [[ $arg == --target || $arg == --target=* ]] && target=1
  prev=$arg
done
if [[ -n $target && " $LSMDP_FUZZ_CRATES " == *" $name "* ]]; then
  # shellcheck disable=SC2086 # the flags are words
  exec "$rustc" "$@" $LSMDP_FUZZ_FLAGS
fi
exec "$rustc" "$@"
