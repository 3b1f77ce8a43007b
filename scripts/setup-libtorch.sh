#!/usr/bin/env bash
# Prepares LibTorch (PyTorch 2.9.0, the version tch 0.22 binds) for cotnav's `tch` backend and
# writes an environment file to source before building or running with `--features tch`.
#
#   bash scripts/setup-libtorch.sh          # CPU: the slim install (no CUDA kernels, ~0.9 GB)
#   bash scripts/setup-libtorch.sh --cuda   # a machine with an NVIDIA GPU: the full CUDA build
#   source ~/.cache/cotnav-libtorch/env.sh
#   cargo build --release -p cotnav-cli --features tch
#
# CPU recipe: the PyPI wheel of torch 2.9.0 without its dependencies, plus the two small NVIDIA
# packages libtorch_cpu.so is linked against (CUDA runtime and CUPTI, loaded but unused on CPU).
# tch links libtorch_cuda when it finds it in the lib folder, so the build links against a folder
# holding every library of the wheel except libtorch_cuda*. The environment file sets
# OMP_NUM_THREADS to the core count: LibTorch's OpenMP pool is what makes it fast on CPU.
#
# The PyTorch install lives in ${COTNAV_VENV:-$HOME/.cache/cotnav-venv} (shared with the test
# environment of scripts/setup-python.sh, which already holds torch 2.9.0), the link folder and
# env.sh in ${COTNAV_LIBTORCH:-$HOME/.cache/cotnav-libtorch}.
set -euo pipefail
cuda=0
case "${1:-}" in
  --cuda) cuda=1 ;;
  "") ;;
  *) echo "usage: $0 [--cuda]" >&2; exit 2 ;;
esac
venv="${COTNAV_VENV:-$HOME/.cache/cotnav-venv}"
out="${COTNAV_LIBTORCH:-$HOME/.cache/cotnav-libtorch}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
pip=("$venv/bin/pip" install --quiet --disable-pip-version-check)
if [ "$cuda" = 1 ]; then
  "${pip[@]}" torch==2.9.0
else
  "${pip[@]}" --no-deps torch==2.9.0 nvidia-cuda-runtime-cu12==12.8.90 nvidia-cuda-cupti-cu12==12.8.90
fi
site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
torch="$site/torch"
if [ ! -f "$torch/lib/libtorch_cpu.so" ]; then
  echo "error: $torch/lib/libtorch_cpu.so not found after installing torch 2.9.0" >&2
  exit 1
fi
rm -rf "$out.tmp"
mkdir -p "$out.tmp/lib"
ln -s "$torch/include" "$out.tmp/include"
for lib in "$torch"/lib/*.so*; do
  name="$(basename "$lib")"
  if [ "$cuda" = 0 ] && [[ "$name" == libtorch_cuda* ]]; then
    continue
  fi
  ln -s "$lib" "$out.tmp/lib/$name"
done
runtime="$site/nvidia/cuda_runtime/lib:$site/nvidia/cuda_cupti/lib"
if [ "$cuda" = 1 ]; then
  runtime="$(find "$site/nvidia" -maxdepth 2 -name lib -type d | paste -sd:)"
fi
cores="$(nproc)"
cat > "$out.tmp/env.sh" <<ENV
# Written by scripts/setup-libtorch.sh: source before building or running cotnav with --features tch.
export LIBTORCH="$out"
export LIBTORCH_CXX11_ABI=1
export LD_LIBRARY_PATH="$out/lib:$runtime\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
export OMP_NUM_THREADS="\${OMP_NUM_THREADS:-$cores}"
ENV
rm -rf "$out"
mv "$out.tmp" "$out"
echo "libtorch ($([ "$cuda" = 1 ] && echo cuda || echo cpu)): $out; now: source $out/env.sh"
