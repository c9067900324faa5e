cmake_minimum_required(VERSION 3.22)
project(bimanual VERSION 0.1.0 LANGUAGES CXX)

# Analytic closed-chain inverse dynamics for two arms holding one object
# ([Shahbazi], see docs/references.md). The C++ core builds, tests and installs without Python;
# the Python extension is built on top of it when BIMANUAL_BUILD_PYTHON is ON (pip does that).

option(BIMANUAL_BUILD_TESTS "Build the GoogleTest suite (ctest)" ON)
option(BIMANUAL_BUILD_EXAMPLES "Build the C++ examples" ON)
option(BIMANUAL_BUILD_PYTHON "Build the nanobind extension bimanual._core" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Plain -O2/-O3 only: code linked with the pin wheel's libraries must use Eigen's default
# alignment flags (-march=native changes them and crashes in pinocchio::Model's destructor).

# --- Pinocchio, Eigen and friends from the PyPI wheels (cmeel prefixes) or the system -------------
include(cmake/FindCmeelPrefixes.cmake)
set(Boost_NO_WARN_NEW_VERSIONS ON)  # Boost 1.90 of the wheels is newer than CMake's FindBoost
find_package(Eigen3 REQUIRED)
find_package(pinocchio 4.1 REQUIRED)
# eiquadprog (PyPI `eiquadprog`, a cmeel wheel with its headers, libeiquadprog.so and CMake config)
# solves the small QP of the limits, src/small_qp.cpp; no public header includes it.
find_package(eiquadprog 1.3 CONFIG QUIET)
if(NOT eiquadprog_FOUND)
  message(FATAL_ERROR
    "bimanual: eiquadprog >= 1.3 was not found; the core needs it for the QP of the limits "
    "(src/small_qp.cpp). Install its wheel into the Python that CMake uses "
    "(`python -m pip install eiquadprog==1.3.2`; `pip install .` does it from "
    "pyproject.toml), or add its prefix to CMAKE_PREFIX_PATH.")
endif()

# --- the core library ------------------------------------------------------------------------------
set(BIMANUAL_SOURCES
  src/errors.cpp
  src/status.cpp
  src/object_model.cpp
  src/system_model.cpp
  src/robot_terms.cpp
  src/robot_loading.cpp
  src/model_serialization.cpp
  src/grasp_map.cpp
  src/grasp_jacobian.cpp
  src/combined_dynamics.cpp
  src/projector.cpp
  src/weighted_inverse.cpp
  src/inverse_dynamics.cpp
  src/contact_force.cpp
  src/costs.cpp
  src/force_decomposition.cpp
  src/object_task.cpp
  src/structured_route.cpp
  src/internal_forces.cpp
  src/contact_limits.cpp
  src/small_qp.cpp
  src/force_limits.cpp
  src/controller_limits.cpp
  src/controller.cpp
  src/whole_body.cpp
  src/whole_body_limits.cpp
  src/time_delay_estimation.cpp
  src/object_identification.cpp
  src/wrench_monitor.cpp
  src/joint_estimation.cpp
  src/paper_planar_system.cpp
  src/validation.cpp)

if(BIMANUAL_BUILD_PYTHON)
  # The extension links the core statically: one shared object in the wheel.
  add_library(bimanual STATIC ${BIMANUAL_SOURCES})
  set_target_properties(bimanual PROPERTIES POSITION_INDEPENDENT_CODE ON)
else()
  add_library(bimanual ${BIMANUAL_SOURCES})
endif()
add_library(bimanual::bimanual ALIAS bimanual)
# The installed library finds libpinocchio*.so where it was linked from (e.g. the pin wheel).
set_target_properties(bimanual PROPERTIES INSTALL_RPATH_USE_LINK_PATH ON)
target_include_directories(bimanual PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(bimanual PUBLIC Eigen3::Eigen pinocchio::pinocchio_default
                                PRIVATE pinocchio::pinocchio_parsers eiquadprog::eiquadprog)
target_compile_options(bimanual PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wno-unused-parameter>)

# --- tests and examples ----------------------------------------------------------------------------
# The tests link the core whether it is shared or, with the extension, static (PIC); pip's build
# turns them off in pyproject.toml.
if(BIMANUAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()
option(BIMANUAL_BUILD_BENCHMARKS "Build the benchmark binary bench/bimanual_bench" OFF)
if(BIMANUAL_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(BIMANUAL_BUILD_EXAMPLES AND NOT BIMANUAL_BUILD_PYTHON)
  add_executable(paper_planar_q0 examples/cpp/paper_planar_q0.cpp)
  target_link_libraries(paper_planar_q0 PRIVATE bimanual::bimanual)
endif()

# --- Python extension ------------------------------------------------------------------------------
if(BIMANUAL_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
  find_package(nanobind CONFIG REQUIRED)
  # NOMINSIZE: the binding is compiled at the library's -O3, not nanobind's default -Os. Eigen's
  # templates are instantiated in both translation units and the linker keeps one copy of each;
  # with -Os it could keep the binding's size-optimised copy, and the step called from Python ran
  # about twice slower than the same step in C++.
  nanobind_add_module(_core NB_STATIC NOMINSIZE python/src/core_bindings.cpp
                    python/src/identification_bindings.cpp
                    python/src/monitor_bindings.cpp
                    python/src/joint_estimation_bindings.cpp
                    python/src/whole_body_bindings.cpp)
  target_link_libraries(_core PRIVATE bimanual)
  # Find libpinocchio*.so of the `pin` wheel next to us in site-packages, without LD_LIBRARY_PATH.
  set(_bimanual_rpath "$ORIGIN/../cmeel.prefix/lib")
  if(SKBUILD_STATE STREQUAL "editable")
    # An editable install loads the extension from the build tree: add the absolute folder.
    get_target_property(_pin_lib pinocchio::pinocchio_default IMPORTED_LOCATION_RELEASE)
    get_filename_component(_pin_lib_dir "${_pin_lib}" DIRECTORY)
    list(APPEND _bimanual_rpath "${_pin_lib_dir}")
  endif()
  set_target_properties(_core PROPERTIES INSTALL_RPATH "${_bimanual_rpath}")
  install(TARGETS _core LIBRARY DESTINATION bimanual)
  if(BIMANUAL_BUILD_BENCHMARKS)
    # `bimanual bench` runs the C++ benchmark shipped in the wheel: bimanual/bin/bimanual_bench.
    set_target_properties(bimanual_bench PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib")
    install(TARGETS bimanual_bench RUNTIME DESTINATION bimanual/bin)
  endif()
  nanobind_add_stub(_core_stub MODULE _core OUTPUT _core.pyi
                    PYTHON_PATH $<TARGET_FILE_DIR:_core> DEPENDS _core)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/_core.pyi DESTINATION bimanual)
endif()
if(NOT SKBUILD)
  # --- CMake package for C++ users: find_package(bimanual) ---------------------------------------
  # (not in the wheel; with the extension the core is the static PIC library, which links too)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  install(TARGETS bimanual EXPORT bimanualTargets
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY include/bimanual DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT bimanualTargets NAMESPACE bimanual::
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/bimanual)
  configure_package_config_file(cmake/bimanualConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/bimanualConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/bimanual)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/bimanualConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/bimanualConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/bimanualConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/bimanual)
endif()
