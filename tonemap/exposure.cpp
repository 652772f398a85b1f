#include "tonemap/exposure.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/fp_env.h"
#include "core/math.h"
#include "tonemap/tone_kernel.h"

namespace softcam::tonemap {

std::string ToString(ToneMode mode) {
    switch (mode) {
        case ToneMode::Fixed: return "fixed";
        case ToneMode::Auto: return "auto";
        case ToneMode::Compressive: return "compressive";
    }
    return "fixed";
}

std::optional<ToneMode> ParseToneMode(const std::string& name) {
    if (name == "fixed") return ToneMode::Fixed;
    if (name == "auto") return ToneMode::Auto;
    if (name == "compressive") return ToneMode::Compressive;
    return std::nullopt;
}

double ZoneLuminance(double zone) { return 0.18 * dmath::Exp2(zone - 5.0); }

double TargetZone(double median, double rangeMin, double rangeMax) {
    const double lMin = dmath::Log2(rangeMin), lMax = dmath::Log2(rangeMax);
    const double d = lMax - lMin;  // the context's range in stops
    const double t = d < 1e-6 ? 0.5 : std::clamp((dmath::Log2(median) - lMin) / d, 0.0, 1.0);
    const double ramp = std::clamp((d - 4.0) / (10.0 - 4.0), 0.0, 1.0);
    const double kappa = ramp * ramp * (3.0 - 2.0 * ramp);  // smoothstep
    return 5.0 + 2.0 * kappa * (2.0 * t - 1.0);
}

double ContrastBoost(double rangeMin, double rangeMax) {
    return 1.0 + 1.5 * dmath::Exp(-20.0 * (dmath::Log(rangeMax) - dmath::Log(rangeMin)));
}

double Reinhard(double l, double lWhite) {
    if (!(l > 0)) return 0.0;
    return std::min(l * (1.0 + l / (lWhite * lWhite)) / (1.0 + l), 1.0);
}

ToneTarget SolveTone(const ExposureStatistics& stats, const ToneSettings& settings) {
    ToneTarget t;
    t.zone = TargetZone(stats.median, stats.rangeMin, stats.rangeMax);
    t.scale0 = std::clamp(ZoneLuminance(t.zone) / stats.median, 0x1p-40, 0x1p40);
    t.lMax0 = 1.0 / t.scale0;
    t.lMax = t.lMax0;
    const double log2LMax0 = dmath::Log2(t.lMax0);
    if (settings.mode == ToneMode::Auto) {
        // Snap L_max to the top of the mode it falls in, unless that is beyond the cap (§4.6).
        for (size_t k = 0; k < stats.modes.size(); ++k) {
            const HistogramMode& m = stats.modes[k];
            if (log2LMax0 > m.lowLog2 && log2LMax0 < m.highLog2) {
                if (m.highLog2 - log2LMax0 <= settings.snapCapStops) {
                    t.lMax = dmath::Exp2(m.highLog2);
                    t.snappedMode = int(k);
                }
                break;
            }
        }
    } else if (settings.mode == ToneMode::Compressive) {
        // The boost (§5.1), and L_white: the highest boosted mode top within (L_max0, 2^octaves
        // L_max0], else the cap if a top lies beyond it, else L_max0 (§5.2, reading R1).
        t.contrast = ContrastBoost(stats.rangeMin, stats.rangeMax);
        const double limit = dmath::Exp2(settings.whiteOctaves) * t.lMax0;
        double best = 0;
        bool beyond = false;
        for (size_t k = 0; k < stats.modes.size(); ++k) {
            const double top = dmath::Exp2(stats.modes[k].highLog2);
            const double boosted = t.contrast * (top - stats.median) + stats.median;
            if (boosted > limit) {
                beyond = true;
            } else if (boosted > t.lMax0 && boosted > best) {
                best = boosted;
                t.snappedMode = int(k);
            }
        }
        t.lWhiteRaw = best > 0 ? best : beyond ? limit : t.lMax0;
    }
    t.scale = 1.0 / t.lMax;
    return t;
}

double ToneParameters::WhiteLog2() const {
    return finalScale > 0 && finalScale < HUGE_VAL ? -dmath::Log2(finalScale) : 0.0;
}

ExposureController::ExposureController(const ToneSettings& settings) : settings_(settings) {}

void ExposureController::SetSettings(const ToneSettings& settings) {
    if (settings == settings_) return;
    // A new bias alone is a turn of the dial, not a new metering: it keeps the hysteresis.
    ToneSettings withoutBias = settings;
    withoutBias.evBias = settings_.evBias;
    const bool reset = !(withoutBias == settings_);
    settings_ = settings;
    if (reset) Reset();
}

void ExposureController::Reset() {
    primed_ = false;
    logScale_ = 0;
    logWhiteRaw_ = 0;
    contrast_ = 1;
    median_ = 0;
    lastTarget_ = ToneTarget{};
}

ToneParameters ExposureController::Update(const ExposureStatistics& stats, double timeSeconds) {
    ToneParameters p;
    p.mode = settings_.mode;
    p.locked = locked_;
    if (settings_.mode == ToneMode::Fixed) {
        p.finalScale = settings_.white ? 1.0 / *settings_.white : dmath::Exp2(settings_.exposureEv);
        lastTime_ = timeSeconds;
        return p;
    }
    const double dt = primed_ ? timeSeconds - lastTime_ : 0.0;
    lastTime_ = timeSeconds;
    if (!stats.empty && !(locked_ && primed_)) {
        const ToneTarget target = SolveTone(stats, settings_);
        const double logScale = dmath::Log(target.scale), logWhite = dmath::Log(target.lWhiteRaw);
        if (!primed_) {
            logScale_ = logScale;
            logWhiteRaw_ = logWhite;
            primed_ = true;
        } else {
            // The exact solution of dl/dt = (target - l) / tau over dt (ALGORITHMS §4.7): in [0, 1),
            // so it never overshoots, and frame-rate independent.
            const double beta = dt > 0 ? 1.0 - dmath::Exp(-dt / settings_.timeConstant) : 0.0;
            logScale_ += beta * (logScale - logScale_);
            logWhiteRaw_ += beta * (logWhite - logWhiteRaw_);
        }
        contrast_ = target.contrast;
        median_ = stats.median;
        lastTarget_ = target;
        p.metered = true;
    }
    p.target = lastTarget_;
    p.finalScale = dmath::Exp(logScale_) * dmath::Exp2(settings_.evBias);
    if (settings_.mode == ToneMode::Compressive && primed_) {
        p.contrast = contrast_;
        p.median = median_;
        p.lWhite = std::clamp(p.finalScale * dmath::Exp(logWhiteRaw_), 1.0, dmath::Exp2(settings_.whiteOctaves));
    }
    return p;
}

void ApplyTone(ImageRGBA& frame, const ToneParameters& params, const LumaWeights& luma) {
    ToneKernel k;
    k.compressive = params.mode == ToneMode::Compressive;
    k.scale = float(params.finalScale);
    k.luma = luma;
    k.contrast = float(params.contrast);
    k.median = float(params.median);
    k.white = float(params.lWhite);
    k.invWhite2 = float(1.0 / (params.lWhite * params.lWhite));
    const size_t width = size_t(frame.Width());
    tbb::parallel_for(0, frame.Height(), [&](int y) {
        ScopedFpEnvironment fp;
        ToneRow(k, frame.Row(y), width);
    });
}

}  // namespace softcam::tonemap
