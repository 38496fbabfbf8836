#!/usr/bin/env bash
# Fails when the build used a file of a Debian package that tools/install-deps.sh does not pull in
# through Depends alone: a fresh machine installs the list with --no-install-recommends, so such a
# file is there only by chance on this machine (CI would pass, a new user's configure would not).
#   bash tools/check-deps.sh [BUILD_DIR] [--without PKG]...
# What counts as used: every path under /usr that CMake cached (package configs, libraries,
# include dirs), every include dir and library on a compile or link line, and, once the build has
# run, every header the compiler read (the .o.d / .obj.d dependency files). --without PKG drops PKG from
# the list first (the suite's own test that the check can fail).
set -euo pipefail
cd "$(dirname "$0")/.."
build=build
without=()
while [ $# -gt 0 ]; do
  case "$1" in
    --without) without+=("$2"); shift 2 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) build="$1"; shift ;;
  esac
done
[ -f "$build/CMakeCache.txt" ] || { echo "check-deps: $build/CMakeCache.txt not found (configure first)" >&2; exit 2; }

# the install list, minus --without
mapfile -t listed < <(bash tools/install-deps.sh --list)
packages=()
for p in "${listed[@]}"; do
  keep=1
  for w in "${without[@]}"; do [ "$p" = "$w" ] && keep=0; done
  [ $keep -eq 1 ] && packages+=("$p")
done

# what the list pulls in through Depends / PreDepends (every installed package apt reaches)
used=""
owners=""
closure=$(mktemp)
trap 'rm -f "$closure" "$used" "$owners"' EXIT
{
  printf '%s\n' "${packages[@]}"
  apt-cache depends --recurse --installed --no-recommends --no-suggests --no-conflicts --no-breaks \
    --no-replaces --no-enhances "${packages[@]}" 2>/dev/null | awk '/^[a-z0-9]/ {print $1}'
} | sed 's/:.*//' | sort -u >"$closure"

# the files the configure step and the build used
used=$(mktemp)
{
  sed -n 's|^[A-Za-z0-9_]*\(:[A-Z]*\)\?=\(/usr/[^;]*\)$|\2|p' "$build/CMakeCache.txt"
  # (each source may match nothing, e.g. a cross build's link lines: that is not a failure)
  { find "$build" -name flags.make -path '*CMakeFiles*' -exec grep -ho -- '-I/usr/[^ ]*\|-isystem /usr/[^ ]*' {} + || true; } |
    sed 's/^-isystem //; s/^-I//'
  find "$build" -name link.txt -path '*CMakeFiles*' -exec grep -ho '/usr/[^ ]*' {} + || true
  find "$build" \( -name '*.o.d' -o -name '*.obj.d' \) -path '*CMakeFiles*' -exec cat {} + | tr ' \\' '\n\n' | { grep '^/usr/' || true; }
} | grep -v '^/usr/bin/\|^/usr/lib/gcc/' | sort -u >"$used"

# file -> owning packages, from dpkg's own lists (with usrmerge a file may be listed without /usr)
owners=$(mktemp)
awk -v used="$used" '
  BEGIN { while ((getline f < used) > 0) { want[f] = 1; if (f ~ /^\/usr\//) alt[substr(f, 5)] = f } }
  FNR == 1 { pkg = FILENAME; sub(/.*\//, "", pkg); sub(/\.list$/, "", pkg); sub(/:.*/, "", pkg) }
  ($0 in want) { print $0, pkg }
  ($0 in alt) { print alt[$0], pkg }
' /var/lib/dpkg/info/*.list | sort -u >"$owners"

# a used file is fine when one of its owners is in the closure; files no package owns are not ours.
# One line per package set: how many files, and one of them.
missing=$(awk -v closure="$closure" '
  BEGIN { while ((getline p < closure) > 0) ok[p] = 1 }
  { owned[$1] = owned[$1] " " $2; if ($2 in ok) good[$1] = 1 }
  END {
    for (f in owned) if (!(f in good)) { o = substr(owned[f], 2); n[o]++; if (!(o in ex) || f < ex[o]) ex[o] = f }
    for (o in n) printf "  %s: %d file(s), e.g. %s\n", o, n[o], ex[o]
  }
' "$owners" | sort)
if [ -n "$missing" ]; then
  echo "check-deps: the build used files of packages that tools/install-deps.sh does not pull in"
  echo "through Depends (a fresh machine will not have them; add the package to the list):"
  echo "$missing"
  exit 1
fi
echo "check-deps: $(wc -l <"$used") files used by the build, all from the $(wc -l <"$closure") packages the install list pulls in"
