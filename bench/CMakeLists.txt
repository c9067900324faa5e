# The benchmark binary of issue 5: per-step cost of the analytic controller against the same
# problem solved as a dense KKT system and as a ProxSuite dense QP, with a heap-allocation counter.
# Built from the top-level project with -DBIMANUAL_BUILD_BENCHMARKS=ON (`pip install .` does, and
# ships it in the package's bin/); `bimanual bench` feeds it workloads (python/bimanual/bench/).
#
# A plain timing loop with its own JSON output rather than Google Benchmark: every method must be
# timed per control step over the same sequence of states (warm starts follow the motion), split
# into the shared Pinocchio terms and the solve, and checked for the same tau, which Google
# Benchmark's fixture model does not express without as much glue as the loop itself.

# ProxSuite's dense solver is header-only. Its CMake config also wants cereal (serialization),
# which the `proxsuite` wheel does not ship: find the headers directly.
find_path(BIMANUAL_PROXSUITE_INCLUDE_DIR proxsuite/proxqp/dense/dense.hpp
          HINTS ${CMAKE_PREFIX_PATH} PATH_SUFFIXES include)

add_executable(bimanual_bench bimanual_bench.cpp ${PROJECT_SOURCE_DIR}/tests/cpp/alloc_counter.cpp)
target_include_directories(bimanual_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
target_link_libraries(bimanual_bench PRIVATE bimanual::bimanual)
target_compile_options(bimanual_bench PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wno-unused-parameter -fno-builtin>)
if(BIMANUAL_PROXSUITE_INCLUDE_DIR)
  message(STATUS "bimanual bench: ProxSuite headers in ${BIMANUAL_PROXSUITE_INCLUDE_DIR}")
  target_include_directories(bimanual_bench SYSTEM PRIVATE ${BIMANUAL_PROXSUITE_INCLUDE_DIR})
  target_compile_definitions(bimanual_bench PRIVATE BIMANUAL_BENCH_HAVE_PROXSUITE=1)
else()
  message(STATUS "bimanual bench: ProxSuite headers not found; the proxsuite_cpp rows will be skipped")
endif()
target_compile_definitions(bimanual_bench PRIVATE
  BIMANUAL_BENCH_COMPILER="${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}"
  BIMANUAL_BENCH_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
# The allocator replacement stays a translation unit of its own (also under CMAKE_UNITY_BUILD).
set_source_files_properties(${PROJECT_SOURCE_DIR}/tests/cpp/alloc_counter.cpp PROPERTIES
                            SKIP_UNITY_BUILD_INCLUSION ON)

# The cost of the Pinocchio terms alone, by each bimanual::TermsAlgorithm (issue 10): which
# sequence of Pinocchio algorithms computeRobotTerms uses, and why. Shipped next to bimanual_bench.
add_executable(bimanual_terms_bench bimanual_terms_bench.cpp
                                    ${PROJECT_SOURCE_DIR}/tests/cpp/alloc_counter.cpp)
target_include_directories(bimanual_terms_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
target_link_libraries(bimanual_terms_bench PRIVATE bimanual::bimanual)
target_compile_options(bimanual_terms_bench PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wno-unused-parameter -fno-builtin>)
target_compile_definitions(bimanual_terms_bench PRIVATE
  BIMANUAL_BENCH_COMPILER="${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}"
  BIMANUAL_BENCH_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
if(BIMANUAL_BUILD_PYTHON)
  # In the wheel: bimanual/bin/bimanual_terms_bench, finding libpinocchio*.so as bimanual_bench
  # does.
  set_target_properties(bimanual_terms_bench PROPERTIES
                        INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib")
  install(TARGETS bimanual_terms_bench RUNTIME DESTINATION bimanual/bin)
endif()
