#!/usr/bin/env bash
# The training and inference figures on an NVIDIA GPU, beside PyTorch on the same GPU, in one go:
# on a machine with a GPU, its driver and network access (pip fetches the CUDA LibTorch).
#
#   bash scripts/cuda-check.sh [--asymformer-src CHECKOUT] [--dformer-src CHECKOUT]
#                              [--cmx-src CHECKOUT] [--out DIR]
#
# 1. the test Python environment (scripts/setup-python.sh: PyTorch 2.9.0, CUDA 12.8 build, and
#    segmentation_models_pytorch for the twins) and the CUDA LibTorch (scripts/setup-libtorch.sh
#    --cuda) in a folder of its own, so the slim CPU LibTorch of scripts/test-tch.sh stays;
# 2. the LibTorch build of the CLI in a target folder of its own;
# 3. `cotnav bench train --device cuda` at 480x640 (U-Net paper, and AsymFormer B0_T beside the
#    official one with --asymformer-src), `cotnav bench model --backend tch --device cuda` for the
#    paper networks (the official AsymFormer, DFormer and CMX with their checkouts), and the
#    README's main job on CUDA (`train --config configs/demo.toml` with backend tch, device cuda).
#
# Each figure goes to the terminal and to DIR (default cuda-check/): gpu.txt (nvidia-smi),
# bench-train.md, bench-model.md, demo.txt.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out=cuda-check
official=()
while [ $# -gt 0 ]; do
  case "$1" in
    --asymformer-src | --dformer-src | --cmx-src)
      [ $# -ge 2 ] || { echo "$1 needs a checkout" >&2; exit 2; }
      official+=("$1" "$2")
      shift 2
      ;;
    --out)
      [ $# -ge 2 ] || { echo "--out needs a folder" >&2; exit 2; }
      out="$2"
      shift 2
      ;;
    *)
      echo "usage: $0 [--asymformer-src CHECKOUT] [--dformer-src CHECKOUT] [--cmx-src CHECKOUT] [--out DIR]" >&2
      exit 2
      ;;
  esac
done
train_official=()
for ((i = 0; i < ${#official[@]}; i += 2)); do
  if [ "${official[i]}" = --asymformer-src ]; then
    train_official=(--asymformer-src "${official[i + 1]}")
  fi
done
if ! nvidia-smi -L >/dev/null 2>&1; then
  echo "error: nvidia-smi finds no NVIDIA GPU; this check needs one" >&2
  exit 1
fi
mkdir -p "$out"
nvidia-smi | tee "$out/gpu.txt"

bash scripts/setup-python.sh
export COTNAV_LIBTORCH="${COTNAV_CUDA_LIBTORCH:-$HOME/.cache/cotnav-libtorch-cuda}"
bash scripts/setup-libtorch.sh --cuda
# shellcheck disable=SC1091
source "$COTNAV_LIBTORCH/env.sh"
export CARGO_TARGET_DIR="${COTNAV_CUDA_TARGET:-$HOME/.cache/cotnav-target-cuda}"
cargo build --release -p cotnav-cli --features tch
bin="$CARGO_TARGET_DIR/release"

"$bin/cotnav" bench train --device cuda --size paper --height 480 --width 640 \
  "${train_official[@]}" | tee "$out/bench-train.md"
"$bin/cotnav" bench model --backend tch --device cuda --size paper --runs 10 \
  "${official[@]}" | tee "$out/bench-model.md"
"$bin/train" --config configs/demo.toml --set 'backend="tch"' --set 'device="cuda"' \
  --set "output_dir=\"$out/runs\"" | tee "$out/demo.txt"
echo "figures in $out/"
