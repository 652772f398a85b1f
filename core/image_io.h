// Reading and writing images through OpenImageIO and OpenEXR, hardened against hostile files.
//
// Reading (DECISIONS D6, D7, D21, D22):
//  - Anything OpenImageIO reads: EXR (scanline, tiled, mip-mapped), Radiance HDR, TIFF, PNG,
//    JPEG, ... into linear float RGBA. 8-bit (and 16-bit integer) sRGB-encoded data is decoded
//    to linear. Grey images are expanded to RGB; a missing alpha becomes 1.
//  - Integer RGB data with an embedded RGB matrix/TRC ICC profile (D21) is decoded through the
//    profile's own tone curves, each channel through its own (rTRC, gTRC, bTRC), with exact
//    per-channel tables built once per profile (core/icc_profile.h IccToneCurve::Eval); curves
//    within 1/1000 of the sRGB curve use the exact sRGB table. The profile takes precedence over
//    oiio:ColorSpace (PNG: iCCP over gAMA). LUT-based, grey and unreadable profiles, and grey
//    data, keep the sRGB curve (or what oiio:ColorSpace says).
//  - Sanitised at load (D6): NaN -> 0, values above 65504 (and +Inf) -> 65504, below -65504
//    (and -Inf) -> -65504. Negative values are kept.
//  - Alpha is coverage (D7): colour is premultiplied on load (EXR data already is).
//  - Hostile files (D22): the header is validated before any pixel is decoded: deep images,
//    implausible channel lists, absurd dimensions, claimed decoded sizes far beyond what the file
//    size and compression could hold, and broken chunk tables are refused with a FormatError
//    naming the file and the cause. Whole images are decoded only under a memory cap.
//
// Writing: PNG (8, 10 or 16 bit, display-referred, tagged with its colour space), float TIFF
// (display-referred) and OpenEXR (half or float, scene-referred, `chromaticities` set). Files are
// written atomically (a temporary name in the same folder, then rename) and a write never replaces
// one of the program's inputs.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/image.h"

namespace softcam {

/// What a file says about itself, read from its header without decoding pixels.
struct ImageInfo {
    std::string path;
    std::string format;       ///< OpenImageIO format name: "openexr", "png", "hdr", "jpeg", ...
    int width = 0;            ///< level 0, data window
    int height = 0;
    int channels = 0;         ///< channels in the file
    bool hasAlpha = false;
    std::string pixelType;    ///< "half", "float", "uint8", "uint16", ...
    bool tiled = false;
    int tileWidth = 0;
    int tileHeight = 0;
    int mipLevels = 1;        ///< number of levels stored in the file
    std::optional<color::Chromaticities> chromaticities;  ///< EXR `chromaticities`
    std::vector<uint8_t> iccProfile;                       ///< embedded ICC profile (D21)
    std::string colorSpace;   ///< OpenImageIO's `oiio:ColorSpace` ("sRGB", "Linear", ...)
    /// Integer data that is decoded from sRGB to linear on read (false for data decoded through
    /// an embedded ICC profile's own, non-sRGB tone curves).
    bool srgbEncoded = false;
    std::string envmap;       ///< "latlong", "cube" or "" (OpenEXR `envmap`, D12)
    std::map<std::string, std::string> attributes;  ///< other string/number metadata, "softcam:*" included
};

struct ReadOptions {
    /// Refuse to decode a whole image whose float RGBA copy would exceed this (D22).
    uint64_t maxDecodedBytes = uint64_t{4} << 30;
    /// Mip level to read from a mip-mapped file (0 = finest). A level the file does not have
    /// throws UsageError. (Ripmapped EXR files offer their diagonal levels.)
    int mipLevel = 0;
};

struct LoadedImage {
    ImageInfo info;
    ImageRGBA pixels;        ///< linear, premultiplied, sanitised
    uint64_t sanitizedCount = 0;  ///< how many channel values D6 replaced (NaN, Inf, > 65504)
};

/// Reads and validates the header. Throws IoError (missing/unreadable) or FormatError.
ImageInfo ProbeImage(const std::string& path);

/// Reads the whole image (one mip level) as linear premultiplied float RGBA.
/// Throws IoError or FormatError; never crashes, hangs or allocates without bound on bad files.
LoadedImage ReadImage(const std::string& path, const ReadOptions& options = {});

/// Reads an image of any size top to bottom, one row at a time (D17, D22): every row is decoded
/// exactly as ReadImage decodes it (linear, premultiplied, sanitised, level 0), while memory
/// stays O(width x the file's block height: its tile height, or a few scanline chunks).
class RowReader {
public:
    virtual ~RowReader() = default;
    /// The header, as ProbeImage reports it.
    virtual const ImageInfo& Info() const = 0;
    /// The next row (Info().width float RGBA texels), valid until the next call. Throws
    /// IoError or FormatError (naming the file) when the pixels do not decode.
    virtual const float* NextRow() = 0;
    /// How many channel values D6 replaced in the rows read so far.
    virtual uint64_t SanitizedCount() const = 0;
    /// Bytes of decode buffers held (the decoded block and the decoder's own chunk buffers).
    virtual uint64_t BufferBytes() const = 0;
};
/// Opens an image for reading by rows. Throws IoError or FormatError (as ProbeImage).
std::unique_ptr<RowReader> OpenRowReader(const std::string& path);

/// Display-referred PNG output. `pixels` holds width*height*channels values, row-major, top row
/// first, straight (not premultiplied) alpha, already encoded for the display. bits is 8, 10 or
/// 16 (16-bit values in native endianness). channels is 3 or 4.
/// 10 bits (docs/colour.md): written as a 16-bit PNG, each code v as (v << 6) | (v >> 4) (bit
/// replication: 0 -> 0, 1023 -> 65535, and v = stored >> 6 recovers the code) with an sBIT
/// chunk of 10 that tells readers the significant bits.
struct PngImage {
    int width = 0;
    int height = 0;
    int channels = 4;
    int bits = 8;
    std::vector<uint16_t> pixels;  ///< one value per channel, 0..2^bits - 1
    /// Tagged in the file (D21): "srgb" (sRGB chunk), "p3", "rec2020" (iCCP), "" (untagged).
    std::string colorSpace = "srgb";
    /// When not empty: an ICC profile (a monitor's, --display-icc) embedded as the iCCP chunk in
    /// place of colorSpace's tag.
    std::vector<uint8_t> iccProfile;
};
void WritePng(const std::string& path, const PngImage& image);

/// Display-referred float output: a 32-bit float TIFF (RGBA, straight alpha, values as encoded
/// for the display), tagged with colorSpace's ICC profile or `iccProfile` as WritePng does.
/// image holds display-encoded values (tonemap::ColorPipeline::EncodeFloat).
void WriteDisplayFloatTiff(const std::string& path, const ImageRGBA& image, const std::string& colorSpace,
                           const std::vector<uint8_t>& iccProfile = {});

struct ExrWriteOptions {
    bool halfFloat = true;
    bool writeAlpha = true;
    color::Chromaticities chromaticities = color::Rec709();
    std::map<std::string, std::string> attributes;  ///< extra string attributes ("softcam:*")
};
/// Scene-referred EXR output (premultiplied, as OpenEXR expects).
void WriteExr(const std::string& path, const ImageRGBA& image, const ExrWriteOptions& options = {});

/// Throws UsageError when `output` names the same file as any of `inputs` (also through links),
/// so that nothing ever overwrites an input.
void RefuseToOverwriteInputs(const std::string& output, const std::vector<std::string>& inputs);

}  // namespace softcam
