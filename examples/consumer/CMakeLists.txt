# An onboard project consuming the installed quadpath library.
cmake_minimum_required(VERSION 3.20)
project(quadpath_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(quadpath 0.1 REQUIRED)
add_executable(follow_ellipse follow_ellipse.cpp)
target_link_libraries(follow_ellipse PRIVATE quadpath::core)
