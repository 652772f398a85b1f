// softcam view's two ways to the screen (presenter.h).
#include "viewer/presenter.h"

#include <cstring>

#include "core/error.h"

namespace softcam::cli {
namespace {

// The mask a 32-bit pixel's byte k (in memory order) has in SDL's masks, on either endianness.
uint32_t ByteMask(int k) {
    uint8_t bytes[4] = {};
    bytes[k] = 0xFF;
    uint32_t mask;
    std::memcpy(&mask, bytes, sizeof mask);
    return mask;
}

// Whether pixels in `order` (alpha, or padding, in byte 3) are the format's bytes as they are.
bool HoldsOrder(const SDL_PixelFormat& f, tonemap::WindowByteOrder order) {
    if (f.BytesPerPixel != 4) return false;
    const bool bgra = order == tonemap::WindowByteOrder::Bgra;
    return f.Rmask == ByteMask(bgra ? 2 : 0) && f.Gmask == ByteMask(1) && f.Bmask == ByteMask(bgra ? 0 : 2);
}

Uint32 SdlFormat(tonemap::WindowByteOrder order) {
    return order == tonemap::WindowByteOrder::Bgra ? SDL_PIXELFORMAT_BGRA32 : SDL_PIXELFORMAT_RGBA32;
}

IoError SdlError(const std::string& what) { return IoError(what + ": " + SDL_GetError()); }

}  // namespace

PresentPath ParsePresentPath(const std::string& name) {
    if (name == "framebuffer") return PresentPath::Framebuffer;
    if (name == "renderer") return PresentPath::Renderer;
    throw UsageError("--present must be framebuffer or renderer, not '" + name + "'");
}

Presenter::Presenter(SDL_Window* window, PresentPath preferred) : window_(window) {
    if (preferred == PresentPath::Framebuffer && OpenFramebuffer()) return;
    OpenRenderer();
}

Presenter::~Presenter() {
    if (texture_) SDL_DestroyTexture(texture_);
    if (renderer_) SDL_DestroyRenderer(renderer_);
}

bool Presenter::OpenFramebuffer() {
    // SDL otherwise builds the "surface" on a renderer's texture where it can (on X11 too: that
    // is the llvmpipe path again); the user's SDL_FRAMEBUFFER_ACCELERATION still wins.
    SDL_SetHint(SDL_HINT_FRAMEBUFFER_ACCELERATION, "0");
    SDL_ClearError();  // a driver without framebuffers fails without a message
    const SDL_Surface* surface = SDL_GetWindowSurface(window_);
    if (!surface) {
        const char* error = SDL_GetError();
        fallbackReason_ = error && *error ? error : "the video driver has no window framebuffers";
        return false;
    }
    path_ = PresentPath::Framebuffer;
    order_ = HoldsOrder(*surface->format, tonemap::WindowByteOrder::Bgra) ? tonemap::WindowByteOrder::Bgra
                                                                          : tonemap::WindowByteOrder::Rgba;
    return true;
}

void Presenter::OpenRenderer() {
    renderer_ = SDL_CreateRenderer(window_, -1, 0);
    if (!renderer_) throw SdlError("cannot create an SDL renderer");
    path_ = PresentPath::Renderer;
    order_ = tonemap::WindowByteOrder::Rgba;
}

std::string Presenter::Describe() const {
    if (path_ == PresentPath::Framebuffer) {
        const SDL_Surface* surface = SDL_GetWindowSurface(window_);
        return std::string("window framebuffer (") +
               (surface ? SDL_GetPixelFormatName(surface->format->format) : "unavailable") + ")";
    }
    SDL_RendererInfo info{};
    SDL_GetRendererInfo(renderer_, &info);
    return std::string("SDL renderer ") + (info.name ? info.name : "?");
}

void Presenter::DrawableSize(int* width, int* height) const {
    if (path_ == PresentPath::Framebuffer) {
        if (const SDL_Surface* surface = SDL_GetWindowSurface(window_)) {
            *width = surface->w, *height = surface->h;
            return;
        }
        SDL_GetWindowSize(window_, width, height);
        return;
    }
    SDL_GetRendererOutputSize(renderer_, width, height);
}

void Presenter::Present(const uint8_t* pixels, int width, int height) {
    if (path_ == PresentPath::Framebuffer) return PresentFramebuffer(pixels, width, height);
    PresentRenderer(pixels, width, height);
}

void Presenter::PresentFramebuffer(const uint8_t* pixels, int width, int height) {
    SDL_Surface* surface = SDL_GetWindowSurface(window_);  // a new one after a resize
    if (!surface) throw SdlError("cannot get the window's framebuffer");
    const size_t rowBytes = size_t(width) * 4;
    if (width == surface->w && height == surface->h) {
        if (SDL_MUSTLOCK(surface) && SDL_LockSurface(surface) != 0) throw SdlError("cannot lock the window's framebuffer");
        if (HoldsOrder(*surface->format, order_)) {
            auto* out = static_cast<uint8_t*>(surface->pixels);
            for (int y = 0; y < height; ++y) {
                std::memcpy(out + size_t(y) * size_t(surface->pitch), pixels + size_t(y) * rowBytes, rowBytes);
            }
        } else if (SDL_ConvertPixels(width, height, SdlFormat(order_), pixels, int(rowBytes), surface->format->format,
                                     surface->pixels, surface->pitch) != 0) {
            if (SDL_MUSTLOCK(surface)) SDL_UnlockSurface(surface);
            throw SdlError("cannot convert a frame to the window's pixel format");
        }
        if (SDL_MUSTLOCK(surface)) SDL_UnlockSurface(surface);
    } else {
        // A frame drawn before the window changed size: stretched over it until the next one.
        SDL_Surface* frame = SDL_CreateRGBSurfaceWithFormatFrom(const_cast<uint8_t*>(pixels), width, height, 32,
                                                                int(rowBytes), SdlFormat(order_));
        if (!frame) throw SdlError("cannot wrap a frame in an SDL surface");
        SDL_SetSurfaceBlendMode(frame, SDL_BLENDMODE_NONE);
        const int blitted = SDL_BlitScaled(frame, nullptr, surface, nullptr);
        SDL_FreeSurface(frame);
        if (blitted != 0) throw SdlError("cannot scale a frame to the window");
    }
    if (SDL_UpdateWindowSurface(window_) != 0) throw SdlError("cannot show the window's framebuffer");
}

void Presenter::PresentRenderer(const uint8_t* pixels, int width, int height) {
    if (!texture_ || textureWidth_ != width || textureHeight_ != height) {
        if (texture_) SDL_DestroyTexture(texture_);
        texture_ = SDL_CreateTexture(renderer_, SdlFormat(order_), SDL_TEXTUREACCESS_STREAMING, width, height);
        if (!texture_) throw SdlError("cannot create an SDL texture");
        textureWidth_ = width, textureHeight_ = height;
    }
    SDL_UpdateTexture(texture_, nullptr, pixels, width * 4);
    SDL_SetRenderDrawColor(renderer_, 0, 0, 0, 255);
    SDL_RenderClear(renderer_);
    SDL_RenderCopy(renderer_, texture_, nullptr, nullptr);
    SDL_RenderPresent(renderer_);
}

}  // namespace softcam::cli
