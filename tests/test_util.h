// Shared helpers for softcam's tests.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "core/image.h"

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

/// Runs f once per Highway target that is both compiled in and supported here, restricting
/// dispatch to that target (RASTER_RULES R22). Returns the names of the targets that ran.
std::vector<std::string> ForEachSimdTarget(const std::function<void(const std::string& target)>& f);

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
/// Runs the softcam executable with these arguments.
ProcessResult RunSoftcam(const std::vector<std::string>& args, double timeoutSeconds = 120);

}  // namespace softcam::test
