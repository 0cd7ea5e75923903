# An example controller embedding vsplan: build it against an installed vsplan with
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=$(python -c "import vsplan; print(vsplan.cmake_dir())")
#   cmake --build build && ./build/capture_controller
cmake_minimum_required(VERSION 3.18)
project(capture_controller LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(vsplan REQUIRED)

add_executable(capture_controller main.cpp)
target_link_libraries(capture_controller PRIVATE vsplan::vsplan)
# Run from the build tree without LD_LIBRARY_PATH.
set_target_properties(capture_controller PROPERTIES BUILD_RPATH "$<TARGET_FILE_DIR:vsplan::vsplan>")
