softcam_add_library(tonemap
  SOURCES
    display.cpp
    exposure.cpp
    histogram.cpp
    statistics.cpp
  PUBLIC_DEPS softcam::core
  PRIVATE_DEPS TBB::tbb hwy::hwy)
