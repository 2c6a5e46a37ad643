#!/usr/bin/env bash
# The GPU figures of the README, on a machine with a real GPU (about five
# minutes on one): build, check that the wgpu backend computes the CPU
# backend's tables bit for bit there, then time both backends and the
# scaling table on wgpu. Prints the device, every figure, and the time taken.
#
#   scripts/gpu-bench.sh            # build here, then test and time
#   LSMDP_PREBUILT=1 scripts/gpu-bench.sh
#                                   # use target/release as it is (a machine
#                                   # without cargo: build elsewhere with
#                                   # `cargo build --release --workspace &&
#                                   #  cargo test --release -p solver --no-run`)
set -euo pipefail
cd "$(dirname "$0")/.."
started=$SECONDS
# The tests must fail, not skip, where wgpu finds no adapter.
export LSMDP_REQUIRE_GPU=1

echo "== device"
nvidia-smi -L 2>/dev/null || echo "(no nvidia-smi)"
uname -m

echo "== build"
gpu_tests=(gpu_parity gpu_memory gpu_dynamics)
if [ -z "${LSMDP_PREBUILT:-}" ]; then
  cargo build --release --workspace --locked
  cargo test --release --locked -p solver --no-run
fi

echo "== wgpu against the CPU, bit for bit"
for t in "${gpu_tests[@]}"; do
  binary=$(ls -t target/release/deps/"$t"-* 2>/dev/null | grep -v '\.d$' | head -n 1 || true)
  if [ -z "$binary" ]; then
    echo "gpu-bench: no test binary for $t in target/release/deps (build it first)" >&2
    exit 1
  fi
  "$binary" --test-threads 1
done

echo "== one tick-0 plan on each backend (small world, level 2)"
target/release/lsmdp bench solver --level 2 --backend both
target/release/lsmdp bench solver --level 2 --backend wgpu --json

echo "== bench scaling on wgpu"
target/release/lsmdp bench scaling --backend wgpu

echo "== done in $((SECONDS - started)) s"
