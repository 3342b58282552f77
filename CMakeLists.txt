cmake_minimum_required(VERSION 3.25)
project(swimcap VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Synchronized multi-camera capture and markerless 3D kinematics")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(SWIMCAP_WERROR "Treat warnings as errors" ON)
option(SWIMCAP_BUILD_TESTS "Build unit and integration tests" ON)
option(SWIMCAP_BUILD_BENCH "Build benchmarks in bench/" ON)
option(SWIMCAP_FUZZ "Build libFuzzer targets (requires clang)" OFF)
option(SWIMCAP_FUZZ_ONLY "Build only the libraries the fuzz targets need" OFF)
set(SWIMCAP_SANITIZE "" CACHE STRING "Sanitizers: '', 'address,undefined' or 'thread'")

include(cmake/SwimcapHelpers.cmake)
include(cmake/SwimcapDependencies.cmake)

if(SWIMCAP_BUILD_TESTS)
  enable_testing()
endif()

# Layers only point down: common <- proto <- capture <- client/server;
# common <- processing.
add_subdirectory(common)
add_subdirectory(proto)
if(NOT SWIMCAP_FUZZ_ONLY)
  add_subdirectory(capture)
  add_subdirectory(client)
  add_subdirectory(server)
  add_subdirectory(processing)
  if(SWIMCAP_BUILD_TESTS)
    add_subdirectory(tests)
  endif()
  if(SWIMCAP_BUILD_BENCH)
    add_subdirectory(bench)
  endif()
else()
  # Fuzz-only builds: the small parser libraries of other modules.
  add_subdirectory(capture/recording/sidecar)
  add_subdirectory(capture/backends)
  add_subdirectory(server/console)
  add_subdirectory(processing/io)
  add_subdirectory(processing/pipeline)  # pipeline.toml mapping and stage records
  add_subdirectory(tests/fuzz)  # h-rel: parsers of client/, server/, processing/ (sources compiled in)
endif()

include(cmake/SwimcapInstall.cmake)
swimcap_finalize()
