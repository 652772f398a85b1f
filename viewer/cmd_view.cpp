// softcam view: the SDL2 viewer (issue 6; docs/viewer.md). The event thread turns SDL events into
// viewer::Action values and applies them to the ViewerState; a render thread draws each frame
// (the raster path, progressive over pyramids: it never waits for tiles), meters it, tones it,
// draws the HUD, the icons and the help, encodes it for the display and hands the 8-bit codes
// back to the event thread, which copies them into the window's framebuffer (or uploads them to
// a streaming texture of an SDL renderer: viewer/presenter.h) and presents.
#define SDL_MAIN_HANDLED
#include <SDL.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <tbb/task_arena.h>

#include "core/bitmap_font.h"
#include "core/error.h"
#include "core/image_io.h"
#include "core/math.h"
#include "raster/mesh_renderer.h"
#include "tonemap/color_pipeline.h"
#include "tonemap/exposure.h"
#include "tonemap/hud.h"
#include "tonemap/statistics.h"
#include "viewer/cli_common.h"
#include "viewer/display_flags.h"
#include "viewer/frame_rate.h"
#include "viewer/pipeline.h"
#include "viewer/presenter.h"
#include "viewer/viewer_script.h"
#include "viewer/viewer_state.h"

#ifndef SOFTCAM_DATA_DIR
#define SOFTCAM_DATA_DIR "data"
#endif

namespace softcam::cli {

namespace {

using Clock = std::chrono::steady_clock;

/// How long a finished script waits for the view to come to rest and its tiles to arrive.
constexpr double kScriptSettleSeconds = 10;

struct ViewArgs {
    std::string input;
    std::string size = "1280x720";
    CameraFlags camera;
    InputMappingOptions mapping;
    std::string tonemap = "auto";
    std::optional<double> exposure, evBias;
    std::string script;
    std::string record;
    double fps = 30;
    bool noIcons = false;
    bool hud = false;
    int threads = 0;
    int cacheMb = 0;
    HttpFlags http;
    DisplayFlags display;
    bool quiet = false;
    std::string present = "framebuffer";
};

// ---------------------------------------------------------------------------------------------
// The render thread's side.

/// What the event thread asks the render thread to draw: copies of the state.
struct FrameRequest {
    ViewSpec spec;
    int width = 0, height = 0;
    tonemap::ToneSettings tone;
    bool toneChanged = false;
    bool locked = false;
    bool hud = false, help = false;
    std::vector<viewer::IconInfo> icons;
    double uiScale = 1;
    tonemap::WindowByteOrder order = tonemap::WindowByteOrder::Rgba;  ///< the presenter's
    double time = 0;       ///< the exposure's clock, seconds
    bool keepPng = false;  ///< --record: keep the encoded image
    double fps = 0;        ///< for the HUD
};

struct FrameResult {
    int width = 0, height = 0;
    std::vector<uint8_t> rgba;  ///< width x height x 4 in the request's byte order, alpha 255
    PngImage png;               ///< when keepPng
    bool complete = true;       ///< every tile the frame samples and its metering reads was resident
    bool gliding = false;       ///< the exposure is still more than 1/64 stop from its target
    bool retrying = false;      ///< tiles it lacks will be asked for again (a server away)
    double renderMs = 0, meterMs = 0, toneMs = 0, encodeMs = 0, totalMs = 0;
    /// Progressive frames so far drawn in one pass (their tiles predicted) and drawn twice.
    uint64_t predictedFrames = 0, redrawnFrames = 0;
};

double MsSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

std::string IconText(const std::string& label) {
    if (label == "camera") return "CAM";
    if (label == "compressive") return "CMP";
    if (label == "perspective") return "PER";
    if (label == "cylindrical") return "CYL";
    if (label == "spherical") return "SPH";
    if (label == "fisheye") return "FSH";
    std::string s = label.substr(0, 3);
    for (char& c : s) c = char(std::toupper(static_cast<unsigned char>(c)));
    return s;
}

/// Clips the frame's display-linear colour to display white inside [x0, x1) x [y0, y1), so that a
/// translucent dark backdrop drawn next darkens super-white (HDR) pixels too.
void ClipToWhite(ImageRGBA& frame, int x0, int y0, int x1, int y1) {
    x0 = std::max(x0, 0), y0 = std::max(y0, 0);
    x1 = std::min(x1, frame.Width()), y1 = std::min(y1, frame.Height());
    for (int y = y0; y < y1; ++y) {
        for (int x = x0; x < x1; ++x) {
            float* p = frame.Pixel(x, y);
            const float a = std::clamp(p[3], 0.0f, 1.0f);
            for (int c = 0; c < 3; ++c) p[c] = std::clamp(p[c], 0.0f, a);
        }
    }
}

/// DrawText with its background over clipped pixels.
void DrawTextBox(ImageRGBA& frame, int x, int y, const std::string& text, const font::TextStyle& style) {
    const font::TextSize size = font::MeasureText(text, style.scale);
    const int pad = style.padding * style.scale;
    ClipToWhite(frame, x - pad, y - pad, x + size.width + pad, y + size.height + pad);
    font::DrawText(frame, x, y, text, style);
}

void DrawIcons(ImageRGBA& frame, const std::vector<viewer::IconInfo>& icons, double uiScale) {
    const int scale = std::max(1, int(std::lround(uiScale)));
    for (const viewer::IconInfo& icon : icons) {
        const int x0 = int(std::lround(icon.rect.x)), y0 = int(std::lround(icon.rect.y));
        const int x1 = int(std::lround(icon.rect.x + icon.rect.w)), y1 = int(std::lround(icon.rect.y + icon.rect.h));
        ClipToWhite(frame, x0, y0, x1, y1);
        font::FillRect(frame, x0, y0, x1, y1, {0.02f, 0.02f, 0.02f, 0.75f});
        const font::Rgba edge = {0.8f, 0.8f, 0.8f, 1.0f};
        font::FillRect(frame, x0, y0, x1, y0 + scale, edge);
        font::FillRect(frame, x0, y1 - scale, x1, y1, edge);
        font::FillRect(frame, x0, y0, x0 + scale, y1, edge);
        font::FillRect(frame, x1 - scale, y0, x1, y1, edge);
        const std::string text = IconText(icon.label);
        const font::TextSize size = font::MeasureText(text, scale);
        font::TextStyle style;
        style.scale = scale;
        font::DrawText(frame, x0 + (x1 - x0 - size.width) / 2, y0 + (y1 - y0 - size.height) / 2 - 2 * scale, text, style);
        // The state's index in its cycle: one small square per state, the current one lit.
        const int dot = 2 * scale, gap = scale;
        const int total = icon.states * dot + (icon.states - 1) * gap;
        int x = x0 + (x1 - x0 - total) / 2;
        const int y = y1 - 6 * scale;
        for (int s = 0; s < icon.states; ++s, x += dot + gap) {
            const font::Rgba c = s == icon.state ? font::Rgba{1.0f, 0.6f, 0.1f, 1.0f} : font::Rgba{0.35f, 0.35f, 0.35f, 1.0f};
            font::FillRect(frame, x, y, x + dot, y + dot, c);
        }
    }
}

class FrameRenderer {
public:
    FrameRenderer(Scene& scene, const tonemap::ColorPipeline& colour, const tonemap::ToneSettings& tone, int threads)
        : scene_(scene), colour_(colour), luma_(colour.LuminanceWeights()), controller_(tone) {
        // --threads N: every stage of the frame in one arena of N (the renderer then uses the
        // arena it runs in); 0: oneTBB's default arena, all cores.
        if (threads > 0) arena_.emplace(threads);
    }

