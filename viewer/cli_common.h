// Pieces shared by softcam's subcommands.
#pragma once

#include <CLI/CLI.hpp>
#include <optional>
#include <string>

#include "core/dzi.h"
#include "viewer/pipeline.h"

namespace softcam::cli {

// Each subcommand registers itself on the top-level app; its callback runs the command and
// throws softcam::Error (or a subclass) on failure. main() maps errors to exit codes (D20).
void AddRenderCommand(CLI::App& app);
void AddBenchCommand(CLI::App& app);
void AddBuildCommand(CLI::App& app);
void AddCompareCommand(CLI::App& app);
void AddInfoCommand(CLI::App& app);
void AddPatternCommand(CLI::App& app);
void AddVersionCommand(CLI::App& app);
void AddViewCommand(CLI::App& app);
void AddValidateCommand(CLI::App& app);

/// Prints a one-line notice on stderr ("softcam: ..."), e.g. what was inferred (D20).
void Notice(const std::string& message);

/// A one-line progress bar for pyramid builds on stderr, redrawn in place; drawn only when
/// enabled and stderr is a terminal (quiet otherwise).
class BuildProgressBar {
public:
    explicit BuildProgressBar(bool enabled);
    ~BuildProgressBar() { Finish(); }
    BuildProgressBar(const BuildProgressBar&) = delete;
    BuildProgressBar& operator=(const BuildProgressBar&) = delete;
    void Update(const BuildProgress& p) { Draw(p.rowsRead, p.rowsTotal, p.tilesWritten, p.tilesTotal); }
    void Update(const DziBuildProgress& p) { Draw(p.rowsRead, p.rowsTotal, p.tilesWritten, p.tilesTotal); }
    /// Ends the line if anything was drawn.
    void Finish();

private:
    void Draw(int64_t rowsRead, int64_t rowsTotal, int64_t tilesWritten, int64_t tilesTotal);
    bool enabled_;
    bool drawn_ = false;
    int lastPercent_ = -1;
};

/// Adds the one option group that describes the input mapping for every subcommand (D20).
void AddInputMappingOptions(CLI::App* command, InputMappingOptions* options);

/// The rasterizer's flags, shared by render and bench.
struct RasterFlags {
    int tileSize = raster::kDefaultTileSize;
    std::string simdTarget = "auto";
};
/// Adds --tile-size and --simd-target.
void AddRasterOptions(CLI::App* command, RasterFlags* flags);
/// Checks --tile-size and selects the --simd-target for this process (raster/simd.h); throws
/// UsageError naming the flag.
void ApplyRasterFlags(const RasterFlags& flags);

/// The camera flags of render, bench and view: --view and the single fields that override it.
struct CameraFlags {
    std::optional<std::string> view;
    std::optional<std::string> lens, curved, fisheye;
    std::optional<double> yaw, pitch, roll, fov;
    /// --view, then each explicit flag over it (unset flags keep --view's or the default).
    ViewSpec Spec() const;
};

/// Writes `text` to `path` atomically (a temporary beside it, renamed when complete); IoError
/// "PATH: cannot write the WHAT".
void WriteTextFile(const std::string& path, const std::string& text, const std::string& what);

/// Writes an image of code values / 255 (as CompareImages' encoded domain, softcam::gl's RGBA8
/// readback, DifferenceHeatMap) as an 8-bit PNG, with its alpha or without; untagged values are
/// written as they are.
void WriteCodeValuesPng(const std::string& path, const ImageRGBA& codes, bool alpha);

/// Adds --view and --yaw, --pitch, --roll, --fov, --lens, --curved, --fisheye (render, validate).
void AddCameraOptions(CLI::App* command, CameraFlags* camera);

/// How render, view and bench reach a pyramid over HTTP (issue 8).
struct HttpFlags {
    int connections = 6;
    std::string cacheDir;
    int cacheMb = 1024;
    DziRemoteOptions Options() const;
};
/// Adds --http-connections, --http-cache and --http-cache-mb.
void AddHttpOptions(CLI::App* command, HttpFlags* flags);

/// Parses "WxH" (each 1..65536); throws UsageError naming the flag.
void ParseSize(const std::string& text, const std::string& flag, int* width, int* height);

}  // namespace softcam::cli
