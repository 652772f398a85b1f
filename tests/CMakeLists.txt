include(doctest)

# A ';' in a test case's name splits it into several CTest tests whose --test-case filters match
# nothing, and doctest passes a run that matched nothing: the test would never run. Refuse such
# names when configuring.
file(GLOB_RECURSE softcam_test_sources "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
foreach(source IN LISTS softcam_test_sources)
  file(STRINGS "${source}" semicolon_names REGEX "TEST_CASE\\(\"[^\"]*;")
  if(semicolon_names)
    message(FATAL_ERROR "${source}: a TEST_CASE name contains ';', which CTest would split into tests that never run")
  endif()
endforeach()

set(SOFTCAM_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "The project's shared test data (../shared/data beside the repository)")

add_library(softcam_test_util STATIC main.cpp nginx_server.cpp test_util.cpp)
target_link_libraries(softcam_test_util PUBLIC softcam::core doctest::doctest hwy::hwy softcam_flags)
target_include_directories(softcam_test_util PUBLIC "${PROJECT_SOURCE_DIR}")
target_compile_definitions(softcam_test_util PUBLIC
  SOFTCAM_SHARED_DATA_DIR="${SOFTCAM_SHARED_DATA_DIR}"
  SOFTCAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SOFTCAM_EXE="$<TARGET_FILE:softcam>")
add_dependencies(softcam_test_util softcam)

function(softcam_add_test_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE softcam_test_util ${ARG_DEPS})
  doctest_discover_tests(${name} TEST_PREFIX "${name}:" ADD_LABELS 1)
endfunction()

softcam_add_test_executable(softcam_core_tests
  SOURCES
    core/color_test.cpp
    core/damaged_files_test.cpp
    core/disk_cache_test.cpp
    core/dzi_test.cpp
    core/exr_pyramid_test.cpp
    core/http_fetcher_test.cpp
    core/image_compare_test.cpp
    core/icc_profile_test.cpp
    core/image_io_test.cpp
    core/input_mapping_test.cpp
    core/level_texels_test.cpp
    core/lens_test.cpp
    core/math_test.cpp
    core/mip_test.cpp
    core/patterns_test.cpp
    core/tile_cache_test.cpp
    core/pyramid_builder_test.cpp
    core/view_test.cpp
  DEPS OpenImageIO::OpenImageIO OpenEXR::OpenEXR TBB::tbb)

softcam_add_test_executable(softcam_raster_tests
  SOURCES raster/exact_renderer_test.cpp raster/pyramid_sampling_test.cpp raster/progressive_test.cpp
    raster/rasterizer_test.cpp raster/texture_sampler_test.cpp raster/interpolation_test.cpp
    raster/mesh_renderer_test.cpp
  DEPS softcam::raster)

softcam_add_test_executable(softcam_tonemap_tests
  SOURCES tonemap/display_test.cpp tonemap/exposure_test.cpp
    tonemap/hud_test.cpp
    tonemap/color_pipeline_test.cpp
  DEPS softcam::tonemap OpenColorIO::OpenColorIO OpenImageIO::OpenImageIO PkgConfig::LCMS2 TBB::tbb)

softcam_add_test_executable(softcam_cli_tests
  SOURCES cli/cli_test.cpp cli/gl_cli_test.cpp cli/http_cli_test.cpp cli/pyramid_cli_test.cpp cli/tone_cli_test.cpp cli/view_cli_test.cpp
  DEPS softcam::raster OpenImageIO::OpenImageIO nlohmann_json::nlohmann_json)

# softcam-xshot: a PNG of an X11 window, for the viewer's Xvfb tests and scripts/screenshot.sh.
find_package(X11)
if(X11_FOUND)
  add_executable(softcam_xshot tools/xshot.cpp)
  set_target_properties(softcam_xshot PROPERTIES OUTPUT_NAME softcam-xshot)
  target_link_libraries(softcam_xshot PRIVATE softcam::core softcam_flags X11::X11)
  add_dependencies(softcam_cli_tests softcam_xshot)
  target_compile_definitions(softcam_cli_tests PRIVATE SOFTCAM_XSHOT_EXE="$<TARGET_FILE:softcam_xshot>")
endif()

softcam_add_test_executable(softcam_pipeline_tests
  SOURCES pipeline/exposure_pipeline_test.cpp
  DEPS softcam::pipeline OpenImageIO::OpenImageIO)

softcam_add_test_executable(softcam_viewer_tests
  SOURCES viewer/viewer_state_test.cpp viewer/viewer_script_test.cpp viewer/frame_rate_test.cpp
  DEPS softcam::viewer_logic)

# The GL path (issue 7): on Mesa llvmpipe where EGL and GLES 3 were found, else the check that it
# says it cannot run.
softcam_add_test_executable(softcam_gl_tests
  SOURCES gl/gl_renderer_test.cpp
  DEPS softcam::gl)
if(SOFTCAM_HAVE_GL)
  target_compile_definitions(softcam_gl_tests PRIVATE SOFTCAM_TEST_HAVE_GL=1)
  target_compile_definitions(softcam_cli_tests PRIVATE SOFTCAM_TEST_HAVE_GL=1)
endif()

# The web (issue 8): an 8-bit DZI that softcam builds opens in OpenSeadragon in Debian's headless
# Chromium (driven by playwright-core), served by nginx on loopback, and a screenshot of the viewer
# matches the image. Needs chromium, nginx-light, node and tests/web/node_modules; without them it
# is skipped (exit 77, the message says what is missing: scripts/install-deps.sh --ci installs it).
# It writes the screenshot, its reference, a diff heat map and report.json to
# ${CMAKE_CURRENT_BINARY_DIR}/web (never into the source tree: docs/images/openseadragon.png is a
# copy of one such screenshot, made by running the script with a third argument).
add_test(NAME web.openseadragon
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/web/openseadragon_test.sh" "$<TARGET_FILE:softcam>"
    "${CMAKE_CURRENT_BINARY_DIR}/web")
set_tests_properties(web.openseadragon PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180 LABELS web)
