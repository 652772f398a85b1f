add_executable(softcam_bench bench_main.cpp)
target_link_libraries(softcam_bench PRIVATE softcam::pipeline softcam_flags nlohmann_json::nlohmann_json TBB::tbb hwy::hwy)
target_compile_definitions(softcam_bench PRIVATE SOFTCAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Optional (issue 4): the llvmpipe peer, built where EGL and GLES 3 are (cmake/SoftcamDependencies.cmake).
if(SOFTCAM_HAVE_GL)
  add_executable(softcam_llvmpipe_peer llvmpipe_peer.cpp)
  target_link_libraries(softcam_llvmpipe_peer PRIVATE softcam_flags nlohmann_json::nlohmann_json softcam_egl_gles)
endif()
