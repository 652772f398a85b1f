softcam_add_library(tonemap
  SOURCES
    display.cpp
  PUBLIC_DEPS softcam::core
  PRIVATE_DEPS TBB::tbb hwy::hwy)
