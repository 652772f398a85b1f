softcam_add_library(raster
  SOURCES
    exact_renderer.cpp
    interpolation.cpp
    quad_coverage.cpp
    rasterizer.cpp
    setup.cpp
    texture_sampler.cpp
  PUBLIC_DEPS softcam::core
  PRIVATE_DEPS TBB::tbb hwy::hwy)
