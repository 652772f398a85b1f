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
find_package(JPEG REQUIRED)  # libjpeg(-turbo): DZI tiles are encoded directly (core/dzi.cpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LCMS2 REQUIRED IMPORTED_TARGET lcms2)
if(SOFTCAM_BUILD_TESTS)
  find_package(doctest CONFIG REQUIRED)
endif()
