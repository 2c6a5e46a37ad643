#!/usr/bin/env bash
# The GPU figures of docs/performance.md, on a machine with a real GPU (meant to take
# under 8 minutes on one; no real GPU has run it yet): build, refuse a
# software adapter, check that the wgpu backend computes the CPU backend's
# tables bit for bit there, then time both backends and the scaling table on
# wgpu. Prints the device, every figure, and the time taken.
#
#   scripts/gpu-bench.sh            # build here, then test and time
#   LSMDP_PREBUILT=1 scripts/gpu-bench.sh
#                                   # use target/release as it is (a machine
#                                   # without cargo: build elsewhere with
#                                   # `cargo build --release --workspace &&
#                                   #  cargo test --release -p solver --no-run`)
#   LSMDP_ALLOW_SOFTWARE_GPU=1 scripts/gpu-bench.sh
#                                   # also on a software adapter (lavapipe)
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
prebuilt=${LSMDP_PREBUILT:-0}
if [ "$prebuilt" != 1 ]; then
  cargo build --release --workspace --locked
fi

echo "== adapter"
adapter=$(target/release/lsmdp bench solver --layout tiny --backend wgpu --sweeps 1 --json)
echo "$adapter"
if [[ "$adapter" == *"(Cpu,"* && "${LSMDP_ALLOW_SOFTWARE_GPU:-0}" != 1 ]]; then
  echo "gpu-bench: wgpu found only a software adapter; install the GPU's Vulkan driver" \
       "(or set LSMDP_ALLOW_SOFTWARE_GPU=1 to time it anyway)" >&2
  exit 1
fi

echo "== wgpu against the CPU, bit for bit"
if [ "$prebuilt" != 1 ]; then
  cargo test --release --locked -p solver "${gpu_tests[@]/#/--test=}" -- --test-threads 1
else
  for t in "${gpu_tests[@]}"; do
    # The newest build of each test (cargo keeps older ones beside it).
    binary=$(ls -t target/release/deps/"$t"-* 2>/dev/null | grep -v '\.d$' | head -n 1 || true)
    if [ -z "$binary" ]; then
      echo "gpu-bench: no test binary for $t in target/release/deps (build it first)" >&2
      exit 1
    fi
    "$binary" --test-threads 1
  done
fi

echo "== one tick-0 plan on each backend (small world, level 2)"
target/release/lsmdp bench solver --level 2 --backend both
target/release/lsmdp bench solver --level 2 --backend wgpu --json

echo "== bench scaling on wgpu"
target/release/lsmdp bench scaling --backend wgpu

echo "== done in $((SECONDS - started)) s"
