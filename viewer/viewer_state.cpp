#include "viewer/viewer_state.h"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "core/error.h"
#include "core/math.h"

namespace softcam::viewer {

namespace {

std::string Number(double v) {
    char buffer[64];
    const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
    return std::string(buffer, result.ptr);
}

bool Finite(double v) { return std::isfinite(v); }

// a - b wrapped into [-180, 180).
double WrapDelta(double a, double b) {
    double d = std::fmod(a - b, 360.0);
    if (d >= 180.0) d -= 360.0;
    if (d < -180.0) d += 360.0;
    return d;
}

bool SameSpec(const ViewSpec& a, const ViewSpec& b) {
    return a.lens == b.lens && a.curved == b.curved && a.fisheye == b.fisheye && a.fov == b.fov &&
           a.yaw == b.yaw && a.pitch == b.pitch && a.roll == b.roll;
}

constexpr std::array<LensChoice, 5> kLensCycle{LensChoice::Auto, LensChoice::Perspective, LensChoice::Cylindrical,
                                               LensChoice::Spherical, LensChoice::Fisheye};
constexpr std::array<tonemap::ToneMode, 3> kToneCycle{tonemap::ToneMode::Fixed, tonemap::ToneMode::Auto,
                                                      tonemap::ToneMode::Compressive};

template <typename T, size_t N>
int IndexOf(const std::array<T, N>& cycle, T value) {
    for (size_t i = 0; i < N; ++i)
        if (cycle[i] == value) return static_cast<int>(i);
    return 0;
}

}  // namespace

std::string ToString(PanMode mode) { return mode == PanMode::Map ? "map" : "camera"; }

std::string ToString(Key key) {
    switch (key) {
        case Key::Left: return "Left";
        case Key::Right: return "Right";
        case Key::Up: return "Up";
        case Key::Down: return "Down";
        case Key::Plus: return "+";
        case Key::Minus: return "-";
        case Key::KeypadPlus: return "KP+";
        case Key::KeypadMinus: return "KP-";
        case Key::Home: return "Home";
        case Key::T: return "T";
        case Key::E: return "E";
        case Key::K: return "K";
        case Key::L: return "L";
        case Key::H: return "H";
        case Key::I: return "I";
        case Key::Question: return "?";
        case Key::V: return "V";
        case Key::F: return "F";
        case Key::Escape: return "Esc";
    }
    return "?";
}

std::optional<Key> ParseKey(const std::string& name) {
    std::string n;
    for (char c : name) n += static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
    if (n == "left") return Key::Left;
    if (n == "right") return Key::Right;
    if (n == "up") return Key::Up;
    if (n == "down") return Key::Down;
    if (n == "+" || n == "plus") return Key::Plus;
    if (n == "-" || n == "minus") return Key::Minus;
    if (n == "kp+" || n == "kp_plus") return Key::KeypadPlus;
    if (n == "kp-" || n == "kp_minus") return Key::KeypadMinus;
    if (n == "home") return Key::Home;
    if (n == "t") return Key::T;
    if (n == "e") return Key::E;
    if (n == "k") return Key::K;
    if (n == "l") return Key::L;
    if (n == "h") return Key::H;
    if (n == "i") return Key::I;
    if (n == "?" || n == "question") return Key::Question;
    if (n == "v") return Key::V;
    if (n == "f") return Key::F;
    if (n == "esc" || n == "escape") return Key::Escape;
    return std::nullopt;
}

std::string ToString(Icon icon) {
    switch (icon) {
        case Icon::PanMode: return "pan";
        case Icon::ToneMode: return "tone";
        case Icon::Lens: return "lens";
    }
    return "?";
}

std::optional<Icon> ParseIcon(const std::string& name) {
    if (name == "pan") return Icon::PanMode;
    if (name == "tone") return Icon::ToneMode;
    if (name == "lens") return Icon::Lens;
    return std::nullopt;
}

std::string ToString(const Action& action) {
    struct Printer {
        std::string operator()(const DragStart& a) const { return "press " + Number(a.x) + " " + Number(a.y); }
        std::string operator()(const DragMove& a) const { return "move " + Number(a.x) + " " + Number(a.y); }
        std::string operator()(const DragEnd& a) const { return "release " + Number(a.x) + " " + Number(a.y); }
        std::string operator()(const Wheel& a) const {
            return "wheel " + Number(a.x) + " " + Number(a.y) + " " + Number(a.steps);
        }
        std::string operator()(const DoubleClick& a) const {
            return std::string("dblclick ") + (a.button == MouseButton::Left ? "left " : "right ") + Number(a.x) +
                   " " + Number(a.y) + (a.shift ? " shift" : "");
        }
        std::string operator()(const KeyDown& a) const {
            return std::string("keydown ") + (a.shift ? "shift+" : "") + ToString(a.key) + (a.repeat ? " repeat" : "");
        }
        std::string operator()(const KeyUp& a) const { return "keyup " + ToString(a.key); }
        std::string operator()(const IconClick& a) const { return "icon " + ToString(a.icon); }
        std::string operator()(const Resize& a) const {
            std::string text = "resize " + std::to_string(a.width) + " " + std::to_string(a.height);
            if (a.uiScale > 0) text += " " + Number(a.uiScale);
            return text;
        }
        std::string operator()(const Tick&) const { return "tick"; }
        std::string operator()(const FocusLost&) const { return "focuslost"; }
    };
    return std::visit(Printer{}, action);
}

void Effects::Merge(const Effects& other) {
    printed.insert(printed.end(), other.printed.begin(), other.printed.end());
    toggleFullscreen = toggleFullscreen != other.toggleFullscreen;
    quit = quit || other.quit;
    toneChanged = toneChanged || other.toneChanged;
}

std::array<Rect, 3> IconRects(int width, int /*height*/, double uiScale) {
    const double s = Finite(uiScale) && uiScale > 0 ? uiScale : 1.0;
    const double size = 32 * s, margin = 8 * s, gap = 4 * s;
    const double lensX = width - margin - size;
    const double toneX = lensX - gap - size;
    const double panX = toneX - gap - size;
    return {Rect{panX, margin, size, size}, Rect{toneX, margin, size, size}, Rect{lensX, margin, size, size}};
}

double MaxFov(LensChoice lens, FisheyeMapping fisheye) {
    switch (lens) {
        case LensChoice::Perspective: return 178.0;
        case LensChoice::Fisheye:
            if (fisheye == FisheyeMapping::Orthographic) return 180.0;
            if (fisheye == FisheyeMapping::Stereographic) return 300.0;
            return 360.0;
        default: return 360.0;
    }
}

double FovForLens(const ViewSpec& from, LensChoice to, int width, int height, Projection input) {
    ViewSpec target = from;
    target.lens = to;
    const double maxFov = MaxFov(to, from.fisheye);
    double hfov = from.fov;
    try {
        hfov = ResolveView(from, width, height, input).HorizontalFov() / kDegrees;
    } catch (const Error&) {
    }
    if (to != LensChoice::Auto) return std::clamp(hfov, 1e-6, maxFov);
    // Auto: the nominal Phi whose true horizontal fov is hfov (monotone in Phi): bisection.
    auto horizontal = [&](double phi) {
        target.fov = phi;
        return ResolveView(target, width, height, input).HorizontalFov() / kDegrees;
    };
    double lo = 1e-6, hi = maxFov;
    try {
        if (hfov >= horizontal(hi)) return hi;
        if (hfov <= horizontal(lo)) return lo;
        for (int i = 0; i < 100 && hi - lo > 1e-12 * hi; ++i) {
            const double mid = 0.5 * (lo + hi);
            (horizontal(mid) < hfov ? lo : hi) = mid;
        }
    } catch (const Error&) {
        return std::clamp(from.fov, 1e-6, maxFov);
    }
    return 0.5 * (lo + hi);
}

bool SolveYawPitch(const ViewSpec& spec, int width, int height, Projection input, const Vec3& direction,
                   const Vec2& pixel, double* yaw, double* pitch, bool* exact) {
    if (exact) *exact = false;
    if (!Finite(pixel.x) || !Finite(pixel.y) || !Finite(direction.x) || !Finite(direction.y) ||
        !Finite(direction.z)) {
        return false;
    }
    View view;
    try {
        view = ResolveView(spec, width, height, input);
    } catch (const Error&) {
        return false;
    }
    Vec3 camera;
    if (!view.lens.Inverse(view.PixelToLens(pixel.x, pixel.y), &camera)) return false;
    const Vec3 c = RotationZ(spec.roll * kDegrees) * Normalize(camera);
    const Vec3 d = Normalize(direction);
    if (glm::dot(d, d) == 0) return false;
    // Ry(yaw) Rx(pitch) c = d. Rx keeps x and turns (y, z): its y becomes r sin(psi + pitch) with
    // r = |(c.y, c.z)| and psi = atan2(c.y, c.z); that must be d.y. Then yaw turns (x, z) onto d's.
    const double r = std::sqrt(c.y * c.y + c.z * c.z);
    bool ok = true;
    const double currentPitch = spec.pitch * kDegrees;
    auto yawFor = [&](double b) {
        const Vec3 w = RotationX(b) * c;
        double a = spec.yaw * kDegrees;
        if (w.x * w.x + w.z * w.z > 1e-30 && d.x * d.x + d.z * d.z > 1e-30)
            a = dmath::Atan2(d.x, d.z) - dmath::Atan2(w.x, w.z);
        double degrees = a / kDegrees;
        return degrees + 360.0 * std::round((spec.yaw - degrees) / 360.0);  // nearest spec.yaw
    };
    double b = currentPitch;
    double yawDegrees = 0;
    if (r > 1e-300) {
        double s = d.y / r;
        if (s > 1) s = 1, ok = false;
        if (s < -1) s = -1, ok = false;
        const double psi = dmath::Atan2(c.y, c.z);
        const double asn = dmath::Asin(s);
        auto wrap = [](double a) {
            while (a > dmath::kPi) a -= dmath::kTwoPi;
            while (a <= -dmath::kPi) a += dmath::kTwoPi;
            return a;
        };
        // Two pitches reach d's elevation; both give exact solutions where both are upright (a
        // pixel more than 90 degrees off axis). Take the upright one nearest the current
        // orientation, so that a gliding zoom stays on one branch.
        const double b1 = wrap(asn - psi), b2 = wrap(dmath::kPi - asn - psi);
        const double y1 = yawFor(b1), y2 = yawFor(b2);
        const bool upright1 = std::fabs(b1) <= dmath::kHalfPi + 1e-12;
        const bool upright2 = std::fabs(b2) <= dmath::kHalfPi + 1e-12;
        const double cost1 = std::fabs(b1 - currentPitch) / kDegrees + std::fabs(y1 - spec.yaw);
        const double cost2 = std::fabs(b2 - currentPitch) / kDegrees + std::fabs(y2 - spec.yaw);
        const bool first = upright1 != upright2 ? upright1 : cost1 <= cost2;
        b = first ? b1 : b2;
        yawDegrees = first ? y1 : y2;
    } else {
        ok = std::fabs(d.y) < 1e-12;
        yawDegrees = yawFor(b);
    }
    *yaw = yawDegrees;
    *pitch = b / kDegrees;
    if (exact) *exact = ok;
    return true;
}

ViewerState::ViewerState(const ViewerConfig& config)
    : config_(config),
      width_(std::clamp(config.width, 1, 65536)),
      height_(std::clamp(config.height, 1, 65536)),
      panMode_(config.panMode),
      toneMode_(config.tone.mode),
      exposureEv_(config.tone.exposureEv),
      evBias_(config.tone.evBias),
      locked_(config.exposureLocked),
      hud_(config.hud),
      help_(config.help),
      icons_(config.icons) {
    config_.input.Validate();
    ResolveView(config.home, width_, height_, config_.input.projection);  // throws UsageError
    bool limited = false;
    home_ = Limit(config.home, &limited);
    current_ = target_ = home_;
}

View ViewerState::CurrentView() const { return ResolveView(current_, width_, height_, config_.input.projection); }

tonemap::ToneSettings ViewerState::Tone() const {
    tonemap::ToneSettings tone = config_.tone;
    tone.mode = toneMode_;
    tone.exposureEv = exposureEv_;
    tone.evBias = evBias_;
    if (whiteCleared_) tone.white.reset();
    return tone;
}

bool ViewerState::Animating() const {
    if (!SameSpec(current_, target_)) return true;
    if (drag_ && !drag_->onIcon && panMode_ == PanMode::Camera && (cameraYawRate_ != 0 || cameraPitchRate_ != 0))
        return true;
    return std::any_of(held_.begin(), held_.end(), [](double h) { return h >= 0; });
}

std::vector<IconInfo> ViewerState::Icons() const {
    if (!icons_) return {};
    const auto rects = IconRects(width_, height_, config_.uiScale);
    std::vector<IconInfo> icons(3);
    icons[0] = IconInfo{Icon::PanMode, rects[0], ToString(panMode_), panMode_ == PanMode::Map ? 0 : 1, 2};
    icons[1] = IconInfo{Icon::ToneMode, rects[1], tonemap::ToString(toneMode_), IndexOf(kToneCycle, toneMode_), 3};
    icons[2] = IconInfo{Icon::Lens, rects[2], softcam::ToString(current_.lens), IndexOf(kLensCycle, current_.lens), 5};
    return icons;
}

std::optional<Icon> ViewerState::IconAt(double x, double y) const {
    for (const IconInfo& icon : Icons())
        if (icon.rect.Contains(x, y)) return icon.icon;
    return std::nullopt;
}

std::vector<std::string> ViewerState::HelpLines() {
    return {
        "drag            pan (map: the image follows the mouse; camera: the offset sets a turning speed)",
        "wheel           zoom about the cursor",
        "double-click    zoom in x2 (right or shift: out)",
        "+ - (keypad)    zoom about the centre",
        "arrows          pan (a step per press, a steady turn while held)",
        "Home            the initial view",
        "T               tone mode: fixed, auto, compressive",
        "E / Shift+E     exposure +-1/3 stop (auto modes: ev-bias)",
        "K               exposure lock",
        "L               lens: auto, perspective, cylindrical, spherical, fisheye",
        "H               pan UI: map, camera",
        "I               HUD",
        "?               this help",
        "V               print the view (softcam render --view)",
        "F               full screen",
        "Esc             quit",
    };
}

ViewSpec ViewerState::Limit(const ViewSpec& spec, bool* limited) const {
    ViewSpec s = spec;
    if (!Finite(s.fov)) s.fov = current_.fov > 0 ? current_.fov : 90.0;
    if (!Finite(s.yaw)) s.yaw = current_.yaw;
    if (!Finite(s.pitch)) s.pitch = current_.pitch;
    if (!Finite(s.roll)) s.roll = 0;
    const double maxFov = MaxFov(s.lens, s.fisheye);
    double minFov = 1e-6;
    const ViewerTuning& tuning = config_.tuning;
    if (tuning.maxMagnification > 0 && config_.input.width > 0) {
        const double texel = config_.input.HorizontalExtent() / kDegrees / config_.input.width;
        minFov = std::max(minFov, width_ * texel / tuning.maxMagnification);
    }
    minFov = std::min(minFov, maxFov);
    s.fov = std::clamp(s.fov, minFov, maxFov);
    ViewSpec out = s;
    try {
        out = ApplyViewLimits(s, width_, height_, config_.input);
    } catch (const Error&) {
        out = s;  // not reached with the fov clamped above; never let an action throw
    }
    const double yawDelta = config_.input.WrapU() ? std::fabs(WrapDelta(out.yaw, spec.yaw)) : std::fabs(out.yaw - spec.yaw);
    *limited = std::fabs(out.fov - spec.fov) > 1e-12 * spec.fov || std::fabs(out.pitch - spec.pitch) > 1e-9 ||
               !(yawDelta <= 1e-9);
    return out;
}

bool ViewerState::Solve(const ViewSpec& spec, const Anchor& anchor, ViewSpec* out) const {
    double yaw = 0, pitch = 0;
    if (!SolveYawPitch(spec, width_, height_, config_.input.projection, anchor.direction, anchor.pixel, &yaw, &pitch))
        return false;
    *out = spec;
    out->yaw = yaw;
    out->pitch = pitch;
    return true;
}

void ViewerState::SetTarget(const ViewSpec& spec) { target_ = Limit(spec, &limitsEngaged_); }

bool ViewerState::Converged() const {
    const ViewerTuning& tuning = config_.tuning;
    const double fovLog2 = std::fabs(dmath::Log2(current_.fov / target_.fov));
    const double yaw = config_.input.WrapU() ? std::fabs(WrapDelta(current_.yaw, target_.yaw))
                                             : std::fabs(current_.yaw - target_.yaw);
    return fovLog2 < tuning.snapFovLog2 && yaw < tuning.snapDegrees &&
           std::fabs(current_.pitch - target_.pitch) < tuning.snapDegrees;
}

Effects ViewerState::Apply(const Action& action) {
    const ViewSpec before = current_;
    const int widthBefore = width_, heightBefore = height_;
    Effects effects;
    std::visit(
        [&](const auto& a) {
            using T = std::decay_t<decltype(a)>;
            if constexpr (std::is_same_v<T, DragStart>) {
                OnDragStart(a.x, a.y, &effects);
            } else if constexpr (std::is_same_v<T, DragMove>) {
                OnDragMove(a.x, a.y);
            } else if constexpr (std::is_same_v<T, DragEnd>) {
                OnDragEnd(a.x, a.y);
            } else if constexpr (std::is_same_v<T, Wheel>) {
                if (Finite(a.steps) && a.steps != 0) {
                    const double steps = std::clamp(a.steps, -1000.0, 1000.0);
                    ZoomAbout(a.x, a.y, dmath::Exp2(-steps * dmath::Log2(config_.tuning.wheelStepFactor)), true);
                }
            } else if constexpr (std::is_same_v<T, DoubleClick>) {
                if (!IconAt(a.x, a.y)) {
                    const bool out = a.button == MouseButton::Right || a.shift;
                    const double f = config_.tuning.doubleClickFactor;
                    ZoomAbout(a.x, a.y, out ? f : 1.0 / f, true);
                }
            } else if constexpr (std::is_same_v<T, KeyDown>) {
                effects = OnKey(a);
            } else if constexpr (std::is_same_v<T, KeyUp>) {
                const int i = static_cast<int>(a.key) - static_cast<int>(Key::Left);
                if (i >= 0 && i < 4) held_[i] = -1;
            } else if constexpr (std::is_same_v<T, IconClick>) {
                effects = OnIcon(a.icon);
            } else if constexpr (std::is_same_v<T, Resize>) {
                if (Finite(a.uiScale) && a.uiScale > 0) {
                    const double scale = std::clamp(a.uiScale, 1.0, 8.0);
                    if (scale != config_.uiScale) config_.uiScale = scale, redraw_ = true;
                }
                const int w = std::clamp(a.width, 1, 65536), h = std::clamp(a.height, 1, 65536);
                if (w != width_ || h != height_) {
                    width_ = w;
                    height_ = h;
                    anchor_.reset();
                    drag_.reset();
                    cameraYawRate_ = cameraPitchRate_ = 0;
                    bool limited = false;
                    current_ = Limit(current_, &limited);
                    SetTarget(target_);
                }
            } else if constexpr (std::is_same_v<T, Tick>) {
                OnTick(a.dt);
            } else if constexpr (std::is_same_v<T, FocusLost>) {
                drag_.reset();
                cameraYawRate_ = cameraPitchRate_ = 0;
                held_.fill(-1);
            }
        },
        action);
    if (!SameSpec(before, current_) || width_ != widthBefore || height_ != heightBefore || effects.toneChanged)
        redraw_ = true;
    return effects;
}

Effects ViewerState::OnKey(const KeyDown& key) {
    Effects effects;
    const ViewerTuning& tuning = config_.tuning;
    switch (key.key) {
        case Key::Left:
        case Key::Right:
        case Key::Up:
        case Key::Down: {
            if (key.repeat) break;
            const int i = static_cast<int>(key.key) - static_cast<int>(Key::Left);
            if (held_[i] >= 0) break;  // already held (a missed key-up)
            held_[i] = 0;
            const double step = tuning.arrowStepFraction;
            PanByFraction(key.key == Key::Left ? -step : key.key == Key::Right ? step : 0.0,
                          key.key == Key::Up ? step : key.key == Key::Down ? -step : 0.0);
            break;
        }
        case Key::Plus:
        case Key::KeypadPlus: ZoomAbout(0.5 * width_, 0.5 * height_, 1.0 / tuning.keyZoomFactor, false); break;
        case Key::Minus:
        case Key::KeypadMinus: ZoomAbout(0.5 * width_, 0.5 * height_, tuning.keyZoomFactor, false); break;
        case Key::Home: {
            anchor_.reset();
            held_.fill(-1);
            if (drag_) drag_.reset();
            cameraYawRate_ = cameraPitchRate_ = 0;
            // The lens switches at once (keeping the true horizontal fov); fov, yaw and pitch glide.
            ViewSpec c = current_;
            if (c.lens != home_.lens || c.curved != home_.curved || c.fisheye != home_.fisheye) {
                ViewSpec converted = home_;
                converted.fov = FovForLens(current_, home_.lens, width_, height_, config_.input.projection);
                c.fov = converted.fov;
                c.lens = home_.lens;
                c.curved = home_.curved;
                c.fisheye = home_.fisheye;
            }
            c.roll = home_.roll;
            bool limited = false;
            current_ = Limit(c, &limited);
            target_ = home_;
            limitsEngaged_ = false;
            break;
        }
        case Key::T:
            if (key.repeat) break;
            toneMode_ = kToneCycle[(IndexOf(kToneCycle, toneMode_) + 1) % 3];
            effects.toneChanged = true;
            break;
        case Key::E: {
            const double step = key.shift ? -tuning.evStep : tuning.evStep;
            if (toneMode_ == tonemap::ToneMode::Fixed) {
                if (config_.tone.white && !whiteCleared_ && *config_.tone.white > 0 && Finite(*config_.tone.white)) {
                    exposureEv_ = -dmath::Log2(*config_.tone.white);  // --white L is exposure -log2 L
                }
                whiteCleared_ = true;
                exposureEv_ += step;
            } else {
                evBias_ += step;
            }
            effects.toneChanged = true;
            break;
        }
        case Key::K:
            if (key.repeat) break;
            locked_ = !locked_;
            effects.toneChanged = true;
            break;
        case Key::L:
            if (key.repeat) break;
            CycleLens();
            break;
        case Key::H:
            if (key.repeat) break;
            effects = OnIcon(Icon::PanMode);
            break;
        case Key::I:
            if (key.repeat) break;
            hud_ = !hud_;
            redraw_ = true;
            break;
        case Key::Question:
            if (key.repeat) break;
            help_ = !help_;
            redraw_ = true;
            break;
        case Key::V:
            if (key.repeat) break;
            effects.printed.push_back(ViewString());
            break;
        case Key::F:
            if (key.repeat) break;
            fullscreen_ = !fullscreen_;
            effects.toggleFullscreen = true;
            redraw_ = true;
            break;
        case Key::Escape:
            quit_ = true;
            effects.quit = true;
            break;
    }
    return effects;
}

Effects ViewerState::OnIcon(Icon icon) {
    Effects effects;
    switch (icon) {
        case Icon::PanMode:
            panMode_ = panMode_ == PanMode::Map ? PanMode::Camera : PanMode::Map;
            if (drag_ && !drag_->onIcon) drag_.reset();
            cameraYawRate_ = cameraPitchRate_ = 0;
            redraw_ = true;
            break;
        case Icon::ToneMode: effects = OnKey(KeyDown{Key::T}); break;
        case Icon::Lens: CycleLens(); break;
    }
    return effects;
}

void ViewerState::CycleLens() {
    const LensChoice next = kLensCycle[(IndexOf(kLensCycle, current_.lens) + 1) % kLensCycle.size()];
    const Projection projection = config_.input.projection;
    ViewSpec c = current_, t = target_;
    c.fov = FovForLens(current_, next, width_, height_, projection);
    c.lens = next;
    t.fov = FovForLens(target_, next, width_, height_, projection);
    t.lens = next;
    anchor_.reset();  // the anchor's pixel shows another direction under the new lens
    bool limited = false;
    current_ = Limit(c, &limited);
    SetTarget(t);
    redraw_ = true;
}

void ViewerState::OnDragStart(double x, double y, Effects* effects) {
    if (!Finite(x) || !Finite(y)) return;
    Drag drag;
    drag.start = drag.last = Vec2(x, y);
    drag.startSpec = current_;
    if (IconAt(x, y)) {
        drag.onIcon = true;
        drag_ = drag;
        effects->Merge(OnIcon(*IconAt(x, y)));
        return;
    }
    held_.fill(-1);
    if (panMode_ == PanMode::Map) {
        Vec3 d;
        if (CurrentView().PixelToDirection(x, y, &d)) {
            drag.grabbed = true;
            drag.grab = d;
            anchor_ = Anchor{d, Vec2(x, y)};
            // Grabbing stops a pan animation; a zoom keeps gliding about the grabbed point.
            ViewSpec t = target_;
            if (!SameSpec(current_, target_) && Solve(target_, *anchor_, &t)) SetTarget(t);
        } else {
            anchor_.reset();
            StopPan();
        }
    } else {
        anchor_.reset();
        StopPan();
        cameraYawRate_ = cameraPitchRate_ = 0;
    }
    drag_ = drag;
}

void ViewerState::StopPan() {
    if (target_.yaw == current_.yaw && target_.pitch == current_.pitch) return;
    ViewSpec t = target_;
    t.yaw = current_.yaw;
    t.pitch = current_.pitch;
    SetTarget(t);
}

void ViewerState::OnDragMove(double x, double y) {
    if (!drag_ || drag_->onIcon || !Finite(x) || !Finite(y)) return;
    x = std::clamp(x, -1e6, 1e6);
    y = std::clamp(y, -1e6, 1e6);
    if (x == drag_->last.x && y == drag_->last.y) return;
    drag_->last = Vec2(x, y);
    if (panMode_ == PanMode::Camera) {
        const double halfWidth = 0.5 * width_;
        cameraYawRate_ = config_.tuning.cameraPanRate * (x - drag_->start.x) / halfWidth;
        cameraPitchRate_ = -config_.tuning.cameraPanRate * (y - drag_->start.y) / halfWidth;
        return;
    }
    if (drag_->grabbed) {
        anchor_ = Anchor{drag_->grab, Vec2(x, y)};
        ViewSpec t = target_, c = current_;
        if (Solve(target_, *anchor_, &t)) SetTarget(t);
        bool limited = false;
        if (Solve(current_, *anchor_, &c)) current_ = Limit(c, &limited);
    } else {
        // Nothing under the start point (outside a fisheye's disc): a small-angle pan.
        const double f = CurrentView().focal;
        ViewSpec t = target_;
        t.yaw = drag_->startSpec.yaw - (x - drag_->start.x) / f / kDegrees;
        t.pitch = drag_->startSpec.pitch + (y - drag_->start.y) / f / kDegrees;
        SetTarget(t);
        bool limited = false;
        ViewSpec c = current_;
        c.yaw = t.yaw;
        c.pitch = t.pitch;
        current_ = Limit(c, &limited);
    }
}

void ViewerState::OnDragEnd(double x, double y) {
    if (!drag_) return;
    if (!drag_->onIcon && panMode_ == PanMode::Map) OnDragMove(x, y);
    drag_.reset();
    cameraYawRate_ = cameraPitchRate_ = 0;
    if (SameSpec(current_, target_)) anchor_.reset();
}

void ViewerState::ZoomAbout(double x, double y, double factor, bool aboutCursor) {
    if (!Finite(factor) || factor <= 0) return;
    held_.fill(-1);
    std::optional<Anchor> anchor;
    const bool cameraDrag = drag_ && !drag_->onIcon && panMode_ == PanMode::Camera;
    if (aboutCursor && !cameraDrag && Finite(x) && Finite(y)) {
        Vec3 d;
        if (CurrentView().PixelToDirection(x, y, &d)) anchor = Anchor{d, Vec2(x, y)};
    }
    anchor_ = anchor;
    ViewSpec t = target_;
    t.fov = target_.fov * factor;
    // The fov first (ApplyViewLimits' fov clamp included, without its pitch and yaw clamps),
    // then yaw and pitch for the anchor at that fov, then all the limits.
    bool limitedFov = false, limitedView = false;
    const ViewSpec fovOnly = Limit(t, &limitedFov);
    limitedFov = std::fabs(fovOnly.fov - t.fov) > 1e-12 * t.fov;
    t.fov = fovOnly.fov;
    if (anchor_) Solve(t, *anchor_, &t);
    target_ = Limit(t, &limitedView);
    limitsEngaged_ = limitedFov || limitedView;
}

void ViewerState::PanByFraction(double yawFraction, double pitchFraction) {
    anchor_.reset();
    ViewSpec t = target_;
    t.yaw += yawFraction * target_.fov;
    t.pitch += pitchFraction * target_.fov;
    SetTarget(t);
}

void ViewerState::OnTick(double dt) {
    if (!Finite(dt) || dt <= 0) return;
    dt = std::min(dt, 1e6);
    const ViewerTuning& tuning = config_.tuning;
    // Held arrows turn steadily once held for arrowHoldDelay: split the tick where one starts.
    std::array<double, 6> cuts{0, dt, dt, dt, dt, dt};
    for (int i = 0; i < 4; ++i) {
        if (held_[i] >= 0 && held_[i] < tuning.arrowHoldDelay) cuts[i + 1] = std::min(dt, tuning.arrowHoldDelay - held_[i]);
    }
    std::sort(cuts.begin(), cuts.end());
    double done = 0;
    for (size_t k = 1; k < cuts.size(); ++k) {
        const double sub = cuts[k] - done;
        if (sub <= 0) continue;
        double yawSign = 0, pitchSign = 0;
        const std::array<double, 4> yawOf{-1, 1, 0, 0}, pitchOf{0, 0, 1, -1};
        for (int i = 0; i < 4; ++i) {
            if (held_[i] >= 0 && held_[i] + done >= tuning.arrowHoldDelay) {
                yawSign += yawOf[i];
                pitchSign += pitchOf[i];
            }
        }
        const double rate = tuning.arrowRate * target_.fov;
        Step(sub, yawSign * rate, pitchSign * rate);
        done = cuts[k];
    }
    for (double& h : held_)
        if (h >= 0) h += dt;
}

void ViewerState::Step(double dt, double yawVelocity, double pitchVelocity) {
    const ViewerTuning& tuning = config_.tuning;
    const double tau = tuning.timeConstant > 0 ? tuning.timeConstant : 1e-9;
    const double e = dmath::Exp(-dt / tau);
    const bool wrap = config_.input.WrapU();
    if (yawVelocity != 0 || pitchVelocity != 0) anchor_.reset();
    ViewSpec c = current_;
    // The fov approaches its target in log space.
    if (c.fov != target_.fov) c.fov = target_.fov * dmath::Exp2(dmath::Log2(c.fov / target_.fov) * e);
    bool solved = false;
    ViewSpec t = target_;
    if (anchor_) {
        solved = Solve(c, *anchor_, &c);
        // The target on the branch the view is on (wide lenses have two exact solutions).
        ViewSpec from = target_;
        from.yaw = c.yaw;
        from.pitch = c.pitch;
        if (solved && Solve(from, *anchor_, &from)) t = from;
    }
    if (!solved) {
        // The error to a target moving at velocity v obeys e' = v - e / tau:
        // e(dt) = v tau + (e(0) - v tau) exp(-dt / tau), exact for any split of the tick.
        const double yawError = wrap ? WrapDelta(target_.yaw, c.yaw) : target_.yaw - c.yaw;
        const double pitchError = target_.pitch - c.pitch;
        t.yaw = target_.yaw + yawVelocity * dt;
        t.pitch = target_.pitch + pitchVelocity * dt;
        c.yaw = t.yaw - (yawVelocity * tau + (yawError - yawVelocity * tau) * e);
        c.pitch = t.pitch - (pitchVelocity * tau + (pitchError - pitchVelocity * tau) * e);
    }
    // Camera pan: the drag's offset turns the view (target and view together, no lag).
    if (drag_ && !drag_->onIcon && panMode_ == PanMode::Camera) {
        const double yawStep = cameraYawRate_ * target_.fov * dt;
        const double pitchStep = cameraPitchRate_ * target_.fov * dt;
        t.yaw += yawStep;
        t.pitch += pitchStep;
        c.yaw += yawStep;
        c.pitch += pitchStep;
    }
    if (!SameSpec(t, target_)) SetTarget(t);
    bool limited = false;
    current_ = Limit(c, &limited);
    if (yawVelocity == 0 && pitchVelocity == 0 && Converged()) {
        current_ = target_;
        if (!drag_) anchor_.reset();
    }
}

}  // namespace softcam::viewer
