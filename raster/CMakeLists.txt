softcam_add_library(raster
  SOURCES
    exact_renderer.cpp
    quad_coverage.cpp
    rasterizer.cpp
    setup.cpp
  PUBLIC_DEPS softcam::core
  PRIVATE_DEPS TBB::tbb hwy::hwy)