    /// `spare`: a presented frame's buffer to reuse (or empty).
    FrameResult Render(const FrameRequest& r, std::vector<uint8_t> spare) {
        if (!arena_) return RenderHere(r, std::move(spare));
        FrameResult result;
        arena_->execute([&] { result = RenderHere(r, std::move(spare)); });
        return result;
    }

private:
    FrameResult RenderHere(const FrameRequest& r, std::vector<uint8_t> spare) {
        FrameResult result;
        const auto start = Clock::now();
        if (r.toneChanged) controller_.SetSettings(r.tone);
        controller_.SetLocked(r.locked);
        const View view = ResolveView(r.spec, r.width, r.height, scene_.mapping.projection);
        // The frames live across calls: rendering into last frame's memory faults in no new pages.
        ImageRGBA& frame = progressive_.image;
        // The metering's texel half (MeterFrameResident without the frame) runs beside the
        // rendering: the mesh building at its start is mostly serial and would leave the other
        // core idle. The frame's own histograms follow it.
        std::vector<TileKey> meterMissing;
        TexelMeterBeside meter(scene_, view, luma_, &meterMissing);
        if (scene_.cache) {
            // The last frame's metering lacked these (its context reaches beyond the view).
            progressive_.alsoWanted = meterMissing_;
            raster::RenderRasterProgressiveInto(*scene_.cache, scene_.mapping, view, options_, progressive_);
            result.complete = progressive_.complete;
            result.retrying = progressive_.tilesRetrying > 0;
            tilesMissing_ = progressive_.tilesMissing;
            result.predictedFrames = progressive_.predictedFrames;
            result.redrawnFrames = progressive_.redrawnFrames;
        } else {
            // The view histograms counted tile by tile as the frame is drawn (docs/viewer.md).
            raster::RasterRenderOptions frameOptions = options_;
            meter.CountViewWhileRendering(frameOptions, view.width, view.height);
            raster::RenderRasterInto(MipChainTexels(*scene_.mips), scene_.mapping, view, frameOptions, frame);
        }
        result.renderMs = MsSince(start);
        auto t = Clock::now();
        const tonemap::FrameHistograms histograms = meter.Finish(frame);
        meterMissing_ = std::move(meterMissing);
        // Exposure from coarser stand-ins is not the settled picture: draw again once they arrive.
        result.complete = result.complete && meterMissing_.empty();
        const tonemap::ExposureStatistics stats = tonemap::AnalyseHistograms(histograms);
        // Where the exposure is going: the same statistics long after (beta = 1).
        tonemap::ExposureController probe = controller_;
        const tonemap::ToneParameters params = controller_.Update(stats, r.time);
        const tonemap::ToneParameters settled = probe.Update(stats, r.time + 1e6);
        auto stops = [](double a, double b) {
            return (a > 0 && b > 0 && std::isfinite(a) && std::isfinite(b)) ? std::fabs(dmath::Log2(a / b)) : 0.0;
        };
        result.gliding = !params.locked && (stops(params.finalScale, settled.finalScale) > 1.0 / 64 ||
                                            stops(params.lWhite, settled.lWhite) > 1.0 / 64);
        result.meterMs = MsSince(t);
        t = Clock::now();
        tonemap::ApplyTone(frame, params, luma_);
        if (r.hud) {
            tonemap::DrawHud(frame, stats, params);
            DrawHudText(frame, r);
        }
        DrawIcons(frame, r.icons, r.uiScale);
        if (r.help) DrawHelp(frame, r.uiScale);
        result.toneMs = MsSince(t);
        t = Clock::now();
        result.width = frame.Width();
        result.height = frame.Height();
        result.rgba = std::move(spare);
        result.rgba.resize(frame.PixelCount() * 4);
        colour_.EncodeRgba8(frame, result.rgba.data(), r.order);
        if (r.keepPng) result.png = colour_.Encode(frame);  // --record: the same codes, at full depth
        result.encodeMs = MsSince(t);
        result.totalMs = MsSince(start);
        last_ = result;
        last_.rgba.clear();
        last_.png = {};
        return result;
    }

