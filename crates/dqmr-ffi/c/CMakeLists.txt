# The C check of `make test`, built as a user's project builds against an installed dqmr:
#   cmake -S crates/dqmr-ffi/c -B build -DCMAKE_PREFIX_PATH=PREFIX && cmake --build build
cmake_minimum_required(VERSION 3.16)
project(dqmr_paper_flight C)
find_package(dqmr 0.1 REQUIRED)
add_executable(paper_flight paper_flight.c)
set_target_properties(paper_flight PROPERTIES C_STANDARD 11)
target_link_libraries(paper_flight PRIVATE dqmr::dqmr)
