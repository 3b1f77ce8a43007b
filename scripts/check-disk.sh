#!/usr/bin/env bash
# Says how much room the disk under the build folder has before a build starts, and stops with
# a clear message where it has too little: a linker that runs out of room mid-write dies of a
# bus error (SIGBUS) that names no disk at all. A cold build of the workspace, its LibTorch
# build and the Python environment take about 20 GiB. A warm one relinks every executable a
# change reaches: after a change to every crate's dependencies that is a new set of them,
# 2.2 GiB for the workspace and 0.5 GiB for its LibTorch tests (measured in stop 41), so the
# floor is 4 GiB. Run scripts/prune-target.sh first to take the old sets out.
set -euo pipefail
dir="${1:?usage: check-disk.sh BUILD_DIR}"
mkdir -p "$dir"
need_mib="${COTNAV_MIN_FREE_MIB:-4096}"
free_mib=$(df -Pm "$dir" | awk 'NR == 2 { print $4 }')
echo "free disk under $dir: $free_mib MiB"
if [ "$free_mib" -lt "$need_mib" ]; then
  echo "error: only $free_mib MiB free under $dir, expected at least $need_mib MiB (COTNAV_MIN_FREE_MIB) for the build to link; free some space (old runs/ checkpoints, target folders) and rerun" >&2
  exit 1
fi
if [ "$free_mib" -lt 20480 ]; then
  echo "warning: under 20 GiB free under $dir: a cold build may run out of room" >&2
fi
