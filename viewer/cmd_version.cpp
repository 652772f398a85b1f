// softcam version: the version, the dependencies' versions and the SIMD targets usable here.
#include <OpenColorIO/OpenColorIO.h>
#include <OpenEXR/OpenEXRConfig.h>
#include <OpenImageIO/oiioversion.h>
#include <SDL.h>
#include <lcms2.h>
#include <oneapi/tbb/version.h>

#include <cstdio>
#include <glm/detail/setup.hpp>
#include <hwy/highway.h>
#include <hwy/targets.h>
#include <string>

#include "viewer/cli_common.h"

namespace softcam::cli {

namespace {
void PrintVersion() {
    std::printf("softcam %s\n", SOFTCAM_VERSION);
    SDL_version sdl;
    SDL_GetVersion(&sdl);
    std::printf("OpenImageIO %s, OpenEXR %s, OpenColorIO %s, oneTBB %s, Highway %d.%d.%d, GLM %d.%d.%d, "
                "SDL2 %d.%d.%d, CLI11 %s, lcms2 %d.%d\n",
                OIIO_VERSION_STRING, OPENEXR_VERSION_STRING, OCIO_NAMESPACE::GetVersion(), TBB_runtime_version(),
                HWY_MAJOR, HWY_MINOR, HWY_PATCH, GLM_VERSION_MAJOR, GLM_VERSION_MINOR, GLM_VERSION_PATCH,
                int(sdl.major), int(sdl.minor), int(sdl.patch), CLI11_VERSION, cmsGetEncodedCMMversion() / 1000,
                (cmsGetEncodedCMMversion() % 1000) / 10);
    // The Highway targets compiled into this build (D25) that this CPU runs, best first.
    std::string simd;
    for (int64_t target : hwy::SupportedAndGeneratedTargets()) {
        if (!simd.empty()) simd += " ";
        simd += hwy::TargetName(target);
    }
    std::printf("simd: %s\n", simd.c_str());
}
}  // namespace

void AddVersionCommand(CLI::App& app) {
    CLI::App* c = app.add_subcommand("version", "Print the version, dependency versions and usable SIMD targets");
    c->callback([] { PrintVersion(); });
}

}  // namespace softcam::cli
