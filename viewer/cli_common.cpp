#include "viewer/cli_common.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/image_io.h"
#include "raster/simd.h"

namespace softcam::cli {

ViewSpec CameraFlags::Spec() const {
    ViewSpec spec;
    if (view) spec = ViewSpec::Parse(*view);
    if (lens) spec.lens = *ParseLensChoice(*lens);
    if (curved) spec.curved = *ParseLensType(*curved);
    if (fisheye) spec.fisheye = *ParseFisheyeMapping(*fisheye);
    if (fov) spec.fov = *fov;
    if (yaw) spec.yaw = *yaw;
    if (pitch) spec.pitch = *pitch;
    if (roll) spec.roll = *roll;
    return spec;
}

void Notice(const std::string& message) { std::fprintf(stderr, "softcam: %s\n", message.c_str()); }

BuildProgressBar::BuildProgressBar(bool enabled) : enabled_(enabled && ::isatty(STDERR_FILENO) == 1) {}

void BuildProgressBar::Draw(int64_t rowsRead, int64_t rowsTotal, int64_t tilesWritten, int64_t tilesTotal) {
    if (!enabled_ || rowsTotal <= 0) return;
    const int percent = static_cast<int>(100 * rowsRead / rowsTotal);
    if (percent == lastPercent_) return;
    lastPercent_ = percent;
    constexpr int kWidth = 40;
    const int filled = percent * kWidth / 100;
    std::fprintf(stderr, "\rsoftcam: building [%s%s] %3d%%  %lld/%lld tiles", std::string(size_t(filled), '#').c_str(),
                 std::string(size_t(kWidth - filled), ' ').c_str(), percent, static_cast<long long>(tilesWritten),
                 static_cast<long long>(tilesTotal));
    std::fflush(stderr);
    drawn_ = true;
}

void BuildProgressBar::Finish() {
    if (drawn_) std::fprintf(stderr, "\n");
    drawn_ = false;
}

void AddInputMappingOptions(CLI::App* command, InputMappingOptions* o) {
    const std::string group = "Input mapping (explicit flags win over metadata; angles in degrees)";
    command->add_option("--projection", o->projection,
                        "How the input's texels map to directions: planar, cylindrical or spherical "
                        "(default: the file's softcam metadata or OpenEXR envmap, else 2:1 -> spherical)")
        ->group(group)
        ->check(CLI::IsMember({"planar", "cylindrical", "spherical", "perspective", "equirectangular", "latlong"}));
    command->add_option("--theta-min", o->thetaMin, "Longitude at the left edge (curved inputs; default -180)")->group(group);
    command->add_option("--theta-max", o->thetaMax, "Longitude at the right edge (curved inputs; default 180)")->group(group);
    command->add_option("--phi-min", o->phiMin,
                        "Latitude (spherical) or elevation (cylindrical) at the bottom edge "
                        "(default: square texels centred on the horizon)")->group(group);
    command->add_option("--phi-max", o->phiMax, "Latitude or elevation at the top edge")->group(group);
    command->add_option("--hfov", o->hfov,
                        "Planar: horizontal field of view. Curved: longitude extent centred on 0")->group(group);
    command->add_option("--vfov", o->vfov,
                        "Planar: vertical field of view. Curved: vertical extent centred on 0")->group(group);
    command->add_option("--cx", o->cx, "Planar: principal point x in texels (default: the centre)")->group(group);
    command->add_option("--cy", o->cy, "Planar: principal point y in texels (default: the centre)")->group(group);
    command->add_option("--pose", o->pose, "Input orientation correction as yaw,pitch,roll")->group(group);
    command->add_option("--colorspace,--input-colorspace", o->colorspace,
                        "Input colour space: srgb (rec709), prophoto, p3, rec2020, acescg, the built-in "
                        "OCIO config's lin_srgb, lin_prophoto, lin_p3, lin_rec2020; with $OCIO set, a colour "
                        "space of that config (default: EXR chromaticities, else sRGB)")->group(group);
}

void AddRasterOptions(CLI::App* command, RasterFlags* flags) {
    command->add_option("--tile-size", flags->tileSize, "Raster: screen tile side in pixels (even)")
        ->capture_default_str();
    command->add_option("--simd-target", flags->simdTarget,
                        "Force one Highway target (e.g. AVX2, SSE4, SCALAR; `softcam version` lists them) or auto")
        ->capture_default_str();
}

void ApplyRasterFlags(const RasterFlags& flags) {
    if (flags.tileSize < 2 || flags.tileSize % 2 != 0 || flags.tileSize > 4096) {
        throw UsageError("--tile-size must be an even number of pixels from 2 to 4096 (quads are 2x2, R8)");
    }
    if (!raster::SelectSimdTarget(flags.simdTarget)) {
        std::string names;
        for (const std::string& n : raster::SimdTargetNames()) names += " " + n;
        throw UsageError("--simd-target " + flags.simdTarget + " is not available here; choose auto or one of:" +
                         names);
    }
}

void ParseSize(const std::string& text, const std::string& flag, int* width, int* height) {
    const size_t x = text.find('x');
    auto parse = [&](const std::string& part, int* out) {
        const auto r = std::from_chars(part.data(), part.data() + part.size(), *out);
        return !part.empty() && r.ec == std::errc() && r.ptr == part.data() + part.size() && *out >= 1 &&
               *out <= 65536;
    };
    if (x == std::string::npos || !parse(text.substr(0, x), width) || !parse(text.substr(x + 1), height)) {
        throw UsageError(flag + " expects WxH with each between 1 and 65536, got '" + text + "'");
    }
}

void WriteTextFile(const std::string& path, const std::string& text, const std::string& what) {
    AtomicFile file(path);
    {
        std::ofstream out(file.TempPath(), std::ios::binary);
        out << text;
        out.flush();
        if (!out) throw IoError(path + ": cannot write the " + what);
    }
    file.Commit();
}

void WriteCodeValuesPng(const std::string& path, const ImageRGBA& codes, bool alpha) {
    PngImage png;
    png.width = codes.Width();
    png.height = codes.Height();
    png.channels = alpha ? 4 : 3;
    png.pixels.resize(size_t(png.width) * size_t(png.height) * size_t(png.channels));
    size_t k = 0;
    for (int y = 0; y < png.height; ++y) {
        for (int x = 0; x < png.width; ++x) {
            const float* p = codes.Pixel(x, y);
            for (int c = 0; c < png.channels; ++c) {
                const float v = p[c] > 0.0f ? std::min(p[c], 1.0f) : 0.0f;
                png.pixels[k++] = uint16_t(std::lround(v * 255.0f));
            }
        }
    }
    WritePng(path, png);
}

DziRemoteOptions HttpFlags::Options() const {
    DziRemoteOptions o;
    o.connections = connections;
    o.diskCacheFolder = cacheDir;
    o.diskCacheBytes = uint64_t(cacheMb) << 20;
    return o;
}

void AddHttpOptions(CLI::App* command, HttpFlags* flags) {
    command->add_option("--http-connections", flags->connections,
                        "Over HTTP: tile requests at once, over as many kept-alive connections (default 6)")
        ->check(CLI::Range(1, 64));
    command->add_option("--http-cache", flags->cacheDir,
                        "Over HTTP: keep fetched tiles in this folder (created if absent) for later sessions");
    command->add_option("--http-cache-mb", flags->cacheMb, "Size limit of --http-cache in MiB (default 1024)")
        ->check(CLI::Range(1, 1 << 24));
}

void AddCameraOptions(CLI::App* command, CameraFlags* camera) {
    command->add_option("--view", camera->view, "The whole camera: lens=...,curved=...,fisheye=...,fov=...,yaw=...,pitch=...,roll=...");
    command->add_option("--yaw", camera->yaw, "Yaw in degrees (default 0)");
    command->add_option("--pitch", camera->pitch, "Pitch in degrees (default 0)");
    command->add_option("--roll", camera->roll, "Roll in degrees (default 0)");
    command->add_option("--fov", camera->fov, "Field of view in degrees (default 90; meaning depends on --lens)");
    command->add_option("--lens", camera->lens, "Output lens")
        ->check(CLI::IsMember({"auto", "perspective", "cylindrical", "spherical", "fisheye"}));
    command->add_option("--curved", camera->curved, "With --lens auto: the curved lens to blend towards")
        ->check(CLI::IsMember({"cylindrical", "spherical", "fisheye"}));
    command->add_option("--fisheye", camera->fisheye, "Fisheye mapping (default equidistant)")
        ->check(CLI::IsMember({"equidistant", "stereographic", "equisolid", "orthographic"}));
}

}  // namespace softcam::cli
