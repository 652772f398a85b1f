softcam_add_library(core
  SOURCES
    atomic_file.cpp
    color.cpp
    disk_cache.cpp
    dzi.cpp
    bitmap_font.cpp
    image.cpp
    image_compare.cpp
    image_io.cpp
    exr_validate.cpp
    exr_pyramid.cpp
    pyramid_builder.cpp
    geometry.cpp
    http_client.cpp
    icc_profile.cpp
    input_mapping.cpp
    level_texels.cpp
    lens.cpp
    math.cpp
    mip.cpp
    patterns.cpp
    tile_cache.cpp
    tile_source.cpp
    view.cpp
  PUBLIC_DEPS glm::glm
  PRIVATE_DEPS CURL::libcurl OpenImageIO::OpenImageIO OpenEXR::OpenEXR PkgConfig::LCMS2 TBB::tbb JPEG::JPEG nlohmann_json::nlohmann_json)
