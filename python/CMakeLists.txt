# _safed_core: the Python module over the C++ audit path (pybind11 from Debian,
# python3-pybind11), built into ${PROJECT_BINARY_DIR}/python; python/safed/core.py imports it.
# Import from the build tree with PYTHONPATH=python:build/python.
# Debian's interpreter (the one with numpy and torch), not one first on PATH.
if(EXISTS /usr/bin/python3 AND NOT Python3_EXECUTABLE)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND OR NOT Python3_FOUND)
  message(WARNING "pybind11 or the Python headers not found: the Python module is not built "
                  "(scripts/setup installs python3-pybind11 and python3-dev)")
  return()
endif()
pybind11_add_module(_safed_core MODULE NO_EXTRAS src/core.cc)
target_link_libraries(_safed_core PRIVATE safed::cli_audit)
set_target_properties(_safed_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
set(SAFED_PYTHON_MODULE_DIR ${PROJECT_BINARY_DIR}/python PARENT_SCOPE)
