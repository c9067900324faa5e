#!/usr/bin/env bash
# Installs bimanual with its test extras and runs every test: the C++ core's GoogleTest suite
# (ctest), the Python suite (pytest), the examples, and a C++ program that links the installed
# CMake package.
# Needs a C++17 compiler, CMake >= 3.22, Ninja and GoogleTest (Debian: g++ cmake ninja-build
# libgtest-dev). Run from anywhere: bash tests/run.sh
#
# The C++ tests and pip's build of the package share one build folder (build/cpp), so that the
# core compiles once: the build requirements and dependencies come first, then CMake builds the
# core, the extension, the benchmark and the tests, and pip (without build isolation) reuses it.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
# pip's build compiles with Python's own compiler (sysconfig CC, CXX): the same for CMake's build,
# or the shared folder would be rebuilt from scratch.
export CC=${CC:-$("$PY" -c "import sysconfig; print((sysconfig.get_config_var('CC') or 'cc').split()[0])")}
export CXX=${CXX:-$("$PY" -c "import sysconfig; print((sysconfig.get_config_var('CXX') or 'c++').split()[0])")}

echo "== pip install the build requirements and the dependencies (pyproject.toml)"
"$PY" -m pip install --quiet "tomli>=1.1"
mapfile -t requirements < <("$PY" - <<'PYTHON'
try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib
with open("pyproject.toml", "rb") as f:
    doc = tomllib.load(f)
for r in (doc["build-system"]["requires"] + doc["project"]["dependencies"]
          + doc["project"]["optional-dependencies"]["test"]):
    print(r)
PYTHON
)
"$PY" -m pip install --quiet "${requirements[@]}"

echo "== C++ core: build and ctest"
cmake -S . -B build/cpp -G Ninja -DCMAKE_BUILD_TYPE=Release -DBIMANUAL_BUILD_PYTHON=ON \
  -DBIMANUAL_BUILD_BENCHMARKS=ON -DPython_EXECUTABLE="$(command -v "$PY")" >/dev/null
cmake --build build/cpp --parallel 2
ctest --test-dir build/cpp --output-on-failure
cmake --install build/cpp --prefix build/install >/dev/null  # the C++ package, for the end

echo "== pip install .[test] (from build/cpp)"
"$PY" -m pip install --quiet --no-build-isolation --config-settings=build-dir="$PWD/build/cpp" ".[test]"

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

echo "== C++ package: link examples/cpp against the installed find_package(bimanual)"
cmake -S examples/cpp -B build/example -G Ninja -DCMAKE_PREFIX_PATH="$PWD/build/install" \
  -DPython_EXECUTABLE="$(command -v "$PY")" >/dev/null
cmake --build build/example >/dev/null
./build/example/paper_planar_q0
echo "== all tests passed"
