# A C++ program that uses the installed bimanual CMake package:
#   cmake -S examples/cpp -B build/example -DCMAKE_PREFIX_PATH=<bimanual install prefix>
cmake_minimum_required(VERSION 3.22)
project(bimanual_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
# Pinocchio and Eigen from the `pin` / `cmeel-eigen` wheels, if that is where they are.
find_package(Python 3 COMPONENTS Interpreter)
if(Python_EXECUTABLE)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
      "import os, sys; print(';'.join(sorted({os.path.join(p, 'cmeel.prefix') for p in sys.path if os.path.isdir(os.path.join(p, 'cmeel.prefix'))})))"
    OUTPUT_VARIABLE cmeel_prefixes OUTPUT_STRIP_TRAILING_WHITESPACE)
  list(APPEND CMAKE_PREFIX_PATH ${cmeel_prefixes})
endif()
set(Boost_NO_WARN_NEW_VERSIONS ON)  # Boost 1.90 of the wheels is newer than CMake's FindBoost
find_package(bimanual 0.1 REQUIRED)
add_executable(paper_planar_q0 paper_planar_q0.cpp)
target_link_libraries(paper_planar_q0 PRIVATE bimanual::bimanual)
