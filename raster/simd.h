// Which Highway target the raster kernels run on (D25): every attainable target is compiled in
// and dispatched at run time; `--simd-target` forces one, for people validating a build.
#pragma once

#include <string>
#include <vector>

namespace softcam::raster {

/// The targets compiled into this build that this CPU runs, best first (e.g. "AVX3_DL", "AVX3",
/// "AVX2", "SSE4", "SSSE3", "SCALAR").
std::vector<std::string> SimdTargetNames();
/// Restricts dispatch to one of SimdTargetNames() (case-insensitive); "auto" or "" restores the
/// default (the best). Returns false, changing nothing, for a name that is not available.
/// Process-wide: call it before rendering, not during.
bool SelectSimdTarget(const std::string& name);
/// The target dispatch picks now.
std::string ActiveSimdTarget();

}  // namespace softcam::raster
