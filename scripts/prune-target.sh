#!/usr/bin/env bash
# Removes the stale executables from cargo target folders kept between builds (CI's cache).
# Cargo never deletes an old build of a test or binary: every change to a workspace crate's
# dependencies or features leaves the previous ones behind, a few hundred MB each, until the
# disk is full and the linker dies mid-write. Of the executables in <dir>/<profile>/deps
# named NAME-HASH, this removes those whose NAME is no longer a target of the workspace (a
# test file merged or renamed) and, of each NAME, all but the newest, keeping every one
# hard-linked elsewhere (the binaries cargo copied up to <dir>/<profile>); and the half-written
# NAME-HASH.tmp* a killed link leaves, once over an hour old. Removing one that was still
# current costs only its relink: cargo rebuilds what is missing.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# The workspace's target names as they name executables (a dash becomes an underscore).
targets=$(
  cargo metadata --no-deps --offline --format-version 1 |
    python3 -c 'import json, sys
for package in json.load(sys.stdin)["packages"]:
    for target in package["targets"]:
        print(target["name"].replace("-", "_"))' 2>/dev/null
) || {
  # Pruning saves room; it must never be why a build does not run.
  echo "prune: cargo metadata failed, nothing removed" >&2
  exit 0
}
for dir in "$@"; do
  for deps in "$dir"/*/deps; do
    [ -d "$deps" ] || continue
    stale=$(
      {
        # mawk has no interval expressions: the name is all but the last 17 characters.
        find "$deps" -maxdepth 1 -type f -links 1 -perm -u+x -regextype posix-extended \
          -regex '.*/[A-Za-z0-9_]+-[0-9a-f]{16}' -printf '%T@\t%p\n' |
          sort -rn |
          awk -F '\t' -v targets="$targets" '
            BEGIN { n = split(targets, names, "\n"); for (i = 1; i <= n; i++) current[names[i]] = 1 }
            { name = $2; sub(/.*\//, "", name); name = substr(name, 1, length(name) - 17)
              if (!(name in current) || seen[name]++) print $2 }'
        find "$deps" -maxdepth 1 -type f -mmin +60 -regextype posix-extended \
          -regex '.*/[A-Za-z0-9_]+-[0-9a-f]{16}\.tmp[A-Za-z0-9]*'
      }
    )
    if [ -z "$stale" ]; then
      echo "prune: nothing stale under $deps"
      continue
    fi
    mib=$(echo "$stale" | xargs -d '\n' du -cm | tail -1 | cut -f1)
    count=$(echo "$stale" | wc -l)
    echo "$stale" | xargs -d '\n' rm -f
    echo "prune: removed $count stale executables ($mib MiB) under $deps"
  done
done
