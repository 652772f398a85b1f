# The frame pipeline (D24) and the one executable, softcam: CLI subcommands and (issue 6) the viewer.
softcam_add_library(pipeline
  SOURCES
    pipeline.cpp
  PUBLIC_DEPS softcam::core softcam::raster softcam::tonemap
  PRIVATE_DEPS TBB::tbb)

# The viewer's logic without SDL (view state, actions, zoom about the cursor, animation, icons,
# scripts; docs/viewer.md): what the tests drive.
softcam_add_library(viewer_logic
  SOURCES
    viewer_state.cpp
    frame_rate.cpp
    viewer_script.cpp
  PUBLIC_DEPS softcam::core softcam::tonemap)

add_executable(softcam
  main.cpp
  cli_common.cpp
  cmd_bench.cpp
  cmd_build.cpp
  cmd_compare.cpp
  cmd_info.cpp
  cmd_pattern.cpp
  cmd_render.cpp
  cmd_validate.cpp
  cmd_version.cpp
  cmd_view.cpp
  display_flags.cpp
  presenter.cpp)
target_link_libraries(softcam PRIVATE softcam::pipeline softcam::viewer_logic softcam::gl softcam_flags CLI11::CLI11
  nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO OpenEXR::OpenEXR OpenColorIO::OpenColorIO
  TBB::tbb hwy::hwy SDL2::SDL2)
target_compile_definitions(softcam PRIVATE SOFTCAM_VERSION="${PROJECT_VERSION}"
  SOFTCAM_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
