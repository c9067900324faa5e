# GoogleTest suite of the C++ core, run by ctest. One executable per concept; the allocation
# counter replaces malloc/operator new and so lives in an executable of its own.

find_package(GTest REQUIRED)
include(GoogleTest)

# --- Baxter from example-robot-data (PyPI `example-robot-data`, a cmeel package) ----------------
# -DBIMANUAL_BAXTER_URDF=<path> overrides the search; when nothing is found, the Baxter tests skip.
set(BIMANUAL_BAXTER_URDF "" CACHE FILEPATH "Baxter URDF for the tests (empty: search Python's sys.path)")
set(_bimanual_baxter_urdf "${BIMANUAL_BAXTER_URDF}")
if(NOT _bimanual_baxter_urdf)
  if(NOT Python_EXECUTABLE)
    find_package(Python 3 COMPONENTS Interpreter)
  endif()
  if(Python_EXECUTABLE)
    execute_process(
      COMMAND "${Python_EXECUTABLE}" -c
        "import os, sys; c = [os.path.join(p, 'cmeel.prefix', 'share', 'example-robot-data', 'robots', 'baxter_description', 'urdf', 'baxter.urdf') for p in sys.path]; print(next((f for f in c if os.path.isfile(f)), ''))"
      OUTPUT_VARIABLE _bimanual_baxter_urdf OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  endif()
endif()
if(_bimanual_baxter_urdf AND EXISTS "${_bimanual_baxter_urdf}")
  message(STATUS "bimanual tests: Baxter URDF ${_bimanual_baxter_urdf}")
elseif(_bimanual_baxter_urdf)
  message(STATUS "bimanual tests: Baxter URDF ${_bimanual_baxter_urdf} does not exist; the Baxter tests will skip")
else()
  message(STATUS "bimanual tests: no Baxter URDF found (example-robot-data); the Baxter tests will skip")
endif()

# TALOS (talos_reduced.urdf of example-robot-data), found the same way; the TALOS tests skip
# without it.
set(BIMANUAL_TALOS_URDF "" CACHE FILEPATH "TALOS URDF for the tests (empty: search Python's sys.path)")
set(_bimanual_talos_urdf "${BIMANUAL_TALOS_URDF}")
if(NOT _bimanual_talos_urdf AND Python_EXECUTABLE)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
      "import os, sys; c = [os.path.join(p, 'cmeel.prefix', 'share', 'example-robot-data', 'robots', 'talos_data', 'robots', 'talos_reduced.urdf') for p in sys.path]; print(next((f for f in c if os.path.isfile(f)), ''))"
    OUTPUT_VARIABLE _bimanual_talos_urdf OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
if(_bimanual_talos_urdf AND EXISTS "${_bimanual_talos_urdf}")
  message(STATUS "bimanual tests: TALOS URDF ${_bimanual_talos_urdf}")
else()
  message(STATUS "bimanual tests: no TALOS URDF found (example-robot-data); the TALOS tests will skip")
endif()

# --- shared fixtures ------------------------------------------------------------------------------
add_library(bimanual_test_helpers STATIC test_helpers.cpp)
target_link_libraries(bimanual_test_helpers PUBLIC bimanual::bimanual GTest::gtest)
target_include_directories(bimanual_test_helpers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(bimanual_test_helpers PRIVATE
  BIMANUAL_BAXTER_URDF="${_bimanual_baxter_urdf}"
  BIMANUAL_TALOS_URDF="${_bimanual_talos_urdf}")

function(bimanual_add_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE bimanual_test_helpers GTest::gtest_main)
  target_compile_options(${name} PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)
  gtest_discover_tests(${name} TEST_PREFIX "${name}." DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 60)
endfunction()

bimanual_add_test(test_robot_terms)         # J_a, J_b, Jdot_i v vs finite differences
bimanual_add_test(test_grasp_map)           # G_oa, G_ob, Gdot_oi, v_o: eqs. (2)-(5)
bimanual_add_test(test_grasp_jacobian)      # J_g, J_ob, Jdot_g v, Jdot_ob v: eqs. (5)-(7)
bimanual_add_test(test_combined_dynamics)   # M_o, h_o, M_hat, h_hat: eq. (8)
bimanual_add_test(test_object_task)         # a_des from the object-pose PD: eq. (21)
bimanual_add_test(test_projector)           # P_QR, eq. (11); tau independent of the projector
bimanual_add_test(test_inverse_dynamics)    # residuals of eqs. (1), (2), (8), (6); KKT route
bimanual_add_test(test_contact_force)       # eq. (12)+(2) vs eq. (14)
bimanual_add_test(test_force_decomposition) # eq. (16): squeeze and motion parts
bimanual_add_test(test_costs)               # eqs. (13)-(15): optimality of the analytic tau
bimanual_add_test(test_controller)          # the assembled step and its split after Pinocchio
bimanual_add_test(test_time_delay_estimation)  # eqs. (17)-(20): model-free controller
bimanual_add_test(test_joint_estimation)    # momentum observer, encoder Kalman filter
bimanual_add_test(test_errors)              # exceptions and their messages
bimanual_add_test(test_validation)          # physical validity, corrupted archives
bimanual_add_test(test_status)              # tryStep: status, report, monotone rank test
bimanual_add_test(test_structured_route)    # the k x k route against the paper's route
bimanual_add_test(test_wrench_monitor)      # chi-square, wrench fusion, fault/collision monitor
# N grasps, world contacts, floating base: against a forward dynamics written in the test, the
# dense KKT optimum and the two-grasp Controller; it counts heap allocations (linked below) and
# parses TALOS on a free flyer itself (Pinocchio's URDF parser).
bimanual_add_test(test_whole_body)
target_link_libraries(test_whole_body PRIVATE pinocchio::pinocchio_parsers)
target_compile_definitions(test_whole_body PRIVATE
  BIMANUAL_TEST_TALOS_URDF="${_bimanual_talos_urdf}")

# The pieces of the limits. Each counts heap allocations too, so each links the allocation
# counter (which replaces malloc & co. in its executable).
bimanual_add_test(test_small_qp)            # KKT of SmallQp, infeasibility, residual check
bimanual_add_test(test_contact_limits)      # surface-contact rows = the corner-force wrenches
bimanual_add_test(test_object_identification)  # regressor, RLS, consistency, setObject
foreach(_bimanual_counted test_small_qp test_contact_limits test_object_identification
                          test_whole_body)
  target_sources(${_bimanual_counted} PRIVATE alloc_counter.cpp)
  target_compile_options(${_bimanual_counted} PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-builtin>)
endforeach()

# Real-time: no heap allocation in a control step. Own executable: it replaces malloc & co.
bimanual_add_test(test_allocations)
target_sources(test_allocations PRIVATE alloc_counter.cpp)
# Keep GCC from treating malloc/free pairs in the test as removable builtins.
target_compile_options(test_allocations PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-builtin>)
