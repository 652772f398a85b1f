// The viewer's logic without SDL (issue 6; docs/viewer.md): the camera the window shows, HD View's
// controls as plain-data actions, zoom about the cursor, the two pan UIs, the animations, the
// three mode icons and the redraw flag.
//
// Everything here is deterministic: no clock is read. Time comes in with Tick actions (dt in
// seconds), so tests and `softcam view --script` drive exact frame sequences and the SDL front end
// passes its monotonic clock's differences. Every angle that feeds the view goes through the
// project's math (core/math.h, D2).
//
// Coordinates are window pixels as the renderer sees them (x right, y down, the centre of pixel
// (i, j) at (i + 0.5, j + 0.5)); on a hi-DPI display the front end converts SDL's logical mouse
// positions to drawable pixels before building an action.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "core/input_mapping.h"
#include "core/view.h"
#include "tonemap/exposure.h"

namespace softcam::viewer {

/// The two pan UIs (the first icon, key H): Map, the image follows the mouse; Camera (QuickTime VR
/// style), the drag's offset from where it started sets a turning velocity.
enum class PanMode { Map, Camera };
std::string ToString(PanMode mode);

enum class MouseButton { Left, Right };

/// The keys the viewer binds (docs/viewer.md has the table). Shift comes as a flag of the action.
enum class Key {
    Left, Right, Up, Down,       ///< pan: a step per press, a steady turn while held
    Plus, Minus,                 ///< zoom about the window centre (main keyboard)
    KeypadPlus, KeypadMinus,     ///< the same on the keypad
    Home,                        ///< back to the initial view (animated)
    T,                           ///< tone mode: fixed -> auto -> compressive -> fixed
    E,                           ///< +1/3 stop (Shift: -1/3): fixed mode's exposure, else ev-bias
    K,                           ///< exposure lock on/off (keep the current exposure)
    L,                           ///< lens: auto -> perspective -> cylindrical -> spherical -> fisheye
    H,                           ///< pan UI: map <-> camera
    I,                           ///< HUD on/off
    Question,                    ///< key-binding help on/off
    V,                           ///< print the view as a `--view` string
    F,                           ///< full screen on/off (the front end does it)
    Escape,                      ///< quit
};
std::string ToString(Key key);
/// Case-insensitive for letters; also "plus"/"+", "minus"/"-", "kp+"/"kp_plus", "kp-"/"kp_minus",
/// "?"/"question", "esc"/"escape".
std::optional<Key> ParseKey(const std::string& name);

/// The three icons at the upper right, left to right (paper, "notes on using HD View").
enum class Icon { PanMode, ToneMode, Lens };
std::string ToString(Icon icon);
/// "pan", "tone", "lens".
std::optional<Icon> ParseIcon(const std::string& name);

// The actions: plain data, built by the SDL front end from its events or by a script.
/// Left button down at (x, y): starts a drag, or clicks an icon when (x, y) is on one.
struct DragStart { double x = 0, y = 0; };
struct DragMove { double x = 0, y = 0; };
struct DragEnd { double x = 0, y = 0; };
/// Mouse wheel at the cursor (x, y); steps > 0 zoom in (SDL's wheel y > 0), fractions allowed.
struct Wheel { double x = 0, y = 0, steps = 0; };
/// Left: zoom in by 2 about (x, y); right, or left with shift: zoom out by 2. The front end sends
/// it in addition to the DragStart of the second press (SDL's clicks == 2).
struct DoubleClick { double x = 0, y = 0; MouseButton button = MouseButton::Left; bool shift = false; };
/// A key press; repeat = the OS's auto-repeat (ignored for the arrows, which turn while held, and
/// for the toggles; +, - and E act on every repeat).
struct KeyDown { Key key = Key::Escape; bool shift = false; bool repeat = false; };
struct KeyUp { Key key = Key::Escape; };
/// A click on an icon, as if its key was pressed.
struct IconClick { Icon icon = Icon::PanMode; };
/// The drawable size changed (pixels, clamped to 1..65536).
/// The window's drawable size changed; uiScale > 0: also its drawable pixels per window unit
/// (hi-DPI: a move to a screen of another scale), which sizes the icons and the text (1 to 8).
struct Resize { int width = 0, height = 0; double uiScale = 0; };
/// Time passes: dt seconds (negative, NaN and infinite dt are ignored).
struct Tick { double dt = 0; };
/// The window lost the keyboard or mouse: ends drags and key holds.
struct FocusLost {};

using Action = std::variant<DragStart, DragMove, DragEnd, Wheel, DoubleClick, KeyDown, KeyUp,
                            IconClick, Resize, Tick, FocusLost>;
/// The action in the script syntax of viewer/viewer_script.h, without the time ("wheel 640 360 -2").
std::string ToString(const Action& action);

/// What an action asks of the front end, beyond the state it changed.
struct Effects {
    std::vector<std::string> printed;  ///< lines for stdout (V prints the view string)
    bool toggleFullscreen = false;     ///< F
    bool quit = false;                 ///< Esc
    bool toneChanged = false;          ///< call ExposureController::SetSettings(Tone()) (and SetLocked)
    void Merge(const Effects& other);
};

/// The animation and input constants (docs/viewer.md). Defaults are the viewer's.
struct ViewerTuning {
    double timeConstant = 0.15;       ///< s: zoom and pan approach their target as exp(-t / tau)
    double wheelStepFactor = 1.189207115002721;  ///< 2^(1/4): fov factor per wheel step
    double doubleClickFactor = 2;     ///< fov factor per double click
    double keyZoomFactor = 1.4142135623730951;   ///< 2^(1/2): fov factor per +/- press
    double arrowStepFraction = 0.1;   ///< an arrow press pans by this fraction of the fov
    double arrowHoldDelay = 0.3;      ///< s: after this, a held arrow turns steadily ...
    double arrowRate = 0.5;           ///< ... at this many fovs per second
    /// Camera pan: deg/s = cameraPanRate x fov (deg) x offset / (W / 2); an offset of half the
    /// window's width turns by one fov per second (both axes use the width: square pixels).
    double cameraPanRate = 1.0;
    /// Zooming in stops where one input texel covers this many window pixels (0: no limit); the
    /// texel's angle is the input's horizontal extent over its width.
    double maxMagnification = 16;
    /// Convergence: the animation snaps to its target once |log2(fov / target)| < 1e-9 and
    /// yaw and pitch are within 1e-7 degrees.
    double snapFovLog2 = 1e-9;
    double snapDegrees = 1e-7;
    double evStep = 1.0 / 3.0;        ///< E / Shift+E
};

struct ViewerConfig {
    /// The input's mapping: the view limits (ApplyViewLimits, ALGORITHMS §3.5) and the auto lens.
    InputMapping input = InputMapping::Spherical(4096, 2048);
    /// The initial view (Home); limited at construction.
    ViewSpec home;
    int width = 1280, height = 720;
    PanMode panMode = PanMode::Map;
    tonemap::ToneSettings tone;
    bool exposureLocked = false;
    bool hud = false;
    bool help = false;
    /// Icons drawn and clickable (off for the Xvfb comparison with `softcam render`).
    bool icons = true;
    /// Icon size multiplier (hi-DPI: drawable pixels per logical pixel).
    double uiScale = 1;
    ViewerTuning tuning;
};

/// An axis-aligned rectangle in window pixels, [x, x + w) x [y, y + h).
struct Rect {
    double x = 0, y = 0, w = 0, h = 0;
    bool Contains(double px, double py) const { return px >= x && px < x + w && py >= y && py < y + h; }
};

/// One icon as the front end draws it.
struct IconInfo {
    Icon icon = Icon::PanMode;
    Rect rect;
    std::string label;  ///< the state it shows: "map" | "camera", the tone mode, the lens
    int state = 0;      ///< index of that state in its cycle
    int states = 1;     ///< length of the cycle
};
/// The icons' rectangles for a window: 32 x 32 pixels x uiScale, 8 from the top and right edges,
/// 4 apart, left to right pan UI, tone mode, lens.
std::array<Rect, 3> IconRects(int width, int height, double uiScale);

/// The viewer's state machine. Not thread-safe: the event thread owns it and hands the render
/// thread copies of Spec() (and Tone()).
class ViewerState {
public:
    /// Throws UsageError if the home view cannot be resolved (ResolveView's refusals).
    explicit ViewerState(const ViewerConfig& config);

