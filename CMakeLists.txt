cmake_minimum_required(VERSION 3.18)

# The version lives in pyproject.toml only.
if(DEFINED SKBUILD_PROJECT_VERSION)
  set(_vsplan_version "${SKBUILD_PROJECT_VERSION}")
else()
  file(READ "${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml" _pyproject)
  string(REGEX MATCH "\nversion = \"([0-9]+\\.[0-9]+\\.[0-9]+)\"" _ "${_pyproject}")
  set(_vsplan_version "${CMAKE_MATCH_1}")
endif()
project(vsplan VERSION ${_vsplan_version} LANGUAGES CXX)

option(VSPLAN_BUILD_PYTHON "Build the pybind11 module vsplan._core" ON)
option(VSPLAN_BUILD_TESTS "Build the GoogleTest suite and the C++ benchmarks" OFF)
# Precompiled headers: Eigen and the standard library, parsed once for the engine's files
# instead of once per file.
option(VSPLAN_PRECOMPILED_HEADERS "Precompile the third-party headers every file includes" ON)

# A compiler cache, where one is installed, makes rebuilds across worktrees cheap.
find_program(VSPLAN_CCACHE ccache)
if(VSPLAN_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${VSPLAN_CCACHE}")
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

include(GNUInstallDirs)
include(GenerateExportHeader)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(orocos_kdl REQUIRED)
find_package(urdfdom REQUIRED)
find_package(ompl REQUIRED)
# OMPL's config lists Boost libraries whose -dev packages Debian does not pull in; the
# shared libompl carries its own dependencies, so link it alone.
find_library(VSPLAN_OMPL_LIBRARY NAMES ompl HINTS ${OMPL_LIBRARY_DIRS} REQUIRED)
find_package(VISP REQUIRED COMPONENTS visp_core visp_vs visp_visual_features visp_vision visp_detection)
find_package(Threads REQUIRED)
find_package(tomlplusplus REQUIRED)

# ---------------------------------------------------------------- the engine
file(GLOB VSPLAN_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*.cpp")
# The scenario schema is a data file shipped in the Python package; the reader in the library
# embeds it at build time so that both read the same keys, types, ranges and defaults.
set(VSPLAN_SCHEMA_FILE "${CMAKE_CURRENT_SOURCE_DIR}/python/vsplan/data/scenario_schema.toml")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${VSPLAN_SCHEMA_FILE}")
file(READ "${VSPLAN_SCHEMA_FILE}" VSPLAN_SCHEMA_TEXT)
configure_file(cmake/scenario_schema_text.cpp.in "${CMAKE_CURRENT_BINARY_DIR}/scenario_schema_text.cpp" @ONLY)
add_library(vsplan SHARED ${VSPLAN_SOURCES} "${CMAKE_CURRENT_BINARY_DIR}/scenario_schema_text.cpp")
add_library(vsplan::vsplan ALIAS vsplan)
generate_export_header(vsplan
  BASE_NAME VSPLAN
  EXPORT_FILE_NAME "${CMAKE_CURRENT_BINARY_DIR}/include/vsplan/export.hpp")
set_target_properties(vsplan PROPERTIES
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(vsplan PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(vsplan PRIVATE VSPLAN_VERSION="${PROJECT_VERSION}")
target_link_options(vsplan PRIVATE -Wl,--no-undefined)
target_compile_options(vsplan PRIVATE -Wall -Wextra -Wno-deprecated-copy -Wno-unused-parameter)
target_link_libraries(vsplan
  PUBLIC Eigen3::Eigen
  PRIVATE ${orocos_kdl_LIBRARIES} ${urdfdom_LIBRARIES} tinyxml console_bridge ${VSPLAN_OMPL_LIBRARY} ${VISP_LIBRARIES}
          Threads::Threads tomlplusplus::tomlplusplus ${CMAKE_DL_LIBS})
target_include_directories(vsplan SYSTEM PRIVATE
  ${orocos_kdl_INCLUDE_DIRS} ${urdfdom_INCLUDE_DIRS} ${OMPL_INCLUDE_DIRS} ${VISP_INCLUDE_DIRS})
if(VSPLAN_PRECOMPILED_HEADERS)
  target_precompile_headers(vsplan PRIVATE <Eigen/Dense> <Eigen/Geometry> <string> <vector> <memory> <functional>
                                           <stdexcept> <optional>)
endif()

# ---------------------------------------------------------------- install (the SDK)
if(SKBUILD)
  # Everything lands inside the Python package (wheel.install-dir = vsplan).
  set(VSPLAN_LIBDIR lib)
  set(VSPLAN_INCDIR include)
  set(VSPLAN_CMAKEDIR lib/cmake/vsplan)
else()
  set(VSPLAN_LIBDIR ${CMAKE_INSTALL_LIBDIR})
  set(VSPLAN_INCDIR ${CMAKE_INSTALL_INCLUDEDIR})
  set(VSPLAN_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/vsplan)
endif()
set_target_properties(vsplan PROPERTIES INSTALL_RPATH "$ORIGIN")
install(TARGETS vsplan EXPORT vsplanTargets
  LIBRARY DESTINATION ${VSPLAN_LIBDIR}
  ARCHIVE DESTINATION ${VSPLAN_LIBDIR}
  RUNTIME DESTINATION ${VSPLAN_LIBDIR}
  INCLUDES DESTINATION ${VSPLAN_INCDIR})
install(DIRECTORY cpp/include/vsplan DESTINATION ${VSPLAN_INCDIR})
if(NOT SKBUILD)
  # The shipped data (in the wheel it is part of the Python package): the scenario schema and the
  # URDF models, found by the library at <libdir>/../share/vsplan (scenario_file.hpp).
  install(FILES "${VSPLAN_SCHEMA_FILE}" DESTINATION ${CMAKE_INSTALL_DATADIR}/vsplan)
  install(DIRECTORY python/vsplan/data/models DESTINATION ${CMAKE_INSTALL_DATADIR}/vsplan)
endif()
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/include/vsplan/export.hpp" DESTINATION ${VSPLAN_INCDIR}/vsplan)
install(EXPORT vsplanTargets NAMESPACE vsplan:: DESTINATION ${VSPLAN_CMAKEDIR})
configure_package_config_file(cmake/vsplanConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/vsplanConfig.cmake"
  INSTALL_DESTINATION ${VSPLAN_CMAKEDIR})
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/vsplanConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/vsplanConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/vsplanConfigVersion.cmake"
        DESTINATION ${VSPLAN_CMAKEDIR})

# ---------------------------------------------------------------- Python module
if(VSPLAN_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB VSPLAN_BINDINGS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp")
  # No link-time optimisation of the module (pybind11's default in Release): the bindings only
  # convert arguments, and LTO made their link a 30 s serial step at the end of every build.
  if(NOT DEFINED CMAKE_INTERPROCEDURAL_OPTIMIZATION)
    set(CMAKE_INTERPROCEDURAL_OPTIMIZATION OFF)
  endif()
  pybind11_add_module(_core ${VSPLAN_BINDINGS})
  target_link_libraries(_core PRIVATE vsplan)
  # The binding files compile in three batches (a unity build): pybind11's templates for the
  # engine's types are instantiated once a batch instead of once a file, which more than halves
  # the module's compile time (and makes a precompiled header not worth building).
  set_target_properties(_core PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 5)
  set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/lib")
  if(SKBUILD)
    install(TARGETS _core LIBRARY DESTINATION .)
  else()
    # Development tree: <build>/python/vsplan is an importable package
    # (PYTHONPATH=<build>/python) with the sources copied on every build.
    set_target_properties(_core PROPERTIES
      LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/python/vsplan")
    add_custom_target(vsplan_python_tree ALL
      COMMAND ${CMAKE_COMMAND} -E copy_directory
              "${CMAKE_CURRENT_SOURCE_DIR}/python/vsplan" "${CMAKE_CURRENT_BINARY_DIR}/python/vsplan"
      COMMENT "Copying the Python sources into the build tree")
    add_dependencies(_core vsplan_python_tree)
  endif()
endif()

# ---------------------------------------------------------------- tests
if(VSPLAN_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB VSPLAN_TESTS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp/test_*.cpp")
  foreach(test_src ${VSPLAN_TESTS})
    get_filename_component(test_name ${test_src} NAME_WE)
    add_executable(${test_name} ${test_src})
    target_link_libraries(${test_name} PRIVATE vsplan GTest::gtest GTest::gtest_main)
    target_include_directories(${test_name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/tests/common")
    target_compile_definitions(${test_name} PRIVATE
      VSPLAN_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/tests/data"
      VSPLAN_MODEL_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/vsplan/data/models")
    if(test_name STREQUAL "test_point_camera" OR test_name STREQUAL "test_camera")
      # ViSP is these tests' reference: its pose estimation, its cTo and theta-u.
      target_link_libraries(${test_name} PRIVATE ${VISP_LIBRARIES})
      target_include_directories(${test_name} SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})
    endif()
    gtest_discover_tests(${test_name} DISCOVERY_MODE PRE_TEST)
  endforeach()
  # C++ benchmark programs used by scripts/bench_*.py
  file(GLOB VSPLAN_BENCHES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/bench/bench_*.cpp")
  foreach(bench_src ${VSPLAN_BENCHES})
    get_filename_component(bench_name ${bench_src} NAME_WE)
    add_executable(${bench_name} ${bench_src})
    target_link_libraries(${bench_name} PRIVATE vsplan)
    target_include_directories(${bench_name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/tests/common")
  endforeach()
endif()