    void DrawHudText(ImageRGBA& frame, const FrameRequest& r) {
        const int scale = std::max(1, int(std::lround(r.uiScale)));
        char line[256];
        std::string text;
        std::snprintf(line, sizeof line, "%.1f fps  frame %.1f ms: render %.1f meter %.1f tone %.1f encode %.1f\n", r.fps,
                      last_.totalMs, last_.renderMs, last_.meterMs, last_.toneMs, last_.encodeMs);
        text += line;
        if (scene_.cache) {
            const TileCacheStats s = scene_.cache->Stats();
            std::snprintf(line, sizeof line,
                          "cache %.0f / %.0f MiB  loads %llu  in flight %zu  queued %zu  failed %llu  retrying %llu  missing %zu\n",
                          double(s.bytesResident) / 1048576.0, double(s.bytesBudget) / 1048576.0,
                          (unsigned long long)s.loads, s.inFlight, s.queued, (unsigned long long)s.failures,
                          (unsigned long long)s.transientFailures, tilesMissing_);
            text += line;
            // A remote pyramid's requests (issue 8): what is in flight on the network.
            if (const std::string remote = scene_.cache->Source().StatusLine(); !remote.empty()) text += remote + "\n";
        } else {
            text += scene_.storage + "\n";
        }
        text += r.spec.ToString();
        font::TextStyle style;
        style.scale = scale;
        style.background = font::Rgba{0.0f, 0.0f, 0.0f, 0.6f};
        style.padding = 2;
        const font::TextSize size = font::MeasureText(text, scale);
        DrawTextBox(frame, 8 * scale, frame.Height() - size.height - 8 * scale, text, style);
    }

    void DrawHelp(ImageRGBA& frame, double uiScale) {
        const int scale = std::max(1, int(std::lround(uiScale)));
        std::string text;
        for (const std::string& l : viewer::ViewerState::HelpLines()) text += l + "\n";
        if (!text.empty()) text.pop_back();
        font::TextStyle style;
        style.scale = scale;
        style.background = font::Rgba{0.0f, 0.0f, 0.0f, 0.8f};
        style.padding = 3;
        const font::TextSize size = font::MeasureText(text, scale);
        DrawTextBox(frame, std::max(4, (frame.Width() - size.width) / 2), std::max(4, (frame.Height() - size.height) / 2),
                    text, style);
    }

