cmake_minimum_required(VERSION 3.25)
project(softcam VERSION 0.1.0 LANGUAGES CXX)

option(SOFTCAM_BUILD_TESTS "Build the test suite" ON)
option(SOFTCAM_BUILD_BENCH "Build the benchmarks" ON)
option(SOFTCAM_WARNINGS_AS_ERRORS "Treat warnings as errors" OFF)
option(SOFTCAM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # Unoptimised Highway code is 10-100x slower; Release is the default (STYLE C13).
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(SoftcamDependencies)
include(SoftcamFlags)

add_subdirectory(core)
add_subdirectory(raster)
add_subdirectory(tonemap)
add_subdirectory(viewer)
if(SOFTCAM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SOFTCAM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
