add_executable(softcam_bench bench_main.cpp)
target_link_libraries(softcam_bench PRIVATE softcam::pipeline softcam_flags nlohmann_json::nlohmann_json TBB::tbb)
target_compile_definitions(softcam_bench PRIVATE SOFTCAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
