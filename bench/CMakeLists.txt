add_executable(softcam_bench bench_main.cpp)
target_link_libraries(softcam_bench PRIVATE softcam::pipeline softcam_flags nlohmann_json::nlohmann_json TBB::tbb hwy::hwy)
target_compile_definitions(softcam_bench PRIVATE SOFTCAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Optional (issue 4): the llvmpipe peer, built only where EGL and GLES 3 are found
# (apt: libegl-dev libgles-dev; at run time libegl-mesa0 libgl1-mesa-dri).
find_path(SOFTCAM_EGL_INCLUDE_DIR EGL/egl.h)
find_path(SOFTCAM_GLES3_INCLUDE_DIR GLES3/gl3.h)
find_library(SOFTCAM_EGL_LIBRARY EGL)
find_library(SOFTCAM_GLESV2_LIBRARY GLESv2)
if(SOFTCAM_EGL_INCLUDE_DIR AND SOFTCAM_GLES3_INCLUDE_DIR AND SOFTCAM_EGL_LIBRARY AND SOFTCAM_GLESV2_LIBRARY)
  add_executable(softcam_llvmpipe_peer llvmpipe_peer.cpp)
  target_include_directories(softcam_llvmpipe_peer PRIVATE "${SOFTCAM_EGL_INCLUDE_DIR}" "${SOFTCAM_GLES3_INCLUDE_DIR}")
  target_link_libraries(softcam_llvmpipe_peer PRIVATE softcam_flags nlohmann_json::nlohmann_json
    "${SOFTCAM_EGL_LIBRARY}" "${SOFTCAM_GLESV2_LIBRARY}")
else()
  message(STATUS "EGL or GLESv2 not found: skipping softcam_llvmpipe_peer (apt: libegl-dev libgles-dev)")
endif()
