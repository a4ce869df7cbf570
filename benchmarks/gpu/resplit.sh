#!/usr/bin/env bash
# After ../shared/gpu/stage.sh (from the project root): cut the compressed Warp library
# into three slices instead of two, so that each transfer to the GPU machine carries a
# share of SLICE MiB (default 36) beside a working tree that holds run folders (one transfer carries
# at most 64 MiB, tree included):
#   .gpu/p1   slice 00 (SLICE MiB) call 1: mkdir -p /root/stage && cp .gpu/p1/* /root/stage/
#   .gpu/p1b  slice 01 (SLICE MiB) call 2: cp .gpu/p1b/* /root/stage/
#   .gpu/p2   the wheels and sources (~33 MiB)
#                                 call 3: bash .gpu/p2/unstage.sh && export PYTHONPATH=/tmp/site:$PWD && …
# Calls 2 and 3 must follow at once (the machine stays warm ~30 s between commands).
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
[ -f .gpu/p1/warp.so.xz.00 ] || { echo "run ../shared/gpu/stage.sh first" >&2; exit 1; }
tmp=$(mktemp -d)
cat .gpu/p1/warp.so.xz.00 .gpu/p2/warp.so.xz.0[1-9] > "$tmp/warp.so.xz"
size=$(stat -c %s "$tmp/warp.so.xz")
rm -f .gpu/p1/warp.so.xz.* .gpu/p2/warp.so.xz.*; mkdir -p .gpu/p1b; rm -f .gpu/p1b/*
# 36 + 36 + ~2 MiB; p2 also holds ~33 MiB of wheels. The tracked tree is ~27 MiB (2026-12-21):
# keep SLICE + the tree under 64 MiB (`git ls-files -z | xargs -0 du -cb | tail -1`).
(cd "$tmp" && split -b "${SLICE:-36}m" -d warp.so.xz part.)
mv "$tmp/part.00" .gpu/p1/warp.so.xz.00
mv "$tmp/part.01" .gpu/p1b/warp.so.xz.01
for f in "$tmp"/part.0[2-9]; do [ -e "$f" ] && mv "$f" ".gpu/p2/warp.so.xz.${f##*.}"; done
rm -rf "$tmp"
# unstage.sh joins /root/stage's slices with its own, in slice order.
sed -i 's#^cat /root/stage/warp.so.xz.00 "$here"/warp.so.xz.0\[1-9\] | xz -d > /tmp/warp.so$#cat /root/stage/warp.so.xz.0[0-1] $(ls "$here"/warp.so.xz.0[2-9] 2>/dev/null) | xz -d > /tmp/warp.so#' .gpu/p2/unstage.sh
grep -q 'warp.so.xz.0\[0-1\]' .gpu/p2/unstage.sh || { echo "unstage.sh not as expected; join the slices by hand" >&2; exit 1; }
echo "warp.so.xz: $size bytes in slices"
du -sh .gpu/p1 .gpu/p1b .gpu/p2
