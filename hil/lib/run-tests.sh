#!/usr/bin/env bash
# Runs finished test binaries one after the other, like `cargo test` does, and fails if any
# fails. hil/test runs it through hil/vcan-test (so possibly inside user-mode Linux, where
# nothing may be compiled). Arguments: test binaries, then optionally `--` and libtest options.
set -uo pipefail
bins=()
while [[ $# -gt 0 && "$1" != -- ]]; do
    bins+=("$1")
    shift
done
[[ $# -eq 0 ]] || shift
failed=()
for bin in "${bins[@]}"; do
    name="$(basename "$bin")"
    printf '     Running tests/%s.rs (%s)\n' "${name%-*}" "$bin"
    "$bin" "$@" || failed+=("${name%-*}")
done
if [[ ${#failed[@]} -gt 0 ]]; then
    printf 'error: test failed in: %s\n' "${failed[*]}"
    exit 101
fi
