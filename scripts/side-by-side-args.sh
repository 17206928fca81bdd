# Shared by the side-by-side benchmark scripts (sourced, not run): their arguments
#   OLD_BIN OLD_CHECKOUT NEW_BIN NEW_CHECKOUT [ROUNDS]
# as absolute paths in old_bin, old_dir, new_bin, new_dir; rounds (default $default_rounds);
# a temporary folder $tmp removed on exit. Without four arguments: the caller's usage, exit 2.
set -euo pipefail
[ $# -ge 4 ] || { sed -n "2,${usage_lines}p" "$0"; exit 2; }
abs() { (cd "$(dirname "$1")" && echo "$PWD/$(basename "$1")"); }
old_bin=$(abs "$1"); old_dir=$(cd "$2" && pwd); new_bin=$(abs "$3"); new_dir=$(cd "$4" && pwd)
rounds=${5:-$default_rounds}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
