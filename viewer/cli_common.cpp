#include "viewer/cli_common.h"

#include <cstdio>

namespace softcam::cli {

void Notice(const std::string& message) { std::fprintf(stderr, "softcam: %s\n", message.c_str()); }

}  // namespace softcam::cli
