// Placeholder: being written.
#include "viewer/cli_common.h"
namespace softcam::cli {
void AddVersionCommand(CLI::App& app) { (void)app; }
}  // namespace softcam::cli
