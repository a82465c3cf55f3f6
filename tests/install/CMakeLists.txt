# A program outside psm that finds the installed package, as a user's project would.
cmake_minimum_required(VERSION 3.21)
project(psm_consumer LANGUAGES CXX)
find_package(psm 0.1 CONFIG REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE psm::engine psm::io psm::render)
