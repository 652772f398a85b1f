// The GL path (issue 7; RASTER_RULES §4, R25-R27; docs/gpu-validation.md): OpenGL ES 3 drawing
// exactly what the CPU rasterizer draws, so that a GPU's frame (or Mesa llvmpipe's, where there
// is no GPU) can be compared with softcam's bit-exact reference.
//
// What is the same on both sides:
//  - the triangles: raster::BuildSnappedMesh's, already culled, clipped (near plane, guard band),
//    split at the output seam and snapped to 16.8 fixed point by the CPU. They reach GL as NDC
//    positions with w = 1 under a viewport whose size is a power of two, so that GL's viewport
//    transform and its own 8-bit sub-pixel snapping land on the CPU's points exactly (see
//    gl_renderer.cpp). Coverage then follows from the snapped points and the top-left rule;
//  - the interpolation: every attribute is linear in screen space (w = 1), as ES 3 has no
//    `noperspective`; the perspective lens sends (1/w, u/w, v/w) and divides in the fragment
//    shader, which is what the CPU's kernel computes (raster/interpolation.h);
//  - the texture: the CPU's own floor-chain levels (D5), uploaded level by level as RGBA16F
//    (never glGenerateMipmap), sampled LINEAR_MIPMAP_LINEAR with REPEAT or CLAMP_TO_EDGE per axis
//    as the input mapping wraps. The CPU side of a comparison samples the same half-rounded
//    levels (MipChain::RoundedToHalf);
//  - rows: GL's default lower-left origin with the CPU's y-down NDC, so readback row r is the
//    CPU's row r (RASTER_RULES §4.4).
// What differs is the GPU's arithmetic inside: its LOD and filter weights (llvmpipe filters
// half-float textures with float weights, the CPU with 8-bit ones), which R26's tolerance covers.
//
// Limits: one texture, so single-image inputs whose level 0 is at most 16384 texels a side (and
// within GL_MAX_TEXTURE_SIZE); larger images and tile pyramids are refused with a message.
// Headless through EGL's surfaceless platform; without EGL at build time (SOFTCAM_HAVE_GL off)
// every entry point throws GlUnavailable.
#pragma once

#include <array>
#include <memory>
#include <string>

#include "core/error.h"
#include "core/image.h"
#include "core/mip.h"
#include "raster/mesh_renderer.h"

namespace softcam::gl {

/// The GL path cannot run here: not built, no EGL display, no GLES 3 context, a missing feature.
/// The message says which and what to install.
class GlUnavailable : public Error {
public:
    using Error::Error;
};

/// The largest level-0 side the GL path takes (D5: single-texture pyramids up to 16384).
inline constexpr int kMaxGlTextureSide = 16384;

/// Whether this build has the GL path (EGL and GLES 3 headers and libraries were found).
bool GlBuilt();

/// What the device reports, logged with every comparison (R25, R27).
struct GlDeviceInfo {
    std::string vendor, renderer, version, shadingLanguage;
    int subpixelBits = 0;     ///< GL_SUBPIXEL_BITS (D3D11 and llvmpipe: 8)
    int maxTextureSize = 0;   ///< GL_MAX_TEXTURE_SIZE
    int maxViewport[2] = {0, 0};
    bool floatTarget = false; ///< RGBA32F is colour-renderable (EXT_color_buffer_float)
    /// The llvmpipe settings that change its output (RASTER_RULES §4.3), as the environment has
    /// them ("" when unset).
    std::string lpNumThreads, gallivmPerf;
};

/// The colour buffer a frame is drawn into.
enum class GlTarget {
    /// 8-bit unorm: rgb * exposureScale and alpha, clamped, as GL stores them; read back as code / 255.
    Rgba8,
    /// 32-bit float: the sampled premultiplied radiance itself (exposureScale applies too).
    Rgba32F,
};

/// Who computes the level of detail.
enum class GlLod {
    /// The fragment shader: RASTER_RULES R11's formula (lambda = round(128 log2 rho^2) / 256, rho^2
    /// the larger squared length of the texel-space derivatives dFdx, dFdy), then textureLod. The
    /// device still rasterizes, interpolates, derives, selects levels, addresses and filters.
    Shader,
    /// The device's own implicit LOD (texture()). Implementations may approximate it (VK
    /// [textures-scale-factor], mipmapPrecisionBits): Mesa llvmpipe takes log2 of rho^2 piecewise
    /// linearly, up to 0.043 off in lambda, which breaks R26 on minified high-contrast views
    /// (docs/gpu-validation.md has the figures).
    Device,
};

struct GlDrawOptions {
    GlLod lod = GlLod::Shader;
    GlTarget target = GlTarget::Rgba32F;
    /// Linear factor the fragment shader applies to rgb: a fixed exposure, 2^EV.
    float exposureScale = 1.0f;
    /// Cleared colour where no triangle covers (alpha 0 there, as the CPU's frame).
    std::array<float, 3> background = {0, 0, 0};
    /// LINEAR_MIPMAP_LINEAR (trilinear), else LINEAR_MIPMAP_NEAREST (bilinear on the nearest level).
    bool trilinear = true;
};

/// One headless GLES 3 context with a texture uploaded. Not thread-safe; one per thread.
class GlRenderer {
public:
    /// Creates the EGL surfaceless display and context. Throws GlUnavailable with the cause.
    GlRenderer();
    ~GlRenderer();
    GlRenderer(const GlRenderer&) = delete;
    GlRenderer& operator=(const GlRenderer&) = delete;

    const GlDeviceInfo& Info() const;

    /// Uploads every level of `chain` as RGBA16F (rounded to nearest even; so pass
    /// chain.RoundedToHalf() to the CPU side). `wrapU`: REPEAT on s, else CLAMP_TO_EDGE; t always
    /// clamps. Throws UsageError when level 0 exceeds kMaxGlTextureSide or the device's maximum,
    /// naming both sizes.
    void UploadTexture(const MipChain& chain, bool wrapU);

    /// Draws the mesh into a width x height target and reads it back, row 0 = the CPU's row 0.
    /// The mesh's texture coordinates are level-0 texels of the uploaded chain. Throws
    /// UsageError for a frame larger than the device's viewport, GlUnavailable when the target
    /// cannot be created, and Error on a GL error.
    ImageRGBA Draw(const raster::SnappedMesh& mesh, int width, int height, const GlDrawOptions& options);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// A GL unorm8 conversion of `value`: clamped to [0, 1] (NaN to 0) and rounded to the nearest
/// of 256 codes, 0..255.
int Rgba8Code(float value);

/// What the CPU side of a comparison computes from its float frame to match GlTarget::Rgba8:
/// every channel clamp(value * scale, 0, 1) (alpha unscaled) rounded to the nearest of 256 codes,
/// then stored as code / 255.
ImageRGBA QuantizeLikeRgba8Target(const ImageRGBA& frame, float exposureScale);

}  // namespace softcam::gl
