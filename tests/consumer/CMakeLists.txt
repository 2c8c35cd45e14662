# A tiny out-of-tree consumer: only Eigen and the installed flatrate core.
cmake_minimum_required(VERSION 3.18)
project(flatrate_consumer LANGUAGES CXX)
find_package(flatrate REQUIRED)
add_executable(app main.cpp)
target_link_libraries(app flatrate::flatrate)
