#!/usr/bin/env bash
# The image's build steps, in one place: builds the headless pomona (`--no-default-features`:
# no window, no GPU) and lays out what the image holds under PREFIX (default /pomona):
#   PREFIX/bin/pomona, PREFIX/assets/, PREFIX/scenes/
# The Containerfile runs it; `.ci/run` runs it on the plain machine into a temporary folder and
# runs an episode from there, so the steps are proved where no container builder exists.
# Needs Rust and a C compiler, nothing else. In a shared target folder it leaves the headless
# binary as target/release/pomona (`cargo build --release` brings the viewer's back).
set -euo pipefail
prefix=${1:-/pomona}
mkdir -p "$prefix"
prefix=$(cd "$prefix" && pwd)
cd "$(dirname "$0")/.."
cargo build --release --no-default-features --locked --bin pomona
target=${CARGO_TARGET_DIR:-target}
mkdir -p "$prefix/bin"
install -m 755 "$target/release/pomona" "$prefix/bin/pomona"
rm -rf "$prefix/assets" "$prefix/scenes"
cp -r assets scenes "$prefix/"
echo "pomona image tree in $prefix: $(du -sh "$prefix" | cut -f1)"
