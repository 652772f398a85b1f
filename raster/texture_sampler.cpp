#include "raster/texture_sampler.h"
