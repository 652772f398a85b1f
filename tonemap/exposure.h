// HD View's three tone modes (paper §3.3; ALGORITHMS §4.5–§4.8 and §5; DECISIONS D6).
//
//  - fixed: the author's white value mapped to 1 (--white L), or an exposure in stops;
//  - auto (linear exposure): the view's median placed in a target zone that depends on where the
//    view sits in its context, L_max snapped to the top of the mode it falls in (capped), and
//    hysteresis with tau = 0.75 s;
//  - compressive: a contrast boost for flat views, the same exposure without the snap, L_white
//    snapped upward up to five octaves, and Reinhard's operator (eq. 4, with the square) on
//    luminance with colour ratios.
// The library reads no clock: the caller passes each frame's time, so tests drive exact frame
// sequences and the viewer passes its monotonic clock.
#pragma once

#include <array>
#include <optional>
#include <string>

#include "core/image.h"
#include "tonemap/statistics.h"

namespace softcam::tonemap {

enum class ToneMode { Fixed, Auto, Compressive };
std::string ToString(ToneMode mode);
/// "fixed", "auto", "compressive"; nullopt otherwise.
std::optional<ToneMode> ParseToneMode(const std::string& name);

struct ToneSettings {
    ToneMode mode = ToneMode::Fixed;
    /// Fixed mode: radiance x 2^exposureEv, unless `white` is set; then `white` maps to 1.
    double exposureEv = 0;
    std::optional<double> white;
    /// Automatic modes: exposure compensation in stops, applied after metering and hysteresis, as
    /// a camera's dial (it brightens at once; it does not move the metering).
    double evBias = 0;
    /// Linear mode: L_max snaps to the top of its mode only when that is at most this many stops
    /// up (ALGORITHMS §4.6 [R]).
    double snapCapStops = 2;
    /// Compressive mode: L_white snaps up to this many octaves above L_max0 (paper: five).
    double whiteOctaves = 5;
    /// Hysteresis time constant tau, seconds (paper: 0.75).
    double timeConstant = 0.75;
    bool operator==(const ToneSettings&) const = default;
};

/// What one frame's statistics ask for, before hysteresis (ALGORITHMS §4.5, §4.6, §5.1, §5.2).
struct ToneTarget {
    double zone = 5;          ///< z*, the target zone of the median
    double scale0 = 1;        ///< Yz(z*) / median
    double lMax0 = 1;         ///< 1 / scale0
    double lMax = 1;          ///< after the mode snap (linear mode); lMax0 otherwise
    int snappedMode = -1;     ///< the mode L_max was snapped to, or -1
    double scale = 1;         ///< 1 / lMax
    double contrast = 1;      ///< c: 1 except in compressive mode
    double lWhiteRaw = 1;     ///< compressive: the boosted mode top L_white snaps to (scene units)
};

/// The target of one frame. `stats` must not be empty.
ToneTarget SolveTone(const ExposureStatistics& stats, const ToneSettings& settings);

/// The parameters the tone stage applies to a frame.
struct ToneParameters {
    ToneMode mode = ToneMode::Fixed;
    double finalScale = 1;    ///< after hysteresis, ev-bias included: radiance -> display-linear
    double contrast = 1;      ///< c (compressive)
    double median = 0;        ///< the pivot of the boost (compressive), scene units
    double lWhite = 1;        ///< compressive: display-scaled L_white in [1, 2^whiteOctaves]
    bool locked = false;
    /// The frame's statistics were used (false: fixed mode, an empty frame, or locked).
    bool metered = false;
    ToneTarget target;        ///< the frame's own target (meaningful when metered)
    /// log2 of the scene luminance that maps to display white (1 / finalScale): the L_max the HUD
    /// marks; 0 when finalScale is not a positive finite number.
    double WhiteLog2() const;
};

/// The automatic exposure with its memory (hysteresis, lock). Not thread-safe; one per view.
class ExposureController {
public:
    explicit ExposureController(const ToneSettings& settings = {});
    /// A different mode (or other settings) resets the hysteresis: the next frame jumps.
    void SetSettings(const ToneSettings& settings);
    const ToneSettings& Settings() const { return settings_; }
    /// A new image: the next frame jumps to its exposure.
    void Reset();
    /// The exposure lock: while locked, frames keep the exposure they had.
    void SetLocked(bool locked) { locked_ = locked; }
    bool Locked() const { return locked_; }

    /// The frame at `timeSeconds` (any monotonic origin). Hysteresis beta = 1 - exp(-dt / tau)
    /// in log space, separately for the scale and for L_white; dt <= 0 gives beta = 0. The first
    /// frame after construction, Reset or SetSettings takes its target at once; on the very first
    /// frame an empty view gives scale 1.
    ToneParameters Update(const ExposureStatistics& stats, double timeSeconds);

private:
    ToneSettings settings_;
    bool locked_ = false;
    bool primed_ = false;  ///< a frame has set the state since the last reset
    double lastTime_ = 0;
    double logScale_ = 0;       ///< natural log of the smoothed scale (before the bias)
    double logWhiteRaw_ = 0;    ///< natural log of the smoothed L_white_raw
    double contrast_ = 1, median_ = 0;
    ToneTarget lastTarget_;
};

/// The tone stage, in place on a premultiplied scene-referred frame: afterwards 1.0 is display
/// white (still linear, still in the scene's primaries; the display transform follows, D16).
/// Fixed and auto: colour x finalScale. Compressive: on the straight colour's luminance Y,
/// Y' = max(c (Y - median) + median, 0), L = finalScale Y', L_d = min(L (1 + L / L_white^2) / (1 + L), 1),
/// colour x L_d / Y (0 where Y <= 0). Alpha is kept. Float arithmetic in a fixed order,
/// multithreaded; the same bits for any thread count.
void ApplyTone(ImageRGBA& frame, const ToneParameters& params, const LumaWeights& luma);

/// Reinhard et al. 2002 eq. 4 in double, clipped to 1: the reference the tests hold ApplyTone to.
double Reinhard(double l, double lWhite);
/// The contrast boost c = 1 + 1.5 exp(-20 ln(rangeMax / rangeMin)) (ALGORITHMS §5.1).
double ContrastBoost(double rangeMin, double rangeMax);
/// The target zone z* for a median in a context range (ALGORITHMS §4.5).
double TargetZone(double median, double rangeMin, double rangeMax);
/// The luminance of zone z, 0.18 * 2^(z - 5).
double ZoneLuminance(double zone);

}  // namespace softcam::tonemap
