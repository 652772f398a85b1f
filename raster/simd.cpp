#include "raster/simd.h"

#include <hwy/targets.h>

#include <algorithm>
#include <cctype>

namespace softcam::raster {

namespace {

std::string Upper(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::toupper(c)); });
    return s;
}

}  // namespace

std::vector<std::string> SimdTargetNames() {
    std::vector<std::string> names;
    for (int64_t target : hwy::SupportedAndGeneratedTargets()) names.push_back(hwy::TargetName(target));
    return names;
}

bool SelectSimdTarget(const std::string& name) {
    const std::string wanted = Upper(name);
    if (wanted.empty() || wanted == "AUTO") {
        hwy::SetSupportedTargetsForTest(0);
        return true;
    }
    // SupportedAndGeneratedTargets reflects the current restriction: look the name up in the
    // unrestricted set.
    hwy::SetSupportedTargetsForTest(0);
    for (int64_t target : hwy::SupportedAndGeneratedTargets()) {
        if (Upper(hwy::TargetName(target)) == wanted) {
            // The mock mask Highway's own tests use: dispatch re-selects among exactly this one.
            hwy::SetSupportedTargetsForTest(target);
            return true;
        }
    }
    return false;
}

std::string ActiveSimdTarget() {
    const std::vector<int64_t> targets = hwy::SupportedAndGeneratedTargets();
    return targets.empty() ? "none" : hwy::TargetName(targets.front());
}

}  // namespace softcam::raster
