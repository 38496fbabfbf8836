#!/usr/bin/env bash
# tools/check-deps.sh must fail, naming the package, when a package the build uses is dropped
# from the install list (libeigen3-dev: every build configuration uses Eigen).
#   bash tests/setup/check_deps_test.sh BUILD_DIR
set -uo pipefail
cd "$(dirname "$0")/../.."
out=$(bash tools/check-deps.sh "$1" --without libeigen3-dev)
rc=$?
echo "$out"
if [ $rc -ne 1 ]; then echo "FAIL: expected exit status 1 without libeigen3-dev, got $rc"; exit 1; fi
if ! grep -q "^  libeigen3-dev: [0-9]* file(s), e.g. /usr/" <<<"$out"; then
  echo "FAIL: the report does not name libeigen3-dev and one of its files"; exit 1
fi
echo "PASS"