    Scene& scene_;
    const tonemap::ColorPipeline& colour_;
    tonemap::LumaWeights luma_;
    tonemap::ExposureController controller_;
    std::optional<tbb::task_arena> arena_;  ///< with --threads N
    raster::RasterRenderOptions options_;   ///< threads 0: the arena the frame runs in
    raster::ProgressiveFrame progressive_;  // the frame (and its recording pass), kept across calls
    std::vector<TileKey> meterMissing_;     // the tiles the last frame's metering lacked
    FrameResult last_;
    size_t tilesMissing_ = 0;
};

/// The mailbox between the threads: at most one request and one result at a time.
struct Mailbox {
    std::mutex mutex;
    std::condition_variable cv;
    std::optional<FrameRequest> request;
    std::optional<FrameResult> result;
    std::vector<uint8_t> spare;  ///< a presented frame's pixels, handed back for reuse
    bool quit = false;
    std::string error;
};

// ---------------------------------------------------------------------------------------------
// The event thread's side.

std::optional<viewer::Key> MapKey(SDL_Keycode sym, bool shift) {
    using viewer::Key;
    switch (sym) {
        case SDLK_LEFT: return Key::Left;
        case SDLK_RIGHT: return Key::Right;
        case SDLK_UP: return Key::Up;
        case SDLK_DOWN: return Key::Down;
        case SDLK_PLUS: return Key::Plus;
        case SDLK_EQUALS: return Key::Plus;  // '+' is shift+'=' on most layouts
        case SDLK_MINUS: return Key::Minus;
        case SDLK_KP_PLUS: return Key::KeypadPlus;
        case SDLK_KP_MINUS: return Key::KeypadMinus;
        case SDLK_HOME: return Key::Home;
        case SDLK_t: return Key::T;
        case SDLK_e: return Key::E;
        case SDLK_k: return Key::K;
        case SDLK_l: return Key::L;
        case SDLK_h: return Key::H;
        case SDLK_i: return Key::I;
        case SDLK_QUESTION: return Key::Question;
        case SDLK_SLASH: return shift ? std::optional<Key>(Key::Question) : std::nullopt;
        case SDLK_v: return Key::V;
        case SDLK_f: return Key::F;
        case SDLK_ESCAPE: return Key::Escape;
        default: return std::nullopt;
    }
}

struct SdlContext {
    SDL_Window* window = nullptr;
    std::unique_ptr<Presenter> presenter;  ///< on the window: destroyed first
    ~SdlContext() {
        presenter.reset();
        if (window) SDL_DestroyWindow(window);
        SDL_Quit();
    }
};

std::string RecordPath(const std::string& dir, uint64_t k) {
    char name[64];
    std::snprintf(name, sizeof name, "frame-%04llu.png", (unsigned long long)k);
    return (std::filesystem::path(dir) / name).string();
}

void RunView(const ViewArgs& a) {
    // Everything the user typed first, then the files, then the display.
    int width = 0, height = 0;
    ParseSize(a.size, "--size", &width, &height);
    ViewSpec spec = a.camera.Spec();
    tonemap::ToneSettings tone;
    tone.mode = *tonemap::ParseToneMode(a.tonemap);
    if (a.exposure) {
        if (!std::isfinite(*a.exposure) || std::fabs(*a.exposure) > 64) throw UsageError("--exposure must be within [-64, 64] stops");
        if (tone.mode != tonemap::ToneMode::Fixed) throw UsageError("--exposure applies to --tonemap fixed; use --ev-bias");
        tone.exposureEv = *a.exposure;
    }
    if (a.evBias) {
        if (!std::isfinite(*a.evBias) || std::fabs(*a.evBias) > 16) throw UsageError("--ev-bias must be within [-16, 16] stops");
        if (tone.mode == tonemap::ToneMode::Fixed) throw UsageError("--ev-bias applies to --tonemap auto and compressive");
        tone.evBias = *a.evBias;
    }
    if (!(std::isfinite(a.fps) && a.fps >= 1 && a.fps <= 1000)) throw UsageError("--fps must be within [1, 1000]");
    const bool recording = !a.record.empty();
    if (recording && a.script.empty()) throw UsageError("--record needs --script (the recording ends with the script)");
    const tonemap::DisplaySpec displaySpec =
        ToDisplaySpec(a.display, a.mapping.colorspace ? *a.mapping.colorspace : std::string());
    std::optional<viewer::ScriptPlayer> player;
    if (!a.script.empty()) player.emplace(viewer::LoadScript(a.script));
    const std::string input = a.input.empty() ? std::string(SOFTCAM_DATA_DIR) + "/sample-courtyard.exr" : a.input;
    if (recording) {
        std::error_code ec;
        std::filesystem::create_directories(a.record, ec);
        if (ec || !std::filesystem::is_directory(a.record)) throw IoError("--record " + a.record + ": cannot create the folder");
    }

    SDL_SetHint(SDL_HINT_NO_SIGNAL_HANDLERS, "1");
    if (SDL_Init(SDL_INIT_VIDEO) != 0) {
        throw IoError(std::string("softcam view needs a display, and SDL cannot open one (") + SDL_GetError() +
                      "); use softcam render for headless output");
    }
    SdlContext sdl;
    {
        // SDL falls back to its offscreen and dummy drivers when there is no display: that is
        // no window, unless asked for by name (SDL_VIDEODRIVER).
        const char* driver = SDL_GetCurrentVideoDriver();
        const char* asked = SDL_getenv("SDL_VIDEODRIVER");
        const std::string name = driver ? driver : "";
        if ((name == "offscreen" || name == "dummy" || name.empty()) && !(asked && name == asked)) {
            throw IoError("softcam view needs a display, and SDL found none (no DISPLAY or WAYLAND_DISPLAY); use "
                          "softcam render for headless output");
        }
    }

    SceneOptions sceneOptions;
    sceneOptions.cacheBytes = uint64_t(a.cacheMb) << 20;
    sceneOptions.remote = a.http.Options();
    BuildProgressBar bar(!a.quiet);
    sceneOptions.buildProgress = [&bar](const BuildProgress& p) { bar.Update(p); };
    Scene scene = LoadScene(input, a.mapping, sceneOptions);
    bar.Finish();
    if (!a.quiet) {
        for (const std::string& note : scene.notes) Notice(note);
    }
    const tonemap::ColorPipeline colour = tonemap::ColorPipeline::Create(scene.primaries, displaySpec);

    sdl.window = SDL_CreateWindow(("softcam view " + std::filesystem::path(input).filename().string()).c_str(),
                                  SDL_WINDOWPOS_CENTERED, SDL_WINDOWPOS_CENTERED, width, height,
                                  SDL_WINDOW_RESIZABLE | SDL_WINDOW_ALLOW_HIGHDPI);
    if (!sdl.window) throw IoError(std::string("cannot open a window: ") + SDL_GetError());
    const PresentPath presentPath = ParsePresentPath(a.present);
    sdl.presenter = std::make_unique<Presenter>(sdl.window, presentPath);
    if (sdl.presenter->Path() != presentPath && !a.quiet) {
        Notice("the window has no framebuffer SDL can give (" + sdl.presenter->FallbackReason() + "); presenting through " +
               sdl.presenter->Describe());
    }
    int drawW = width, drawH = height;
    sdl.presenter->DrawableSize(&drawW, &drawH);
    int winW = width, winH = height;
    SDL_GetWindowSize(sdl.window, &winW, &winH);

    viewer::ViewerConfig config;
    config.input = scene.mapping;
    config.home = spec;
    config.width = std::max(1, drawW);
    config.height = std::max(1, drawH);
    config.tone = tone;
    config.hud = a.hud;
    config.icons = !a.noIcons;
    config.uiScale = winW > 0 ? std::max(1.0, double(drawW) / double(winW)) : 1.0;
    viewer::ViewerState state(config);

    const Uint32 wakeEvent = SDL_RegisterEvents(1);
    Mailbox box;
    std::thread renderThread([&] {
        try {
            FrameRenderer renderer(scene, colour, tone, a.threads);
            for (;;) {
                FrameRequest request;
                std::vector<uint8_t> spare;
                {
                    std::unique_lock lock(box.mutex);
                    box.cv.wait(lock, [&] { return box.quit || box.request.has_value(); });
                    if (box.quit) break;
                    request = std::move(*box.request);
                    box.request.reset();
                    spare = std::move(box.spare);
                }
                FrameResult result = renderer.Render(request, std::move(spare));
                {
                    std::lock_guard lock(box.mutex);
                    box.result = std::move(result);
                }
                SDL_Event e{};
                e.type = wakeEvent;
                SDL_PushEvent(&e);
            }
        } catch (const std::exception& e) {
            std::lock_guard lock(box.mutex);
            box.error = e.what();
            box.quit = true;
        } catch (...) {
            std::lock_guard lock(box.mutex);
            box.error = "unknown error on the render thread";
            box.quit = true;
        }
        SDL_Event e{};
        e.type = wakeEvent;
        SDL_PushEvent(&e);
    });
    struct Joiner {
        Mailbox& box;
        std::thread& thread;
        ~Joiner() {
            {
                std::lock_guard lock(box.mutex);
                box.quit = true;
            }
            box.cv.notify_all();
            if (thread.joinable()) thread.join();
        }
    } joiner{box, renderThread};

    bool done = false;
    bool inFlight = false;
    bool lastComplete = true, lastGliding = false, lastRetrying = false;
    // While tiles wait for a retry (a server away, issue 8) the frame is drawn again this often,
    // so that the cache asks for them when their wait is over.
    constexpr double kRetryRedrawSeconds = 0.25;
    bool toneChanged = true;
    bool leftDown = false;
    double mouseX = 0, mouseY = 0;
    uint64_t recorded = 0, presented = 0;
    double fpsShown = 0;
    int retries = 0;
    const auto start = Clock::now();
    auto lastTick = start, lastPresent = start, lastSubmit = start;
    viewer::FrameRateMeter frameRate;  // the session's presents: continuous fps, the slowest second
    double renderMsSum = 0;
    uint64_t predictedFrames = 0, redrawnFrames = 0;
    double stageMs[4] = {0, 0, 0, 0};  // render, meter, tone, encode
    std::optional<FrameRequest> lastRequest;

    auto seconds = [&](Clock::time_point t) { return std::chrono::duration<double>(t - start).count(); };
    auto scaleX = [&]() {
        int ww = 1, wh = 1, dw = 1, dh = 1;
        SDL_GetWindowSize(sdl.window, &ww, &wh);
        sdl.presenter->DrawableSize(&dw, &dh);
        return std::pair<double, double>(ww > 0 ? double(dw) / ww : 1.0, wh > 0 ? double(dh) / wh : 1.0);
    };
    auto handleEffects = [&](const viewer::Effects& fx) {
        for (const std::string& line : fx.printed) {
            std::printf("%s\n", line.c_str());
            std::fflush(stdout);
        }
        if (fx.toggleFullscreen) {
            const bool fs = (SDL_GetWindowFlags(sdl.window) & SDL_WINDOW_FULLSCREEN_DESKTOP) != 0;
            SDL_SetWindowFullscreen(sdl.window, fs ? 0 : SDL_WINDOW_FULLSCREEN_DESKTOP);
        }
        if (fx.toneChanged) toneChanged = true;
        if (fx.quit) done = true;
    };
    // SOFTCAM_VIEW_TRACE=1: every action from SDL on stderr, in the --script syntax.
    const bool trace = SDL_getenv("SOFTCAM_VIEW_TRACE") != nullptr;
    auto apply = [&](const viewer::Action& action) {
        if (trace && !std::holds_alternative<viewer::Tick>(action)) {
            std::fprintf(stderr, "%.3f %s\n", seconds(Clock::now()), viewer::ToString(action).c_str());
        }
        handleEffects(state.Apply(action));
    };
    auto handle = [&](const SDL_Event& e) {
        if (e.type == SDL_QUIT) {
            done = true;
        } else if (e.type == SDL_WINDOWEVENT) {
            if (e.window.event == SDL_WINDOWEVENT_SIZE_CHANGED || e.window.event == SDL_WINDOWEVENT_DISPLAY_CHANGED) {
                // A resize, or a move to a screen of another pixel density (hi-DPI): the
                // drawable size and its pixels per window unit, which scale the icons and text.
                int dw = 1, dh = 1, ww = 1, wh = 1;
                sdl.presenter->DrawableSize(&dw, &dh);
                SDL_GetWindowSize(sdl.window, &ww, &wh);
                apply(viewer::Resize{dw, dh, ww > 0 ? std::max(1.0, double(dw) / double(ww)) : 1.0});
            } else if (e.window.event == SDL_WINDOWEVENT_FOCUS_LOST) {
                leftDown = false;
                apply(viewer::FocusLost{});
            } else if (e.window.event == SDL_WINDOWEVENT_EXPOSED) {
                state.RequestRedraw();
            } else if (e.window.event == SDL_WINDOWEVENT_CLOSE) {
                done = true;
            }
        } else if (e.type == SDL_KEYDOWN || e.type == SDL_KEYUP) {
            const bool shift = (e.key.keysym.mod & KMOD_SHIFT) != 0;
            const std::optional<viewer::Key> key = MapKey(e.key.keysym.sym, shift);
            if (!key) return;
            if (e.type == SDL_KEYDOWN) {
                apply(viewer::KeyDown{*key, shift, e.key.repeat != 0});
            } else {
                apply(viewer::KeyUp{*key});
            }
        } else if (e.type == SDL_MOUSEBUTTONDOWN || e.type == SDL_MOUSEBUTTONUP) {
            const auto [sx, sy] = scaleX();
            const double x = e.button.x * sx, y = e.button.y * sy;
            mouseX = x, mouseY = y;
            const bool shift = (SDL_GetModState() & KMOD_SHIFT) != 0;
            if (e.button.button == SDL_BUTTON_LEFT) {
                if (e.type == SDL_MOUSEBUTTONDOWN) {
                    leftDown = true;
                    apply(viewer::DragStart{x, y});
                    if (e.button.clicks == 2) apply(viewer::DoubleClick{x, y, viewer::MouseButton::Left, shift});
                } else if (leftDown) {
                    leftDown = false;
                    apply(viewer::DragEnd{x, y});
                }
            } else if (e.button.button == SDL_BUTTON_RIGHT && e.type == SDL_MOUSEBUTTONDOWN && e.button.clicks == 2) {
                apply(viewer::DoubleClick{x, y, viewer::MouseButton::Right, shift});
            }
        } else if (e.type == SDL_MOUSEMOTION) {
            const auto [sx, sy] = scaleX();
            mouseX = e.motion.x * sx, mouseY = e.motion.y * sy;
            if (leftDown) apply(viewer::DragMove{mouseX, mouseY});
        } else if (e.type == SDL_MOUSEWHEEL) {
            const auto [sx, sy] = scaleX();
            mouseX = e.wheel.mouseX * sx, mouseY = e.wheel.mouseY * sy;  // SDL 2.26: the cursor at the wheel event
            double steps = e.wheel.preciseY;
            if (e.wheel.direction == SDL_MOUSEWHEEL_FLIPPED) steps = -steps;
            if (steps != 0) apply(viewer::Wheel{mouseX, mouseY, steps});
        }
    };
    auto makeRequest = [&](double time) {
        FrameRequest r;
        r.spec = state.Spec();
        r.width = state.Width();
        r.height = state.Height();
        r.tone = state.Tone();
        r.toneChanged = toneChanged;
        toneChanged = false;
        r.locked = state.ExposureLocked();
        r.hud = state.HudVisible();
        r.help = state.HelpVisible();
        r.icons = state.Icons();
        r.uiScale = state.UiScale();
        r.order = sdl.presenter->Order();
        r.time = time;
        r.keepPng = recording;
        r.fps = fpsShown;
        return r;
    };
    auto submit = [&](FrameRequest r) {
        lastRequest = r;
        {
            std::lock_guard lock(box.mutex);
            box.request = std::move(r);
        }
        box.cv.notify_one();
        inFlight = true;
        lastSubmit = Clock::now();
        state.ClearRedraw();
    };
    auto present = [&](FrameResult& f) {
        sdl.presenter->Present(f.rgba.data(), f.width, f.height);
        const auto now = Clock::now();
        const double interval = std::chrono::duration<double>(now - lastPresent).count();
        if (interval > 0) fpsShown = fpsShown == 0 ? 1 / interval : 0.9 * fpsShown + 0.1 / interval;
        frameRate.Presented(seconds(now));
        renderMsSum += f.totalMs;
        predictedFrames = f.predictedFrames, redrawnFrames = f.redrawnFrames;
        stageMs[0] += f.renderMs, stageMs[1] += f.meterMs, stageMs[2] += f.toneMs, stageMs[3] += f.encodeMs;
        lastPresent = now;
        ++presented;
        std::lock_guard lock(box.mutex);
        box.spare = std::move(f.rgba);
    };

    // Record mode: frame k shows the script at k / fps, each frame drawn until its tiles are in.
    uint64_t k = 0;
    while (!done) {
        int timeoutMs = 500;  // idle: nothing to draw, wait for input
        if (inFlight) {
            timeoutMs = 100;  // woken by the render thread's event
        } else if (recording || state.NeedsRedraw() || state.Animating()) {
            timeoutMs = 0;
        } else if (player || !lastComplete || lastGliding) {
            timeoutMs = 8;
        } else if (lastRetrying) {
            timeoutMs = int(kRetryRedrawSeconds * 1000);
        }
        SDL_Event e;
        if (SDL_WaitEventTimeout(&e, timeoutMs)) {
            handle(e);
            while (!done && SDL_PollEvent(&e)) handle(e);
        }
        {
            std::lock_guard lock(box.mutex);
            if (!box.error.empty()) throw Error("render thread: " + box.error);
        }
        const auto now = Clock::now();
        if (!recording) {
            const double dt = std::chrono::duration<double>(now - lastTick).count();
            lastTick = now;
            // A script's player ticks the state itself, up to the script's clock.
            if (!player) apply(viewer::Tick{dt});
            if (player) {
                handleEffects(player->AdvanceTo(state, seconds(now)));
                if (player->Finished()) {
                    if (!inFlight && lastComplete && !state.NeedsRedraw() && !state.Animating()) {
                        done = true;
                    } else if (seconds(now) > player->GetScript().EndTime() + kScriptSettleSeconds) {
                        // A view that never settles (a camera-pan drag or an arrow held at the
                        // end, tiles that cannot all fit the cache) must not keep a script alive.
                        Notice("the view was still " + std::string(lastComplete ? "moving" : "loading") + " " +
                               std::to_string(int(kScriptSettleSeconds)) + " s after the script's end; quitting");
                        done = true;
                    }
                }
            }
        }
        std::optional<FrameResult> result;
        {
            std::lock_guard lock(box.mutex);
            if (box.result) {
                result = std::move(box.result);
                box.result.reset();
            }
        }
        if (result) {
            inFlight = false;
            lastComplete = result->complete;
            lastGliding = result->gliding;
            lastRetrying = result->retrying;
            if (recording) {
                if (!result->complete && retries < 2000) {
                    // The same frame again once more tiles are in.
                    ++retries;
                    SDL_Delay(2);
                    lastRequest->toneChanged = false;
                    submit(*lastRequest);
                    continue;
                }
                retries = 0;
                present(*result);
                WritePng(RecordPath(a.record, recorded), result->png);
                ++recorded;
                if (player->Finished()) done = true;
            } else {
                // The next frame renders while this one is uploaded and presented.
                if (!done && (state.NeedsRedraw() || state.Animating() || !lastComplete || lastGliding)) {
                    submit(makeRequest(seconds(now)));
                }
                present(*result);
            }
        }
        if (done || inFlight) continue;
        if (recording) {
            const double t = double(k) / a.fps;
            handleEffects(player->AdvanceTo(state, t));
            ++k;
            if (!done) submit(makeRequest(t));
        } else if (state.NeedsRedraw() || state.Animating() ||
                   ((!lastComplete || lastGliding) && std::chrono::duration<double>(now - lastPresent).count() > 0.008) ||
                   (lastRetrying && std::chrono::duration<double>(now - lastPresent).count() > kRetryRedrawSeconds)) {
            submit(makeRequest(seconds(now)));
        }
    }
    const double wall = seconds(Clock::now());
    if (!a.quiet) {
        // Memory, for the soak test and for users sizing --cache-mb: the process's peak resident
        // set and the cache's peak against its budget.
        rusage usage{};
        getrusage(RUSAGE_SELF, &usage);
        std::string line = "softcam: view: peak memory " + std::to_string(usage.ru_maxrss / 1024) + " MiB";
        if (scene.cache) {
            const TileCacheStats s = scene.cache->Stats();
            line += "; tile cache peak " + std::to_string(s.peakBytesResident >> 20) + " MiB of a " +
                    std::to_string(s.bytesBudget >> 20) + " MiB budget, " + std::to_string(s.loads) + " tiles loaded, " +
                    std::to_string(s.evictions) + " evicted";
        }
        std::fprintf(stderr, "%s\n", line.c_str());
    }
    if (!a.quiet && presented > 0) {
        std::fprintf(stderr,
                     "softcam: view: %llu frames presented in %.2f s; %.1f fps while drawing; mean frame %.2f ms on the "
                     "render thread (render %.2f, meter %.2f, tone %.2f, encode %.2f); %llu frames predicted, %llu "
                     "redrawn; slowest second %d frames, longest interval %.1f ms\n",
                     (unsigned long long)presented, wall, frameRate.ContinuousFps(), renderMsSum / double(presented),
                     stageMs[0] / double(presented), stageMs[1] / double(presented), stageMs[2] / double(presented),
                     stageMs[3] / double(presented), (unsigned long long)predictedFrames,
                     (unsigned long long)redrawnFrames, frameRate.SlowestSecondFrames().value_or(0),
                     1000 * frameRate.LongestInterval());
    }
}

}  // namespace

void AddViewCommand(CLI::App& app) {
    auto args = std::make_shared<ViewArgs>();
    CLI::App* c = app.add_subcommand("view", "Open an input in a window and look around in it (SDL2)");
    c->footer(
        "Without FILE: the bundled sample (data/sample-courtyard.exr). Keys: arrows pan, wheel and +/- zoom,\n"
        "double-click zooms, Home returns, T tone mode, E/Shift+E exposure, K lock, L lens, H pan UI,\n"
        "I HUD, ? help, V prints the view, F full screen, Esc quits (docs/viewer.md).\n"
        "Needs a display: without one it exits with 1 (use softcam render instead).\n"
        "Exit codes: 0 success, 1 I/O or data error or no display, 2 bad flag or value.");
    c->add_option("input", args->input, "Input image, tiled OpenEXR pyramid or DZI (default: the bundled sample)");
    c->add_option("--size", args->size, "Window size WxH")->capture_default_str();
    c->add_option("--view", args->camera.view, "The initial camera: lens=...,fov=...,yaw=...,pitch=...,roll=...");
    c->add_option("--yaw", args->camera.yaw, "Initial yaw in degrees");
    c->add_option("--pitch", args->camera.pitch, "Initial pitch in degrees");
    c->add_option("--fov", args->camera.fov, "Initial field of view in degrees");
    c->add_option("--lens", args->camera.lens, "Initial lens")
        ->check(CLI::IsMember({"auto", "perspective", "cylindrical", "spherical", "fisheye"}));
    AddInputMappingOptions(c, &args->mapping);
    c->add_option("--tonemap", args->tonemap, "Initial tone mode (T cycles)")
        ->check(CLI::IsMember({"fixed", "auto", "compressive"}))->capture_default_str();
    c->add_option("--exposure", args->exposure, "Fixed mode: exposure in stops");
    c->add_option("--ev-bias", args->evBias, "Automatic modes: exposure compensation in stops");
    c->add_option("--script", args->script, "Replay timed input actions from FILE (docs/viewer.md), then exit");
    c->add_option("--record", args->record,
                  "With --script: save every frame as DIR/frame-NNNN.png, the script's clock at frame k being k/fps");
    c->add_option("--fps", args->fps, "--record's frame rate")->capture_default_str();
    c->add_flag("--no-icons", args->noIcons, "Hide the three mode icons");
    c->add_flag("--hud", args->hud, "Start with the HUD shown (I toggles)");
    c->add_option("--threads", args->threads, "Render threads (0 = all cores)")->check(CLI::Range(0, 1024));
    AddHttpOptions(c, &args->http);
    c->add_option("--cache-mb", args->cacheMb, "Tile cache budget in MiB (0 = a quarter of memory)")
        ->check(CLI::Range(0, 1 << 20));
    AddDisplayOptions(c, &args->display);
    c->add_option("--present", args->present,
                  "How frames reach the screen: framebuffer (the window's own, SDL_GetWindowSurface; the renderer "
                  "where SDL has none) or renderer (an SDL renderer's streaming texture)")
        ->check(CLI::IsMember({"framebuffer", "renderer"}))
        ->capture_default_str();
    c->add_flag("-q,--quiet", args->quiet, "Print only what V prints");
    c->callback([args] { RunView(*args); });
}

}  // namespace softcam::cli
