# A robot's program that consumes safed certificates, built against the installed package:
#   cmake -S examples/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.18)
project(safed_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(safed 0.1 CONFIG REQUIRED COMPONENTS gate planner controller)

add_executable(safed_consumer main.cc)
target_link_libraries(safed_consumer PRIVATE safed::gate safed::planner safed::controller)
