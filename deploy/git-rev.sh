#!/usr/bin/env bash
# The revision build.rs records, for a build outside the checkout (the Containerfile's
# --build-arg POMONA_GIT_REV): the commit, with -modified when the sources differ from it.
set -euo pipefail
cd "$(dirname "$0")/.."
rev=$(git rev-parse --short=12 HEAD)
if [ -n "$(git status --porcelain --untracked-files=no -- src Cargo.toml Cargo.lock build.rs)" ]; then
    rev="$rev-modified"
fi
echo "$rev"
