// softcam-xshot: a screenshot of an X11 window (by a substring of its name) as a PNG, for the
// viewer's Xvfb tests and scripts/screenshot.sh: what the X server shows, not what softcam meant
// to show. Waits up to --wait seconds for the window to appear.
//
//   softcam-xshot NAME OUT.png [--wait SECONDS]
//
// Exit codes: 0 written, 1 no such window or X error, 2 bad arguments.
#include <X11/Xlib.h>
#include <X11/Xutil.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "core/error.h"
#include "core/image_io.h"

namespace {

/// The first mapped window under `w` whose name contains `name` (depth first), or 0.
Window FindWindow(Display* display, Window w, const std::string& name) {
    char* title = nullptr;
    if (XFetchName(display, w, &title) && title) {
        const bool match = std::string(title).find(name) != std::string::npos;
        XFree(title);
        XWindowAttributes a;
        if (match && XGetWindowAttributes(display, w, &a) && a.map_state == IsViewable) return w;
    }
    Window root = 0, parent = 0, *children = nullptr;
    unsigned count = 0;
    if (!XQueryTree(display, w, &root, &parent, &children, &count)) return 0;
    Window found = 0;
    for (unsigned i = 0; i < count && !found; ++i) found = FindWindow(display, children[i], name);
    if (children) XFree(children);
    return found;
}

/// The channel of `pixel` under `mask` as 8 bits.
unsigned Channel(unsigned long pixel, unsigned long mask) {
    if (mask == 0) return 0;
    int shift = 0;
    while (!((mask >> shift) & 1)) ++shift;
    const unsigned long max = mask >> shift;
    return unsigned(((pixel & mask) >> shift) * 255 / max);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3 && !(argc == 5 && std::strcmp(argv[3], "--wait") == 0)) {
        std::fprintf(stderr, "usage: softcam-xshot WINDOW-NAME OUT.png [--wait SECONDS]\n");
        return 2;
    }
    const std::string name = argv[1], out = argv[2];
    const double wait = argc == 5 ? std::atof(argv[4]) : 0;
    Display* display = XOpenDisplay(nullptr);
    if (!display) {
        std::fprintf(stderr, "softcam-xshot: cannot open the display '%s'\n", std::getenv("DISPLAY") ? std::getenv("DISPLAY") : "");
        return 1;
    }
    const auto start = std::chrono::steady_clock::now();
    Window window = 0;
    for (;;) {
        window = FindWindow(display, DefaultRootWindow(display), name);
        if (window || std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= wait) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (!window) {
        std::fprintf(stderr, "softcam-xshot: no window named '%s'\n", name.c_str());
        XCloseDisplay(display);
        return 1;
    }
    XWindowAttributes a;
    XGetWindowAttributes(display, window, &a);
    XImage* image = XGetImage(display, window, 0, 0, unsigned(a.width), unsigned(a.height), AllPlanes, ZPixmap);
    if (!image) {
        std::fprintf(stderr, "softcam-xshot: cannot read the window '%s'\n", name.c_str());
        XCloseDisplay(display);
        return 1;
    }
    softcam::PngImage png;
    png.width = a.width;
    png.height = a.height;
    png.channels = 4;
    png.bits = 8;
    png.pixels.resize(size_t(a.width) * size_t(a.height) * 4);
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x) {
            const unsigned long p = XGetPixel(image, x, y);
            uint16_t* d = &png.pixels[(size_t(y) * size_t(a.width) + size_t(x)) * 4];
            d[0] = uint16_t(Channel(p, image->red_mask));
            d[1] = uint16_t(Channel(p, image->green_mask));
            d[2] = uint16_t(Channel(p, image->blue_mask));
            d[3] = 255;
        }
    XDestroyImage(image);
    XCloseDisplay(display);
    try {
        softcam::WritePng(out, png);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "softcam-xshot: %s\n", e.what());
        return 1;
    }
    return 0;
}
