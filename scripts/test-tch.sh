#!/usr/bin/env bash
# The tests of the LibTorch path: cotnav-kernels built with `--features tch` (the ATen shim's
# convolution, batch-norm and AdamW kernels against PyTorch autograd and torch.optim.AdamW) and
# cotnav-train's LibTorch code (backend choice, a training run against flex's), in a
# target folder of its own so the default build is not rebuilt, with the workspace's `tch-test`
# profile (unoptimised: a third of the release build's time, see Cargo.toml). Installs LibTorch
# first (scripts/setup-libtorch.sh, which needs the Python environment of scripts/setup-python.sh).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup-libtorch.sh
# shellcheck disable=SC1091
source "${COTNAV_LIBTORCH:-$HOME/.cache/cotnav-libtorch}/env.sh"
export CARGO_TARGET_DIR="${COTNAV_TCH_TARGET:-$HOME/.cache/cotnav-target-tch}"
cargo test --profile tch-test -p cotnav-kernels --features tch
# cotnav-train's LibTorch code: the backend's device choice, and a U-Net trained on LibTorch
# against the same U-Net on flex (its other tests run in the default build).
cargo test --profile tch-test -p cotnav-train --features tch --lib -- \
    backend::tests:: step::tests::tch_trains_like_flex
