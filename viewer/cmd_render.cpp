// Placeholder: being written.
#include "viewer/cli_common.h"
namespace softcam::cli {
void AddRenderCommand(CLI::App& app) { (void)app; }
}  // namespace softcam::cli
