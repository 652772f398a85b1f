# Finds softcam's eight dependencies through their CMake configs and repairs, in one place, the
# defects of Debian 12's packaged configs:
#  - OpenColorIO installs its config in /usr/share/cmake, which is not on the default search path;
#  - OpenImageIO's imported target lists /usr/include/opencv4, which does not exist without OpenCV
#    (CMake refuses imported targets with missing include directories);
#  - Imath's exported targets include a Python binding whose library and Python3::Python target are
#    absent unless python3-imath is installed.
include_guard(GLOBAL)

list(APPEND CMAKE_PREFIX_PATH /usr/share/cmake)

# Drops (or repairs) include directories that do not exist from an imported target's interface properties.
function(softcam_prune_missing_includes target)
  if(NOT TARGET ${target})
    return()
  endif()
  foreach(prop INTERFACE_INCLUDE_DIRECTORIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES)
    get_target_property(dirs ${target} ${prop})
    if(NOT dirs)
      continue()
    endif()
    set(kept "")
    foreach(dir IN LISTS dirs)
      if(EXISTS "${dir}" OR dir MATCHES "^\\$<")
        list(APPEND kept "${dir}")
      elseif(EXISTS "/usr${dir}")
        # A config found through a path that resolves its prefix to "/" (OpenColorIO).
        list(APPEND kept "/usr${dir}")
      endif()
    endforeach()
    set_target_properties(${target} PROPERTIES ${prop} "${kept}")
  endforeach()
endfunction()

# Imath's PyImath target needs Python3::Python; give it an empty stand-in so the config loads
# (softcam never links PyImath).
if(NOT TARGET Python3::Python)
  add_library(Python3::Python INTERFACE IMPORTED)
endif()

find_package(Imath CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
softcam_prune_missing_includes(OpenImageIO::OpenImageIO)
softcam_prune_missing_includes(OpenImageIO::OpenImageIO_Util)
find_package(OpenColorIO CONFIG REQUIRED)
softcam_prune_missing_includes(OpenColorIO::OpenColorIO)
find_package(TBB CONFIG REQUIRED)
find_package(hwy CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(SDL2 CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CURL REQUIRED)  # libcurl: pyramids over HTTP (core/http_client.h, issue 8)
find_package(JPEG REQUIRED)  # libjpeg(-turbo): DZI tiles are encoded directly (core/dzi.cpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LCMS2 REQUIRED IMPORTED_TARGET lcms2)
if(SOFTCAM_BUILD_TESTS)
  find_package(doctest CONFIG REQUIRED)
endif()

# Optional (issues 4 and 7): EGL and OpenGL ES 3 for the GL path (raster/gl_renderer.h) and the
# llvmpipe peer benchmark. apt: libegl-dev libgles-dev; at run time libegl-mesa0 libgl1-mesa-dri
# (Mesa's llvmpipe where there is no GPU). Without them the build goes on and the GL path
# reports that it was not built.
option(SOFTCAM_WITH_GL "Build the GL path where EGL and GLES 3 are found" ON)
if(SOFTCAM_WITH_GL)
  find_path(SOFTCAM_EGL_INCLUDE_DIR EGL/egl.h)
  find_path(SOFTCAM_GLES3_INCLUDE_DIR GLES3/gl3.h)
  find_library(SOFTCAM_EGL_LIBRARY EGL)
  find_library(SOFTCAM_GLESV2_LIBRARY GLESv2)
endif()
if(SOFTCAM_WITH_GL AND SOFTCAM_EGL_INCLUDE_DIR AND SOFTCAM_GLES3_INCLUDE_DIR AND SOFTCAM_EGL_LIBRARY AND SOFTCAM_GLESV2_LIBRARY)
  set(SOFTCAM_HAVE_GL ON)
  add_library(softcam_egl_gles INTERFACE)
  target_include_directories(softcam_egl_gles SYSTEM INTERFACE "${SOFTCAM_EGL_INCLUDE_DIR}" "${SOFTCAM_GLES3_INCLUDE_DIR}")
  target_link_libraries(softcam_egl_gles INTERFACE "${SOFTCAM_EGL_LIBRARY}" "${SOFTCAM_GLESV2_LIBRARY}")
else()
  set(SOFTCAM_HAVE_GL OFF)
  message(STATUS "GL path off (SOFTCAM_WITH_GL=${SOFTCAM_WITH_GL}) or EGL/GLESv2 not found: the GL path only "
                 "reports that it was not built, and the llvmpipe peer is skipped (apt: libegl-dev libgles-dev)")
endif()
