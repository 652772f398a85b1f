// softcam: the one executable (DECISIONS D24). Parses the command line with CLI11 and maps every
// failure to a message and an exit code (D20): 0 success or help, 2 a bad flag or value, 1 an I/O
// or data error.
#include <CLI/CLI.hpp>
#include <malloc.h>

#include <cstdio>
#include <exception>

#include "core/error.h"
#include "viewer/cli_common.h"

int main(int argc, char** argv) {
    // Frames allocate and free buffers of megabytes (mesh, bins, frame images). glibc serves those
    // with fresh mmaps, which the kernel zero-fills page by page on every frame: measured, that
    // tripled the mesh and setup time of a 1080p frame. Keep them on the heap instead.
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
    CLI::App app{
        "softcam: a software camera for gigapixel, high-dynamic-range, wide-angle imagery.\n"
        "It renders panoramas (planar, cylindrical, spherical) through perspective, cylindrical,\n"
        "spherical and fisheye lenses, bit-exactly on the CPU.",
        "softcam"};
    app.require_subcommand(1);
    app.fallthrough(false);
    softcam::cli::AddRenderCommand(app);
    softcam::cli::AddBenchCommand(app);
    softcam::cli::AddBuildCommand(app);
    softcam::cli::AddCompareCommand(app);
    softcam::cli::AddInfoCommand(app);
    softcam::cli::AddPatternCommand(app);
    softcam::cli::AddValidateCommand(app);
    softcam::cli::AddVersionCommand(app);
    softcam::cli::AddViewCommand(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp&) {
        std::printf("%s", app.help().c_str());
        return 0;
    } catch (const CLI::CallForAllHelp&) {
        std::printf("%s", app.help("", CLI::AppFormatMode::All).c_str());
        return 0;
    } catch (const CLI::CallForVersion&) {
        std::printf("softcam %s\n", SOFTCAM_VERSION);
        return 0;
    } catch (const CLI::ParseError& e) {
        // Help for a subcommand is raised as CallForHelp from that subcommand; CLI11's exit()
        // prints the right help text for it.
        if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);
        std::fprintf(stderr, "softcam: %s\nRun with --help for usage.\n", e.what());
        return 2;
    } catch (const softcam::UsageError& e) {
        std::fprintf(stderr, "softcam: %s\n", e.what());
        return 2;
    } catch (const softcam::Error& e) {
        std::fprintf(stderr, "softcam: error: %s\n", e.what());
        return 1;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "softcam: error: out of memory\n");
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "softcam: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
