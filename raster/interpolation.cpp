#include "raster/interpolation.h"
