# Compiler flags every softcam target gets, through the softcam_flags INTERFACE target.
# Determinism (DECISIONS D1, D2; RASTER_RULES R20): -ffp-contract=off on every translation unit,
# never -ffast-math, never -march (Highway dispatches at run time). D25: libraries are compiled
# for every attainable Highway target.
include_guard(GLOBAL)

add_library(softcam_flags INTERFACE)
target_compile_options(softcam_flags INTERFACE
  -ffp-contract=off -fno-fast-math
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual
  -Wno-unused-parameter)
target_compile_definitions(softcam_flags INTERFACE
  HWY_COMPILE_ALL_ATTAINABLE HWY_WANT_AVX3_DL)
if(SOFTCAM_WARNINGS_AS_ERRORS)
  target_compile_options(softcam_flags INTERFACE -Werror)
endif()
if(SOFTCAM_SANITIZE)
  target_compile_options(softcam_flags INTERFACE
    -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(softcam_flags INTERFACE -fsanitize=address,undefined)
endif()

# Refuse flags that would break bit-exactness, whatever the user passed on the command line.
foreach(var CMAKE_CXX_FLAGS CMAKE_CXX_FLAGS_RELEASE CMAKE_CXX_FLAGS_RELWITHDEBINFO CMAKE_CXX_FLAGS_DEBUG)
  if("${${var}}" MATCHES "-ffast-math|-Ofast|-march=|-mavx|-mfma|-funsafe-math")
    message(FATAL_ERROR "${var} contains '${CMAKE_MATCH_0}', which breaks softcam's bit-exactness (D1)")
  endif()
endforeach()

# Adds a softcam library: softcam_<name> with alias softcam::<name>, includes rooted at the repo.
function(softcam_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(softcam_${name} STATIC ${ARG_SOURCES})
  add_library(softcam::${name} ALIAS softcam_${name})
  target_include_directories(softcam_${name} PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(softcam_${name} PUBLIC softcam_flags ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()
