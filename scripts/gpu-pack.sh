#!/usr/bin/env bash
# Builds cotnav's LibTorch binaries for a GPU machine that has PyTorch but neither network access
# nor Rust (a cluster node, a lent test machine), on a machine that has both but needs no GPU.
#
#   bash scripts/gpu-pack.sh [--torch 2.11.0] [--python 3.12] [--index URL]
#                            [--asymformer-src CHECKOUT] [--out FILE]
#   # copy FILE (and this checkout) to the GPU machine, then there:
#   bash scripts/cuda-check.sh --prebuilt FILE
#
# --torch and --python are the GPU machine's (`python3 -c 'import torch; print(torch.__version__)'`);
# --index is the wheel index that build came from (PyPI's torch 2.11.0 is the CUDA 13.0 build;
# https://download.pytorch.org/whl/cu128 and the like hold the others). The binaries are linked
# against that wheel's LibTorch and run on the GPU machine against its own copy, which must be the
# same build: cuda-check.sh compares the versions before it runs anything.
#
# 1. pip downloads that torch wheel (no dependencies: the CUDA libraries are needed to run, not to
#    link, so the link allows their symbols undefined) and unpacks its lib/ and include/;
# 2. the CLI (`cotnav` and `train`) is built with `--features tch` against it, in a target folder
#    of its own, without debug information;
# 3. FILE (default gpu-pack/cotnav-gpu.tar.xz) gets bin/cotnav, bin/train, torch-version, commit
#    (this checkout's), the segmentation_models_pytorch wheel of the U-Net twins (pure Python; its
#    dependencies are PyTorch's usual company) and, with --asymformer-src, the official
#    AsymFormer's Python files for the B0_T twin. It is written to a temporary name and renamed.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
torch_version=2.11.0
python_version=3.12
index=()
asymformer=""
out=gpu-pack/cotnav-gpu.tar.xz
usage="usage: $0 [--torch VERSION] [--python X.Y] [--index URL] [--asymformer-src CHECKOUT] [--out FILE]"
while [ $# -gt 0 ]; do
  [ $# -ge 2 ] || { echo "$1 needs a value; $usage" >&2; exit 2; }
  case "$1" in
    --torch) torch_version="$2" ;;
    --python) python_version="$2" ;;
    --index) index=(--index-url "$2") ;;
    --asymformer-src) asymformer="$2" ;;
    --out) out="$2" ;;
    *) echo "$usage" >&2; exit 2 ;;
  esac
  shift 2
done
if [ -n "$asymformer" ] && [ ! -f "$asymformer/src/AsymFormer.py" ]; then
  echo "error: --asymformer-src $asymformer: no src/AsymFormer.py there (a checkout of Fourier7754/AsymFormer)" >&2
  exit 2
fi

cache="${COTNAV_GPU_PACK_CACHE:-$HOME/.cache/cotnav-gpu-pack}"
# One unpacked LibTorch per version, Python and index (the index's last path part: cu128, ...).
tag="torch-$torch_version-py$python_version"
if [ ${#index[@]} -gt 0 ]; then
  tag="$tag-$(basename "${index[1]}")"
fi
libtorch="$cache/$tag/torch"
pip_download=(python3 -m pip download --quiet --disable-pip-version-check --no-deps
  --only-binary=:all: --python-version "$python_version" --implementation cp
  --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64)
if [ ! -f "$libtorch/lib/libtorch_cpu.so" ]; then
  rm -rf "$cache/$tag.tmp"
  mkdir -p "$cache/$tag.tmp/wheel"
  "${pip_download[@]}" "${index[@]}" -d "$cache/$tag.tmp/wheel" "torch==$torch_version"
  python3 - "$cache/$tag.tmp" <<'PY'
import pathlib, sys, zipfile
folder = pathlib.Path(sys.argv[1])
(wheel,) = (folder / "wheel").glob("torch-*.whl")
with zipfile.ZipFile(wheel) as archive:
    for name in archive.namelist():
        if name.startswith(("torch/lib/", "torch/include/")) or name == "torch/version.py":
            archive.extract(name, folder)
wheel.unlink()
(folder / "wheel").rmdir()
PY
  rm -rf "$cache/$tag"
  mv "$cache/$tag.tmp" "$cache/$tag"
fi
full_version="$(python3 -c 'import runpy, sys; print(runpy.run_path(sys.argv[1])["__version__"])' "$libtorch/version.py")"
if [ ! -f "$libtorch/lib/libtorch_cuda.so" ]; then
  echo "error: torch $full_version has no libtorch_cuda.so: a CPU wheel; name a CUDA build's index with --index" >&2
  exit 1
fi

echo "building cotnav against LibTorch $full_version ($libtorch)"
export LIBTORCH="$libtorch" LIBTORCH_CXX11_ABI=1
export CARGO_TARGET_DIR="${COTNAV_GPU_PACK_TARGET:-$HOME/.cache/cotnav-target-gpu-pack}"
export CARGO_PROFILE_RELEASE_DEBUG=false
export RUSTFLAGS="-C link-arg=-Wl,--allow-shlib-undefined"
cargo build --release -p cotnav-cli --features tch

stage="$(mktemp -d)"
trap 'rm -rf "$stage"' EXIT
mkdir -p "$stage/bin" "$stage/wheels"
for bin in cotnav train; do
  objcopy --strip-debug "$CARGO_TARGET_DIR/release/$bin" "$stage/bin/$bin"
done
echo "$full_version" > "$stage/torch-version"
git describe --always --dirty > "$stage/commit" 2>/dev/null || echo unknown > "$stage/commit"
"${pip_download[@]}" -d "$stage/wheels" segmentation-models-pytorch==0.6.0
if [ -n "$asymformer" ]; then
  mkdir -p "$stage/asymformer"
  (cd "$asymformer" && find . -name '*.py' -not -path './.git/*' -print0 | xargs -0 cp --parents -t "$stage/asymformer")
fi
mkdir -p "$(dirname "$out")"
tar -C "$stage" -cJf "$out.tmp" .
mv "$out.tmp" "$out"
echo "$out: $(du -h "$out" | cut -f1), for a GPU machine with torch $full_version (Python $python_version)"
