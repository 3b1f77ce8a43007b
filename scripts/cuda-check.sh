#!/usr/bin/env bash
# The training and inference figures on an NVIDIA GPU, beside PyTorch on the same GPU, in one go.
#
#   bash scripts/cuda-check.sh [--prebuilt PACK] [--asymformer-src CHECKOUT] [--dformer-src CHECKOUT]
#                              [--cmx-src CHECKOUT] [--out DIR] [--runs DIR]
#
# Without --prebuilt, on a machine with a GPU, its driver, Rust and network access:
# 1. the test Python environment (scripts/setup-python.sh: PyTorch 2.9.0, CUDA 12.8 build, and
#    segmentation_models_pytorch for the twins) and the CUDA LibTorch (scripts/setup-libtorch.sh
#    --cuda) in a folder of its own, so the slim CPU LibTorch of scripts/test-tch.sh stays;
# 2. the LibTorch build of the CLI in a target folder of its own.
# With --prebuilt PACK (scripts/gpu-pack.sh's file), on a GPU machine without network or Rust but
# with PyTorch (`COTNAV_PYTHON`, default python3): the pack's binaries run against that PyTorch's
# LibTorch, which must be the build the pack was linked against (compared first), and the twins
# run in that Python (the pack's segmentation_models_pytorch where it has none; the pack's
# AsymFormer files unless --asymformer-src names a checkout).
# Then, either way:
# 3. `cotnav bench train --device cuda` at 480x640 (U-Net paper, and AsymFormer B0_T beside the
#    official one with --asymformer-src), `cotnav bench model --backend tch --device cuda` for the
#    paper networks (the official AsymFormer, DFormer and CMX with their checkouts), and the
#    README's main job on CUDA (`train --config configs/demo.toml` with backend tch, device cuda).
#
# Each figure goes to the terminal and to DIR (default cuda-check/): gpu.txt (nvidia-smi),
# bench-train.md, bench-model.md, demo.txt and demo-report.md (with --prebuilt also pack.txt: the
# pack's commit and torch); the demo's run folder goes to --runs (default DIR/runs). A step that
# fails is reported and the others still run; the exit status is non-zero if any failed.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out=cuda-check
runs=""
prebuilt=""
asymformer=""
official=()
usage="usage: $0 [--prebuilt PACK] [--asymformer-src CHECKOUT] [--dformer-src CHECKOUT] [--cmx-src CHECKOUT] [--out DIR] [--runs DIR]"
while [ $# -gt 0 ]; do
  [ $# -ge 2 ] || { echo "$1 needs a value; $usage" >&2; exit 2; }
  case "$1" in
    --asymformer-src) asymformer="$2" ;;
    --dformer-src | --cmx-src) official+=("$1" "$2") ;;
    --prebuilt) prebuilt="$2" ;;
    --out) out="$2" ;;
    --runs) runs="$2" ;;
    *) echo "$usage" >&2; exit 2 ;;
  esac
  shift 2
done
runs="${runs:-$out/runs}"
if ! nvidia-smi -L >/dev/null 2>&1; then
  echo "error: nvidia-smi finds no NVIDIA GPU; this check needs one" >&2
  exit 1
fi
mkdir -p "$out"
nvidia-smi | tee "$out/gpu.txt"

if [ -n "$prebuilt" ]; then
  [ -f "$prebuilt" ] || { echo "error: --prebuilt $prebuilt: no such file (make it with scripts/gpu-pack.sh)" >&2; exit 2; }
  pack="$(mktemp -d)"
  trap 'rm -rf "$pack"' EXIT
  python="${COTNAV_PYTHON:-python3}"
  # The data filter (Python 3.12, 3.11.4) refuses links and paths out of the folder.
  "$python" -c 'import sys, tarfile
safe = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}
tarfile.open(sys.argv[1]).extractall(sys.argv[2], **safe)' "$prebuilt" "$pack"
  want="$(cat "$pack/torch-version")"
  torch="$("$python" -c 'import os, torch; print(torch.__version__); print(os.path.join(os.path.dirname(torch.__file__), "lib"))')" || {
    echo "error: $python cannot import torch; set COTNAV_PYTHON to a Python with PyTorch $want" >&2
    exit 1
  }
  have="${torch%%$'\n'*}"
  torch_lib="${torch#*$'\n'}"
  if [ "$have" != "$want" ]; then
    echo "error: $prebuilt was linked against torch $want, but $python has torch $have; make the pack with scripts/gpu-pack.sh --torch ${have%%+*} (and --index of that build)" >&2
    exit 1
  fi
  nvidia="$(find "$(dirname "$(dirname "$torch_lib")")/nvidia" -type d -name lib 2>/dev/null | paste -sd: || true)"
  export LD_LIBRARY_PATH="$torch_lib${nvidia:+:$nvidia}${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  if ! "$python" -c 'import segmentation_models_pytorch' 2>/dev/null; then
    "$python" -m pip install --quiet --no-index --no-deps --no-compile --target "$pack/site" "$pack"/wheels/*.whl
    export PYTHONPATH="$pack/site${PYTHONPATH:+:$PYTHONPATH}"
  fi
  export COTNAV_PYTHON="$python"
  cores="$(nproc)"
  export OMP_NUM_THREADS="${OMP_NUM_THREADS:-$cores}"
  if [ -z "$asymformer" ] && [ -d "$pack/asymformer" ]; then
    asymformer="$pack/asymformer"
  fi
  bin="$pack/bin"
  echo "prebuilt binaries of commit $(cat "$pack/commit" 2>/dev/null || echo unknown) against torch $have ($torch_lib)" | tee "$out/pack.txt"
else
  bash scripts/setup-python.sh
  export COTNAV_LIBTORCH="${COTNAV_CUDA_LIBTORCH:-$HOME/.cache/cotnav-libtorch-cuda}"
  bash scripts/setup-libtorch.sh --cuda
  # shellcheck disable=SC1091
  source "$COTNAV_LIBTORCH/env.sh"
  export CARGO_TARGET_DIR="${COTNAV_CUDA_TARGET:-$HOME/.cache/cotnav-target-cuda}"
  cargo build --release -p cotnav-cli --features tch
  bin="$CARGO_TARGET_DIR/release"
fi
train_official=()
if [ -n "$asymformer" ]; then
  train_official=(--asymformer-src "$asymformer")
fi
official=("${train_official[@]}" "${official[@]}")

failed=()
step() {
  local name="$1"
  shift
  echo "== $name: $*"
  if ! "$@" 2>&1 | tee "$out/$name"; then
    failed+=("$name")
  fi
}
step bench-train.md "$bin/cotnav" bench train --device cuda --size paper --height 480 --width 640 \
  "${train_official[@]}"
step bench-model.md "$bin/cotnav" bench model --backend tch --device cuda --size paper --runs 10 \
  "${official[@]}"
step demo.txt "$bin/train" --config configs/demo.toml --set 'backend="tch"' --set 'device="cuda"' \
  --set "output_dir=\"$runs\""
cp "$runs/demo/report.md" "$out/demo-report.md" 2>/dev/null || failed+=(demo-report.md)
if [ ${#failed[@]} -gt 0 ]; then
  echo "failed: ${failed[*]} (their output is in $out/)" >&2
  exit 1
fi
echo "figures in $out/"
