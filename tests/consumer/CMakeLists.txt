# A project outside stal3d that uses the installed package.
cmake_minimum_required(VERSION 3.18)
project(stal3d_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(stal3d REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE stal3d::stal3d)
