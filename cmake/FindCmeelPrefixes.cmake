# Adds every `<site-packages>/cmeel.prefix` that the chosen Python sees to CMAKE_PREFIX_PATH.
# The PyPI wheels `pin`, `libpinocchio`, `cmeel-eigen`, `cmeel-urdfdom-headers`, ... install their
# headers, libraries and CMake configs there; with pip's build isolation that is the build
# environment's site-packages. Set BIMANUAL_NO_CMEEL=ON to rely on CMAKE_PREFIX_PATH alone.
option(BIMANUAL_NO_CMEEL "Do not look for cmeel prefixes in Python's site-packages" OFF)
if(NOT BIMANUAL_NO_CMEEL)
  if(NOT Python_EXECUTABLE)
    find_package(Python 3 COMPONENTS Interpreter)
  endif()
  if(Python_EXECUTABLE)
    execute_process(
      COMMAND "${Python_EXECUTABLE}" -c
        "import os, sys; print(';'.join(sorted({os.path.join(p, 'cmeel.prefix') for p in sys.path if os.path.isdir(os.path.join(p, 'cmeel.prefix'))})))"
      OUTPUT_VARIABLE _bimanual_cmeel_prefixes OUTPUT_STRIP_TRAILING_WHITESPACE)
    if(_bimanual_cmeel_prefixes)
      message(STATUS "bimanual: using cmeel prefixes ${_bimanual_cmeel_prefixes}")
      list(APPEND CMAKE_PREFIX_PATH ${_bimanual_cmeel_prefixes})
    endif()
  endif()
endif()
