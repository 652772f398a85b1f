// Placeholder: being written.
#include "viewer/cli_common.h"
namespace softcam::cli {
void AddInfoCommand(CLI::App& app) { (void)app; }
}  // namespace softcam::cli
