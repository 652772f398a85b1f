// How softcam view puts a finished frame on screen (docs/viewer.md "Presenting"). The render
// thread hands over 8-bit pixels; the event thread shows them through one of two paths:
//   * the window's own framebuffer (SDL_GetWindowSurface with SDL's framebuffer acceleration
//     off): on X11 a shared-memory image the X server copies from, so a frame costs one memcpy
//     when the render thread encodes in the framebuffer's byte order (Order());
//   * an SDL renderer and a streaming texture, SDL's default: on a machine without a GPU that is
//     Mesa's llvmpipe, whose texture upload and textured draw took 7% of the viewer's CPU time
//     while tiles streamed (docs/benchmarks.md), on the two cores the renderer needs.
// The framebuffer is the default; the renderer is the fallback where SDL offers no framebuffer
// (Wayland in SDL 2.26) and a choice (--present renderer).
#pragma once

#include <SDL.h>

#include <cstdint>
#include <string>

#include "tonemap/display.h"

namespace softcam::cli {

enum class PresentPath { Framebuffer, Renderer };

class Presenter {
public:
    /// Opens `preferred` on `window` (which must outlive the presenter), falling back from the
    /// framebuffer to the renderer when SDL cannot give the window one. Throws IoError when
    /// neither path opens.
    Presenter(SDL_Window* window, PresentPath preferred);
    ~Presenter();
    Presenter(const Presenter&) = delete;
    Presenter& operator=(const Presenter&) = delete;

    PresentPath Path() const { return path_; }
    /// Why the framebuffer was not used when it was preferred (SDL's message), else empty.
    const std::string& FallbackReason() const { return fallbackReason_; }
    /// "window framebuffer (SDL_PIXELFORMAT_RGB888)" or "SDL renderer opengl": for messages.
    std::string Describe() const;
    /// The byte order Present wants: the framebuffer's own where it is 8-bit RGB in four bytes
    /// (then a frame is copied as it is), else R, G, B, A.
    tonemap::WindowByteOrder Order() const { return order_; }
    /// The size in pixels a frame should have to fill the window (the drawable size, hi-DPI).
    void DrawableSize(int* width, int* height) const;
    /// Shows width x height pixels (4 bytes each, in Order(), rows packed). A frame of another
    /// size than the window (one drawn before a resize) is scaled to fill it. Throws IoError
    /// when SDL fails.
    void Present(const uint8_t* pixels, int width, int height);

private:
    void OpenRenderer();
    bool OpenFramebuffer();
    void PresentFramebuffer(const uint8_t* pixels, int width, int height);
    void PresentRenderer(const uint8_t* pixels, int width, int height);

    SDL_Window* window_;
    PresentPath path_ = PresentPath::Renderer;
    tonemap::WindowByteOrder order_ = tonemap::WindowByteOrder::Rgba;
    std::string fallbackReason_;
    // The framebuffer itself is asked for at each use: SDL replaces it when the window resizes.
    SDL_Renderer* renderer_ = nullptr;
    SDL_Texture* texture_ = nullptr;
    int textureWidth_ = 0, textureHeight_ = 0;
};

/// "framebuffer" or "renderer"; throws UsageError otherwise.
PresentPath ParsePresentPath(const std::string& name);

}  // namespace softcam::cli
