// Shared helpers for softcam's tests.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/input_mapping.h"
#include "core/tile_source.h"
#include "core/view.h"

namespace softcam::test {

/// ../shared/data, the project's read-only test data (present in CI at the same relative path).
std::string SharedData(const std::string& relative);
/// A fresh, empty temporary folder for this test process (removed at exit).
std::string TempDir();
/// A fresh, empty subfolder `name` of TempDir() (emptied if it exists).
std::string FreshDir(const std::string& name);
/// The names of the entries of a folder, sorted.
std::vector<std::string> FilesIn(const std::string& dir);
/// A file's bytes ("" when it cannot be read).
std::string FileBytes(const std::string& path);
/// A smooth, colourful, seamless test panorama: every texel distinct, periodic in u, alpha 1.
ImageRGBA Panorama(int w, int h);

/// D4's precision probe: a 2^20 x 2^20 procedural planar pyramid (hfov 90, tiles of 256) whose
/// texels hold R = (x + 0.5) 2^l - X0 and G = (y + 0.5) 2^l - Y0 at level l, B = l, alpha 1. R
/// and G are linear in the level-0 coordinates, so any bilinear or trilinear filter returns
/// exactly u - X0 and v - Y0: a frame's R and G are its renderer's texel coordinates relative to
/// (X0, Y0) = (10^6, 7 10^5), which float32 global coordinates would quantise to 1/16 texel.
/// `spec` is a perspective view looking at (X0 + 0.3, Y0 + 0.7), about 44 degrees off axis;
/// set its fov.
struct CoordinateProbe {
    static constexpr int64_t kSize = int64_t{1} << 20;
    static constexpr double X0 = 1000000, Y0 = 700000;
    std::shared_ptr<const TileSource> source;
    InputMapping mapping;
    ViewSpec spec;
};
CoordinateProbe MakeCoordinateProbe();

/// Runs f once per Highway target that is both compiled in and supported here, restricting
/// dispatch to that target (RASTER_RULES R22). Returns the names of the targets that ran.
std::vector<std::string> ForEachSimdTarget(const std::function<void(const std::string& target)>& f);
/// The names, space-separated (for messages).
std::string Join(const std::vector<std::string>& names);

/// Result of running a child process.
struct ProcessResult {
    int exitCode = -1;      ///< exit status, or -1 if it did not exit normally
    int signal = 0;         ///< the signal that killed it, or 0
    bool timedOut = false;
    std::string output;     ///< stdout and stderr together
};
/// Runs argv[0] with arguments (no shell), with an optional wall-clock timeout in seconds and
/// an optional address-space limit in bytes (0 = none). `environment` holds "NAME=VALUE"
/// entries that are added to (or replace those of) the inherited environment. Safe to call
/// from several threads at once (nothing is allocated between fork and exec).
ProcessResult RunProcess(const std::vector<std::string>& argv, double timeoutSeconds = 60,
                         unsigned long long addressSpaceLimit = 0,
                         const std::vector<std::string>& environment = {});
/// Starts argv[0] in the background (no shell, the inherited environment), stdout and stderr to
/// /dev/null: servers for tests (Xvfb, nginx). Returns its pid, or 0 when it could not start.
/// The caller waits for it (waitpid) after stopping it.
int SpawnBackground(const std::vector<std::string>& argv);

/// Runs the softcam executable with these arguments.
ProcessResult RunSoftcam(const std::vector<std::string>& args, double timeoutSeconds = 120);

}  // namespace softcam::test
