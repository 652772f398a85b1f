softcam_add_library(raster
  SOURCES
    exact_renderer.cpp
    interpolation.cpp
    lod.cpp
    mesh_renderer.cpp
    proxy_mesh.cpp
    quad_coverage.cpp
    quad_filter.cpp
    rasterizer.cpp
    residency.cpp
    setup.cpp
    simd.cpp
    texel_addressing.cpp
    texture_sampler.cpp
  PUBLIC_DEPS softcam::core
  PRIVATE_DEPS TBB::tbb hwy::hwy)

# The GL path (issue 7): always built, so that callers need no #ifdef; it draws only where EGL
# and GLES 3 were found (cmake/SoftcamDependencies.cmake) and otherwise reports that it was not.
softcam_add_library(gl
  SOURCES gl_renderer.cpp gl_validate.cpp
  PUBLIC_DEPS softcam::raster
  PRIVATE_DEPS TBB::tbb Imath::Imath)
if(SOFTCAM_HAVE_GL)
  target_compile_definitions(softcam_gl PRIVATE SOFTCAM_HAVE_GL=1)
  target_link_libraries(softcam_gl PRIVATE softcam_egl_gles)
endif()
