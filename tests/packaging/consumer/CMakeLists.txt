# A controller's own project using the installed vsplan SDK, as tests/python/test_packaging.py
# builds it: cmake -DCMAKE_PREFIX_PATH=$(python -c "import vsplan; print(vsplan.cmake_dir())")
cmake_minimum_required(VERSION 3.18)
project(vsplan_consumer LANGUAGES CXX)

find_package(vsplan REQUIRED)

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE vsplan::vsplan)
target_compile_features(consumer PRIVATE cxx_std_17)
