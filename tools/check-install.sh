#!/usr/bin/env bash
# Installs a built tree into a scratch prefix and builds the examples against it as an outside
# project would, both ways, then runs them and compares with the in-tree examples:
#   CMake:      find_package(topoplan) -> plan_c on topoplan::topoplan (shared, C99),
#               plan_cpp on topoplan::topoplan_static (static, C++17)   (examples/CMakeLists.txt)
#   pkg-config: plan_c with `pkg-config topoplan`, plan_cpp with `pkg-config topoplan-static`
# and checks the shared library: its SONAME, and that it exports tp_* symbols only; and that the
# static library defines no global outside tp_* and namespace tp.
#   bash tools/check-install.sh [BUILD_DIR]      (default build; run by tools/run-tests.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
root=$(pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" >/dev/null
version=$(sed -n 's/^#define TOPOPLAN_VERSION_\(MAJOR\|MINOR\|PATCH\) \([0-9]*\)$/\2/p' capi/topoplan.h | paste -sd.)

# the shared library: SONAME libtopoplan.so.MAJOR.MINOR (0.x), only tp_* exported
so="$prefix/lib/libtopoplan.so.$version"
[ -f "$so" ] || { echo "check-install: $so not installed" >&2; exit 1; }
soname=$(readelf -d "$so" | sed -n 's/.*Library soname: \[\(.*\)\]/\1/p')
want="libtopoplan.so.$(echo "$version" | cut -d. -f1-2)"
[ "$soname" = "$want" ] || { echo "check-install: SONAME '$soname', expected '$want'" >&2; exit 1; }
others=$(nm -D --defined-only "$so" | awk '$2 != "A" {print $3}' | grep -v '^tp_' || true)
[ -z "$others" ] || { echo "check-install: $so exports symbols not named tp_*:" >&2; echo "$others" | head >&2; exit 1; }
count=$(nm -D --defined-only "$so" | grep -c ' tp_')
# the static library: every strong global it defines is tp_* (C) or in namespace tp (C++); a C
# helper left with external linkage would clash with a user's function of the same name
strays=$(nm -C --defined-only -g "$prefix/lib/libtopoplan.a" 2>/dev/null | awk '$2 ~ /^[TDBR]$/ {$1=$2=""; print substr($0, 3)}' |
         grep -v -E '^(tp_|tp::|(vtable|typeinfo|typeinfo name|VTT|guard variable) for tp::)' | sort -u || true)
[ -z "$strays" ] || { echo "check-install: libtopoplan.a defines globals outside tp_* / tp:: :" >&2; echo "$strays" | head >&2; exit 1; }
for f in include/topoplan.h include/topoplan/core/tpw.h lib/libtopoplan.a lib/cmake/topoplan/topoplanConfig.cmake \
         lib/pkgconfig/topoplan.pc lib/pkgconfig/topoplan-static.pc; do
  [ -f "$prefix/$f" ] || { echo "check-install: $f not installed" >&2; exit 1; }
done

# what the in-tree examples print (the reference)
graph=examples/graphs/apartment.json
weights=weights/planner_probs_embedded.tpw
expect_c=$("$build/bin/plan_c" $graph 3 8 $weights)
expect_cpp=$("$build/bin/plan_cpp" $graph 3 8 $weights)
compare() {  # NAME PROGRAM EXPECTED
  local got
  got=$("$2" $graph 3 8 $weights) || { echo "check-install: $1 failed" >&2; exit 1; }
  [ "$got" = "$3" ] || { echo "check-install: $1 prints something else than the in-tree build:" >&2; diff <(echo "$3") <(echo "$got") >&2 || true; exit 1; }
}

# 1. CMake
cmake -S examples -B "$work/cmake" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$work/cmake" -j "$(nproc)" >/dev/null
# (the output is read whole first: `ldd | grep -q` under pipefail fails when grep stops reading early)
libs=$(ldd "$work/cmake/plan_c")
[[ "$libs" == *"$prefix/lib/libtopoplan.so"* ]] ||
  { echo "check-install: the CMake plan_c does not run on the installed shared library:" >&2; echo "$libs" >&2; exit 1; }
compare "plan_c (CMake, shared)" "$work/cmake/plan_c" "$expect_c"
compare "plan_cpp (CMake, static)" "$work/cmake/plan_cpp" "$expect_cpp"

# 2. pkg-config
export PKG_CONFIG_PATH="$prefix/lib/pkgconfig"
mkdir -p "$work/pc"
cc -std=c99 -c examples/graph_json_c.c -o "$work/pc/graph_json_c.o"
# shellcheck disable=SC2046
cc -std=c99 -Wall examples/plan_c.c "$work/pc/graph_json_c.o" $(pkg-config --cflags --libs topoplan) -lm \
  -Wl,-rpath,"$(pkg-config --variable=libdir topoplan)" -o "$work/pc/plan_c"
# shellcheck disable=SC2046
c++ -std=c++17 -Wall examples/plan_cpp.cpp "$work/pc/graph_json_c.o" $(pkg-config --cflags --libs topoplan-static) \
  -o "$work/pc/plan_cpp"
compare "plan_c (pkg-config, shared)" "$work/pc/plan_c" "$expect_c"
compare "plan_cpp (pkg-config, static)" "$work/pc/plan_cpp" "$expect_cpp"
echo "check-install: topoplan $version installs; $soname exports $count tp_* symbols and nothing else;" \
     "plan_c and plan_cpp build against it with CMake and pkg-config and print what the in-tree build prints"
