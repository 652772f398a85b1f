// The colour-managed display end (ALGORITHMS §7, DECISIONS D15, D16, D21; docs/colour.md):
// toned linear RGBA in the input's primaries -> the display's encoded RGB, then dither and
// quantisation. Three ways to the display:
//  - the built-in OpenColorIO config (data/ocio/config.ocio, embedded in the binary) when $OCIO
//    is unset or empty: evaluated by softcam's own SIMD kernel (display_kernel.h), which agrees
//    with OCIO's CPU processor within 0.5/65535 (D16);
//  - a user's config ($OCIO): its scene_linear role (or DisplaySpec::inputColorSpace) to one of
//    its displays and views, through OCIO's CPU processor;
//  - a monitor ICC profile (--display-icc): lcms2, relative colorimetric, from linear ProPhoto.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/image.h"
#include "core/image_io.h"
#include "tonemap/display.h"

namespace softcam::tonemap {

struct DisplaySpec {
    /// The built-in config: "srgb", "p3" (alias "display-p3"), "rec2020", or the config's own
    /// display names ("sRGB", "Display P3", "Rec.2020"), case-insensitive. With a user's $OCIO
    /// config: one of its displays, optionally "DISPLAY/VIEW" (default: its default view); the
    /// default "srgb", when the config has no such display, means the config's default display.
    std::string display = "srgb";
    /// A monitor ICC profile (RGB); empty: none. Replaces `display` when set.
    std::string iccPath;
    /// 8 (dithered), 10 or 16 (not dithered). Encode's PngImage holds codes 0..2^bits-1.
    int bits = 8;
    bool dither = true;
    /// With a user's $OCIO config: the config colour space the texels are in (empty: its
    /// scene_linear role). Ignored with the built-in config, where Create's inputPrimaries say it.
    std::string inputColorSpace;
};

/// The built-in config's text (data/ocio/config.ocio, embedded at build time).
const std::string& BuiltinOcioConfig();

/// Primaries for an --input-colorspace name: core/color.h's names (srgb, rec709, prophoto, p3,
/// rec2020, acescg, ...) and the built-in config's linear colour spaces (lin_prophoto, lin_srgb,
/// acescg, lin_p3, lin_rec2020). nullopt for any other name.
std::optional<color::Chromaticities> PrimariesForColorSpaceName(const std::string& name);

/// The value of $OCIO when it names a config (set and not empty), else "".
std::string UserOcioConfigPath();

class ColorPipeline {
public:
    /// inputPrimaries: the primaries the texels are stored in. softcam keeps texels in the
    /// input's primaries; the working space (linear ProPhoto) is applied mathematically: the
    /// luminance weights and the display matrix are composed with M(input -> ProPhoto), which is
    /// equivalent and saves a per-texel conversion (docs/colour.md).
    /// Throws UsageError for a bad display name or bit depth (the message names the flag),
    /// IoError (missing/unreadable) or FormatError (corrupt, not RGB) for a bad ICC profile or
    /// $OCIO config (the message names the file).
    static ColorPipeline Create(const color::Chromaticities& inputPrimaries, const DisplaySpec& spec);

    /// The Y row of the working space's RGB -> XYZ composed with M(input -> working), as float:
    /// Y = w[0] R + w[1] G + w[2] B, multiplied then added left to right. With a user's config,
    /// its getDefaultLumaCoefs composed with the input colour space's matrix to scene_linear.
    std::array<float, 3> LuminanceWeights() const;

    /// toned: premultiplied linear RGBA in the input primaries, display-referred scale (1.0 =
    /// display white). Returns straight-alpha codes: 8-bit dithered (D15), 10- or 16-bit plain.
    /// Tagged with the display's colour space (or the monitor profile). Multithreaded;
    /// the same bits for any thread count and every Highway target. Thread-safe.
    PngImage Encode(const ImageRGBA& toned) const;
    /// Encode's codes for a window: 8 bits a channel (a deeper display's codes shifted down to
    /// their top 8 bits) and alpha 255 (an opaque window: background pixels, alpha 0, have colour
    /// codes 0), into `pixels` (width * height * 4 bytes, in `order`). Encode's colour codes
    /// without its 16-bit image.
    void EncodeRgba8(const ImageRGBA& toned, uint8_t* pixels, WindowByteOrder order = WindowByteOrder::Rgba) const;
    /// Display-encoded float values in [0, 1], straight alpha, no dither.
    ImageRGBA EncodeFloat(const ImageRGBA& toned) const;

    /// E.g. "display sRGB (built-in OCIO config)".
    std::string Describe() const;
    /// The PngImage colour-space tag: "srgb", "p3", "rec2020", or "" (a user config's display:
    /// not tagged, or tagged with the ICC profile).
    const std::string& ColorSpaceTag() const { return tag_; }
    /// The monitor profile's bytes (--display-icc), embedded in PNG output; else empty.
    const std::vector<uint8_t>& IccProfile() const { return icc_; }
    int Bits() const { return bits_; }

    /// How the pixels are computed: the SIMD kernel (built-in config), OCIO's CPU processor (a
    /// user config) or lcms2 (an ICC profile).
    enum class Path { Kernel, Ocio, Icc };
    Path GetPath() const { return path_; }

    /// What the kernel stands for, for tests (D16): applies, in place, OCIO's CPU processor
    /// (OPTIMIZATION_LOSSLESS) from the built-in config's lin_prophoto to this display's colour
    /// space to straight linear-ProPhoto RGBA. Path::Kernel only.
    void ApplyReferenceOcio(float* rgba, size_t pixels) const;
    /// M(input -> display linear) as the kernel uses it (float, row-major).
    std::array<float, 9> DisplayMatrix() const { return matrix_; }

    struct Impl;  // OCIO and lcms2 state (shared, immutable after Create)

private:
    /// Row y's codes (Encode's), width * 4 of them.
    void EncodeRow(const ImageRGBA& toned, int y, uint16_t* out) const;

    Path path_ = Path::Kernel;
    std::string description_;
    std::string tag_;
    int bits_ = 8;
    bool dither_ = true;
    int curve_ = 0;  // EncodingCurve
    std::array<float, 9> matrix_{};
    std::array<float, 3> luminance_{};
    std::vector<uint8_t> icc_;
    std::shared_ptr<const Impl> impl_;
};

}  // namespace softcam::tonemap