    /// Applies one action. Never throws for any action's values (NaN, huge, out of the window).
    Effects Apply(const Action& action);

    /// The view to draw now (within the view limits).
    const ViewSpec& Spec() const { return current_; }
    /// Where the running animation goes (equal to Spec() when at rest).
    const ViewSpec& TargetSpec() const { return target_; }
    /// The home view (limited).
    const ViewSpec& Home() const { return home_; }
    /// Spec() resolved for the window.
    View CurrentView() const;
    /// "lens=...,fov=...,yaw=...,pitch=...,roll=..." of Spec(): what V prints; `softcam render
    /// --view` with --width Width() --height Height() renders the same view.
    std::string ViewString() const { return current_.ToString(); }

    int Width() const { return width_; }
    /// Drawable pixels per window unit: the icons' and the HUD text's scale.
    double UiScale() const { return config_.uiScale; }
    int Height() const { return height_; }
    PanMode Pan() const { return panMode_; }
    /// Mode, exposureEv (fixed), evBias (auto modes) as the keys left them; the rest from the config.
    tonemap::ToneSettings Tone() const;
    bool ExposureLocked() const { return locked_; }
    bool HudVisible() const { return hud_; }
    bool HelpVisible() const { return help_; }
    bool IconsVisible() const { return icons_; }
    bool Fullscreen() const { return fullscreen_; }
    bool QuitRequested() const { return quit_; }
    bool Dragging() const { return drag_.has_value(); }

