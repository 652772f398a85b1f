softcam_add_library(tonemap
  SOURCES
    color_pipeline.cpp
    display.cpp
    display_kernel.cpp
    exposure.cpp
    histogram.cpp
    histogram_kernel.cpp
    hud.cpp
    statistics.cpp
    tone_kernel.cpp
  PUBLIC_DEPS softcam::core
  PRIVATE_DEPS TBB::tbb hwy::hwy OpenColorIO::OpenColorIO PkgConfig::LCMS2)
# The built-in OCIO config, embedded so that the binary works from any folder (docs/colour.md);
# data/ocio/config.ocio stays the source of truth (an edit re-runs CMake).
set(SOFTCAM_OCIO_CONFIG "${PROJECT_SOURCE_DIR}/data/ocio/config.ocio")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${SOFTCAM_OCIO_CONFIG}")
file(READ "${SOFTCAM_OCIO_CONFIG}" SOFTCAM_OCIO_CONFIG_TEXT)
file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/generated/tonemap/builtin_ocio_config.h" @ONLY CONTENT
  "// Generated from data/ocio/config.ocio by tonemap/CMakeLists.txt: do not edit.\n#pragma once\ninline constexpr const char* kBuiltinOcioConfigText = R\"softcam_ocio(@SOFTCAM_OCIO_CONFIG_TEXT@)softcam_ocio\";\n")
target_include_directories(softcam_tonemap PRIVATE "${CMAKE_CURRENT_BINARY_DIR}/generated")
