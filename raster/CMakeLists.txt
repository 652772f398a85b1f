softcam_add_library(raster
  SOURCES
    exact_renderer.cpp
  PUBLIC_DEPS softcam::core
  PRIVATE_DEPS TBB::tbb hwy::hwy)