    /// An animation runs, a camera-pan drag turns or an arrow is held: keep sending ticks.
    bool Animating() const;
    /// The last change of the target (zoom, pan, resize) was clipped by the view limits, the
    /// lens's widest fov or maxMagnification.
    bool LimitsEngaged() const { return limitsEngaged_; }

    /// Set when the view, a mode, a toggle or the window changed. The front end redraws, then
    /// clears it; it also redraws on its own for arriving tiles and for the exposure still gliding
    /// (ExposureController), or calls RequestRedraw() from the event thread.
    bool NeedsRedraw() const { return redraw_; }
    void ClearRedraw() { redraw_ = false; }
    void RequestRedraw() { redraw_ = true; }

    /// The icons (empty when hidden).
    std::vector<IconInfo> Icons() const;
    std::optional<Icon> IconAt(double x, double y) const;

    /// The key bindings, one line each, for the help overlay (?).
    static std::vector<std::string> HelpLines();

private:
    struct Anchor {
        Vec3 direction;  ///< world direction pinned ...
        Vec2 pixel;      ///< ... to this window position
    };
    struct Drag {
        Vec2 start;
        Vec2 last;
        bool onIcon = false;
        bool grabbed = false;       ///< map pan: a direction was under the cursor at the start
        Vec3 grab;                  ///< ... that direction
        ViewSpec startSpec;         ///< map pan fallback (no direction): small-angle pan from here
    };

    Effects OnKey(const KeyDown& key);
    Effects OnIcon(Icon icon);
    void OnDragStart(double x, double y, Effects* effects);
    void OnDragMove(double x, double y);
    void OnDragEnd(double x, double y);
    void ZoomAbout(double x, double y, double factor, bool aboutCursor);
    void PanByFraction(double yawFraction, double pitchFraction);
    void StopPan();  ///< the target's yaw and pitch := the view's (a zoom keeps gliding)
    void OnTick(double dt);
    void Step(double dt, double yawVelocity, double pitchVelocity);
    void CycleLens();
    void SetTarget(const ViewSpec& spec);
    /// fov within the lens's widest and maxMagnification, then ApplyViewLimits; sets *limited.
    ViewSpec Limit(const ViewSpec& spec, bool* limited) const;
    /// yaw and pitch that put `direction` at `pixel` with spec's lens, fov and roll.
    bool Solve(const ViewSpec& spec, const Anchor& anchor, ViewSpec* out) const;
    bool Converged() const;

    ViewerConfig config_;
    ViewSpec home_, current_, target_;
    int width_, height_;
    PanMode panMode_;
    tonemap::ToneMode toneMode_;
    double exposureEv_, evBias_;
    bool whiteCleared_ = false;  ///< E in fixed mode replaced the config's --white by an exposure
    bool locked_, hud_, help_, icons_, fullscreen_ = false, quit_ = false;
    bool redraw_ = true;
    bool limitsEngaged_ = false;
    std::optional<Anchor> anchor_;
    std::optional<Drag> drag_;
    double cameraYawRate_ = 0, cameraPitchRate_ = 0;  ///< deg/s per fov (camera pan)
    /// Held arrows: time held so far (s), or < 0 when not held; order Left, Right, Up, Down.
    std::array<double, 4> held_{-1, -1, -1, -1};
};

/// The widest fov (degrees) a lens choice accepts (perspective 178, fisheye per mapping:
/// orthographic 180, stereographic 300, others 360; cylindrical, spherical and auto 360).
double MaxFov(LensChoice lens, FisheyeMapping fisheye);
/// The fov for `to` that keeps `from`'s true horizontal field of view (View::HorizontalFov) on a
/// width x height window, within MaxFov (D8: for forced lenses fov is that extent; for auto it is
/// the nominal Phi, found by bisection).
double FovForLens(const ViewSpec& from, LensChoice to, int width, int height, Projection input);

/// yaw and pitch (degrees) that put the world direction `direction` at window position `pixel`
/// for a view with spec's lens, fov and roll, on a width x height window: closed form (pitch from
/// the y component, then yaw), the pitch nearer spec.pitch of the two solutions with |pitch| <=
/// 90, the yaw nearest spec.yaw. False when no ray passes through `pixel`; when no pitch can reach
/// `direction`'s elevation it takes the nearest and returns true with *exact = false.
bool SolveYawPitch(const ViewSpec& spec, int width, int height, Projection input,
                   const Vec3& direction, const Vec2& pixel, double* yaw, double* pitch,
                   bool* exact = nullptr);

}  // namespace softcam::viewer
