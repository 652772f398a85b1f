// Placeholder: being written.
#include "viewer/cli_common.h"
namespace softcam::cli {
void AddPatternCommand(CLI::App& app) { (void)app; }
}  // namespace softcam::cli
