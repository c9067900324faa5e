#!/usr/bin/env bash
# Installs bimanual with its test extras and runs every test: the C++ core's GoogleTest suite
# (ctest), the Python suite (pytest), the examples, and a C++ program that links the installed
# CMake package.
# Needs a C++17 compiler, CMake >= 3.22, Ninja and GoogleTest (Debian: g++ cmake ninja-build
# libgtest-dev). Run from anywhere: bash tests/run.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

echo "== pip install .[test]"
"$PY" -m pip install --quiet ".[test]"

echo "== C++ core: build and ctest"
cmake -S . -B build/cpp -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DPython_EXECUTABLE="$(command -v "$PY")" >/dev/null
cmake --build build/cpp --parallel 2
ctest --test-dir build/cpp --output-on-failure

echo "== pytest"
# Run outside the source tree so that the installed package (with its C++ benchmark binary) is
# the one under test.
(cd tests/python && "$PY" -m pytest -q -p no:cacheprovider)

echo "== examples"
for example in examples/*.py; do
  echo "-- $example"
  "$PY" "$example"
done
"$PY" -m bimanual.cli example >/dev/null

echo "== C++ package: install and link examples/cpp against find_package(bimanual)"
cmake --install build/cpp --prefix build/install >/dev/null
cmake -S examples/cpp -B build/example -G Ninja -DCMAKE_PREFIX_PATH="$PWD/build/install" \
  -DPython_EXECUTABLE="$(command -v "$PY")" >/dev/null
cmake --build build/example >/dev/null
./build/example/paper_planar_q0
echo "== all tests passed"
