softcam_add_library(raster
  SOURCES
    exact_renderer.cpp
    interpolation.cpp
    mesh_renderer.cpp
    proxy_mesh.cpp
    quad_coverage.cpp
    rasterizer.cpp
    residency.cpp
    setup.cpp
    simd.cpp
    texel_addressing.cpp
    texture_sampler.cpp
  PUBLIC_DEPS softcam::core
  PRIVATE_DEPS TBB::tbb hwy::hwy)
