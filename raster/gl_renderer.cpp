#include "raster/gl_renderer.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <half.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#ifdef SOFTCAM_HAVE_GL
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>

#include <cstring>
#include <vector>
#endif

namespace softcam::gl {

int Rgba8Code(float value) {
    const float clamped = value > 0.0f ? std::min(value, 1.0f) : 0.0f;  // NaN -> 0
    return int(std::nearbyint(double(clamped) * 255.0));
}

ImageRGBA QuantizeLikeRgba8Target(const ImageRGBA& frame, float exposureScale) {
    ImageRGBA out(frame.Width(), frame.Height());
    tbb::parallel_for(tbb::blocked_range<int>(0, frame.Height(), 16), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y) {
            const float* in = frame.Row(y);
            float* o = out.Row(y);
            for (int x = 0; x < frame.Width(); ++x) {
                for (int c = 0; c < 4; ++c) {
                    const float scaled = c < 3 ? in[4 * x + c] * exposureScale : in[4 * x + c];
                    o[4 * x + c] = float(Rgba8Code(scaled)) / 255.0f;
                }
            }
        }
    });
    return out;
}

#ifndef SOFTCAM_HAVE_GL

namespace {
[[noreturn]] void NotBuilt() {
    throw GlUnavailable(
        "this softcam was built without the GL path (configured with SOFTCAM_WITH_GL=OFF, or EGL and OpenGL ES 3 were not found at build time; "
        "apt: libegl-dev libgles-dev, at run time libegl-mesa0 libgl1-mesa-dri), so GPU output cannot be validated here");
}
}  // namespace

bool GlBuilt() { return false; }
struct GlRenderer::Impl {};
GlRenderer::GlRenderer() { NotBuilt(); }
GlRenderer::~GlRenderer() = default;
const GlDeviceInfo& GlRenderer::Info() const { NotBuilt(); }
void GlRenderer::UploadTexture(const MipChain&, bool) { NotBuilt(); }
ImageRGBA GlRenderer::Draw(const raster::SnappedMesh&, int, int, const GlDrawOptions&) { NotBuilt(); }

#else

namespace {

std::string Hex(unsigned v) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%x", v);
    return b;
}

std::string GetString(GLenum name) {
    const GLubyte* s = glGetString(name);
    return s ? reinterpret_cast<const char*>(s) : "";
}

std::string Env(const char* name) {
    const char* v = std::getenv(name);
    return v ? v : "";
}

void CheckGl(const char* what) {
    if (const GLenum err = glGetError(); err != GL_NO_ERROR) {
        throw Error(std::string("GL path: GL error ") + Hex(err) + " " + what);
    }
}

GLuint CompileShader(GLenum type, const char* source) {
    const GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &source, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[2048] = {};
        glGetShaderInfoLog(s, sizeof log, nullptr, log);
        glDeleteShader(s);
        throw GlUnavailable(std::string("GL path: the shader does not compile on this device: ") + log);
    }
    return s;
}

// Positions arrive as NDC with w = 1; `att` is (r, s r, t r) with r = 1/w for the perspective lens
// and 1 otherwise, s and t normalised texture coordinates. Every varying is then linear in screen
// space (w = 1 everywhere), and the division below is the CPU's (raster/interpolation.h).
constexpr const char* kVertexShader = R"(#version 300 es
layout(location = 0) in vec2 ndc;
layout(location = 1) in vec3 att;
out vec3 a;
void main() { a = att; gl_Position = vec4(ndc, 0.0, 1.0); }
)";
constexpr const char* kFragmentShader = R"(#version 300 es
precision highp float;
uniform highp sampler2D tex;
uniform float exposureScale;
uniform int shaderLod;
in vec3 a;
layout(location = 0) out vec4 o;
void main() {
    vec2 tc = a.yz / a.x;
    // Derivatives outside the branch (uniform control flow), in level-0 texels per pixel.
    vec2 size = vec2(textureSize(tex, 0));
    vec2 dx = dFdx(tc) * size, dy = dFdy(tc) * size;
    vec4 c;
    if (shaderLod != 0) {
        // RASTER_RULES R11 as the CPU computes it: lambda = round(128 log2(rho^2)) / 256.
        float rho2 = max(dx.x * dx.x + dx.y * dx.y, dy.x * dy.x + dy.y * dy.y);
        float lambda = rho2 > 0.0 ? floor(128.0 * log2(rho2) + 0.5) / 256.0 : -64.0;
        c = textureLod(tex, tc, lambda);
    } else {
        c = texture(tex, tc);
    }
    o = vec4(c.rgb * exposureScale, c.a);
}
)";

int PowerOfTwoAtLeast(int n) {
    int p = 1;
    while (p < n) p *= 2;
    return p;
}

}  // namespace

bool GlBuilt() { return true; }

struct GlRenderer::Impl {
    EGLDisplay display = EGL_NO_DISPLAY;
    EGLContext context = EGL_NO_CONTEXT;
    GlDeviceInfo info;
    GLuint program = 0, texture = 0, vao = 0, vbo = 0;
    GLint exposureLocation = -1, shaderLodLocation = -1;
    int textureWidth = 0, textureHeight = 0;
    // The render target, kept from one Draw to the next of the same size and format.
    GLuint framebuffer = 0, colour = 0;
    int targetWidth = 0, targetHeight = 0;
    bool targetFloat = false;

    void ReleaseTarget() {
        if (framebuffer) glDeleteFramebuffers(1, &framebuffer);
        if (colour) glDeleteRenderbuffers(1, &colour);
        framebuffer = colour = 0;
        targetWidth = targetHeight = 0;
    }

    /// Binds a complete width x height target of the format, creating it when needed.
    void BindTarget(int width, int height, bool floatFormat) {
        if (framebuffer && width == targetWidth && height == targetHeight && floatFormat == targetFloat) {
            glBindFramebuffer(GL_FRAMEBUFFER, framebuffer);
            return;
        }
        ReleaseTarget();
        glGenRenderbuffers(1, &colour);
        glBindRenderbuffer(GL_RENDERBUFFER, colour);
        glRenderbufferStorage(GL_RENDERBUFFER, floatFormat ? GL_RGBA32F : GL_RGBA8, width, height);
        glGenFramebuffers(1, &framebuffer);
        glBindFramebuffer(GL_FRAMEBUFFER, framebuffer);
        glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour);
        if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
            ReleaseTarget();
            throw GlUnavailable(std::string("GL path: the ") + (floatFormat ? "RGBA32F" : "RGBA8") +
                                " framebuffer is incomplete on this device");
        }
        targetWidth = width, targetHeight = height, targetFloat = floatFormat;
    }

    ~Impl() {
        if (context != EGL_NO_CONTEXT) {
            eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context);
            ReleaseTarget();
            if (vbo) glDeleteBuffers(1, &vbo);
            if (vao) glDeleteVertexArrays(1, &vao);
            if (texture) glDeleteTextures(1, &texture);
            if (program) glDeleteProgram(program);
            eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
            eglDestroyContext(display, context);
        }
        // The display is not terminated: EGL displays are shared per platform, and another
        // renderer of this process may still use it.
    }

    void MakeCurrent() const {
        if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context)) {
            throw Error("GL path: eglMakeCurrent failed, EGL error " + Hex(unsigned(eglGetError())));
        }
    }
};

GlRenderer::GlRenderer() : impl_(std::make_unique<Impl>()) {
    Impl& g = *impl_;
    // RASTER_RULES §4.2: the surfaceless platform display, else EGL_DEFAULT_DISPLAY (which honours
    // EGL_PLATFORM=surfaceless).
    const char* clientExtensions = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    auto getPlatformDisplay =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (getPlatformDisplay && clientExtensions && std::strstr(clientExtensions, "EGL_MESA_platform_surfaceless")) {
        g.display = getPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    }
    if (g.display == EGL_NO_DISPLAY) g.display = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    EGLint major = 0, minor = 0;
    if (g.display == EGL_NO_DISPLAY || !eglInitialize(g.display, &major, &minor)) {
        throw GlUnavailable("GL path: no EGL display (EGL error " + Hex(unsigned(eglGetError())) +
                            "); install libegl-mesa0 libgl1-mesa-dri (Mesa's llvmpipe) or a GPU driver, "
                            "or set EGL_PLATFORM=surfaceless");
    }
    const char* displayExtensions = eglQueryString(g.display, EGL_EXTENSIONS);
    if (!displayExtensions || !std::strstr(displayExtensions, "EGL_KHR_surfaceless_context")) {
        throw GlUnavailable("GL path: the EGL display lacks EGL_KHR_surfaceless_context (headless rendering)");
    }
    if (!eglBindAPI(EGL_OPENGL_ES_API)) throw GlUnavailable("GL path: eglBindAPI(EGL_OPENGL_ES_API) failed");
    const EGLint configAttributes[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_ES3_BIT, EGL_SURFACE_TYPE, EGL_PBUFFER_BIT,
                                       EGL_NONE};
    EGLConfig config = nullptr;
    EGLint configs = 0;
    if (!eglChooseConfig(g.display, configAttributes, &config, 1, &configs) || configs < 1) {
        if (!std::strstr(displayExtensions, "EGL_KHR_no_config_context")) {
            throw GlUnavailable("GL path: no EGL config for OpenGL ES 3 and no EGL_KHR_no_config_context");
        }
        config = nullptr;  // EGL_NO_CONFIG_KHR
    }
    const EGLint contextAttributes[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 0, EGL_NONE};
    g.context = eglCreateContext(g.display, config, EGL_NO_CONTEXT, contextAttributes);
    if (g.context == EGL_NO_CONTEXT) {
        throw GlUnavailable("GL path: no OpenGL ES 3.0 context, EGL error " + Hex(unsigned(eglGetError())));
    }
    g.MakeCurrent();

    GlDeviceInfo& info = g.info;
    info.vendor = GetString(GL_VENDOR);
    info.renderer = GetString(GL_RENDERER);
    info.version = GetString(GL_VERSION);
    info.shadingLanguage = GetString(GL_SHADING_LANGUAGE_VERSION);
    glGetIntegerv(GL_SUBPIXEL_BITS, &info.subpixelBits);
    glGetIntegerv(GL_MAX_TEXTURE_SIZE, &info.maxTextureSize);
    glGetIntegerv(GL_MAX_VIEWPORT_DIMS, info.maxViewport);
    GLint extensions = 0;
    glGetIntegerv(GL_NUM_EXTENSIONS, &extensions);
    for (GLint i = 0; i < extensions; ++i) {
        const char* e = reinterpret_cast<const char*>(glGetStringi(GL_EXTENSIONS, GLuint(i)));
        if (e && std::strcmp(e, "GL_EXT_color_buffer_float") == 0) info.floatTarget = true;
    }
    info.lpNumThreads = Env("LP_NUM_THREADS");
    info.gallivmPerf = Env("GALLIVM_PERF");

    const GLuint vs = CompileShader(GL_VERTEX_SHADER, kVertexShader);
    const GLuint fs = CompileShader(GL_FRAGMENT_SHADER, kFragmentShader);
    g.program = glCreateProgram();
    glAttachShader(g.program, vs);
    glAttachShader(g.program, fs);
    glLinkProgram(g.program);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint linked = 0;
    glGetProgramiv(g.program, GL_LINK_STATUS, &linked);
    if (!linked) throw GlUnavailable("GL path: the shader program does not link on this device");
    glUseProgram(g.program);
    glUniform1i(glGetUniformLocation(g.program, "tex"), 0);
    g.exposureLocation = glGetUniformLocation(g.program, "exposureScale");
    g.shaderLodLocation = glGetUniformLocation(g.program, "shaderLod");

    glGenVertexArrays(1, &g.vao);
    glBindVertexArray(g.vao);
    glGenBuffers(1, &g.vbo);
    glBindBuffer(GL_ARRAY_BUFFER, g.vbo);
    glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 5 * sizeof(float), nullptr);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 5 * sizeof(float), reinterpret_cast<void*>(2 * sizeof(float)));
    glEnableVertexAttribArray(0);
    glEnableVertexAttribArray(1);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    glDisable(GL_BLEND);
    glDisable(GL_DITHER);  // on by default in GL; would perturb the unorm8 conversion
    CheckGl("while setting up the context");
}

GlRenderer::~GlRenderer() = default;

const GlDeviceInfo& GlRenderer::Info() const { return impl_->info; }

void GlRenderer::UploadTexture(const MipChain& chain, bool wrapU) {
    Impl& g = *impl_;
    g.MakeCurrent();
    if (chain.LevelCount() < 1) throw UsageError("GL path: the texture has no levels");
    const int w0 = chain.Width(0), h0 = chain.Height(0);
    const int limit = std::min(kMaxGlTextureSide, g.info.maxTextureSize);
    if (w0 > limit || h0 > limit) {
        throw UsageError("GL path: the image is " + std::to_string(w0) + "x" + std::to_string(h0) +
                         " texels; the GL path takes one texture of at most " + std::to_string(limit) +
                         " a side (D5; this device's GL_MAX_TEXTURE_SIZE is " + std::to_string(g.info.maxTextureSize) +
                         "); use --renderer raster for larger images");
    }
    // D5: the floor chain is GL's own level geometry; the levels must be exactly it.
    for (int l = 0; l < chain.LevelCount(); ++l) {
        if (chain.Width(l) != MipChain::LevelSize(w0, l) || chain.Height(l) != MipChain::LevelSize(h0, l)) {
            throw UsageError("GL path: level " + std::to_string(l) + " is not on the floor chain (D5)");
        }
    }
    if (g.texture) glDeleteTextures(1, &g.texture);
    glGenTextures(1, &g.texture);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, g.texture);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexStorage2D(GL_TEXTURE_2D, chain.LevelCount(), GL_RGBA16F, w0, h0);
    std::vector<Imath::half> halves;
    for (int l = 0; l < chain.LevelCount(); ++l) {
        const ImageRGBA& level = chain.Level(l);
        halves.resize(size_t(level.Width()) * size_t(level.Height()) * 4);
        for (int y = 0; y < level.Height(); ++y) {
            const float* row = level.Row(y);
            Imath::half* out = halves.data() + size_t(y) * size_t(level.Width()) * 4;
            for (size_t k = 0; k < size_t(level.Width()) * 4; ++k) {
                out[k] = Imath::half(std::clamp(row[k], -65504.0f, 65504.0f));
            }
        }
        glTexSubImage2D(GL_TEXTURE_2D, l, 0, 0, level.Width(), level.Height(), GL_RGBA, GL_HALF_FLOAT, halves.data());
    }
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, wrapU ? GL_REPEAT : GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_BASE_LEVEL, 0);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAX_LEVEL, chain.LevelCount() - 1);
    CheckGl("while uploading the texture levels");
    g.textureWidth = w0;
    g.textureHeight = h0;
}

ImageRGBA GlRenderer::Draw(const raster::SnappedMesh& mesh, int width, int height, const GlDrawOptions& options) {
    Impl& g = *impl_;
    g.MakeCurrent();
    if (!g.texture) throw UsageError("GL path: Draw before UploadTexture");
    // The viewport is a power of two per axis, at least the frame: then NDC = X / (128 P) - 1 is
    // exact in float for every 16.8 value X (|X| <= 2^23 spans at most 24 significant bits), and
    // GL's window coordinate (NDC + 1) P / 2 is X / 256 again, a point its 8-bit sub-pixel grid
    // holds exactly. Pixels beyond the frame are scissored away.
    const int viewportW = PowerOfTwoAtLeast(width), viewportH = PowerOfTwoAtLeast(height);
    if (width < 1 || height < 1 || viewportW > g.info.maxViewport[0] || viewportH > g.info.maxViewport[1]) {
        throw UsageError("GL path: a " + std::to_string(width) + "x" + std::to_string(height) +
                         " frame needs a " + std::to_string(viewportW) + "x" + std::to_string(viewportH) +
                         " viewport; this device allows " + std::to_string(g.info.maxViewport[0]) + "x" +
                         std::to_string(g.info.maxViewport[1]));
    }
    const bool floatTarget = options.target == GlTarget::Rgba32F;
    if (floatTarget && !g.info.floatTarget) {
        throw GlUnavailable("GL path: this device cannot render to RGBA32F (no GL_EXT_color_buffer_float)");
    }

    std::vector<float> vertices;
    vertices.reserve(mesh.triangles.size() * 15);
    const double sx = 1.0 / (128.0 * viewportW), sy = 1.0 / (128.0 * viewportH);
    const double invW0 = 1.0 / g.textureWidth, invH0 = 1.0 / g.textureHeight;
    for (const std::array<raster::SnappedVertex, 3>& triangle : mesh.triangles) {
        for (const raster::SnappedVertex& v : triangle) {
            const double r = mesh.perspective ? 1.0 / v.w : 1.0;
            vertices.insert(vertices.end(), {float(double(v.position.x) * sx - 1.0), float(double(v.position.y) * sy - 1.0),
                                             float(r), float(v.u * invW0 * r), float(v.v * invH0 * r)});
        }
    }

    g.BindTarget(width, height, floatTarget);

    glViewport(0, 0, viewportW, viewportH);
    glEnable(GL_SCISSOR_TEST);
    glScissor(0, 0, width, height);
    glClearColor(options.background[0], options.background[1], options.background[2], 0.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    glUseProgram(g.program);
    glUniform1f(g.exposureLocation, options.exposureScale);
    glUniform1i(g.shaderLodLocation, options.lod == GlLod::Shader ? 1 : 0);
    glBindTexture(GL_TEXTURE_2D, g.texture);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, options.trilinear ? GL_LINEAR_MIPMAP_LINEAR : GL_LINEAR_MIPMAP_NEAREST);
    glBindVertexArray(g.vao);
    glBindBuffer(GL_ARRAY_BUFFER, g.vbo);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(vertices.size() * sizeof(float)), vertices.data(), GL_STREAM_DRAW);
    glDrawArrays(GL_TRIANGLES, 0, GLsizei(vertices.size() / 5));

    ImageRGBA out(width, height);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    if (floatTarget) {
        // Readback row r is the CPU's row r (gl_renderer.h), and both hold rows contiguously.
        glReadPixels(0, 0, width, height, GL_RGBA, GL_FLOAT, out.Data());
    } else {
        std::vector<uint8_t> pixels(size_t(width) * size_t(height) * 4);
        glReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, pixels.data());
        for (int y = 0; y < height; ++y) {
            float* row = out.Row(y);
            const uint8_t* in = pixels.data() + size_t(y) * size_t(width) * 4;
            for (size_t k = 0; k < size_t(width) * 4; ++k) row[k] = float(in[k]) / 255.0f;
        }
    }
    glDisable(GL_SCISSOR_TEST);
    const GLenum err = glGetError();
    if (err != GL_NO_ERROR) throw Error("GL path: GL error " + Hex(err) + " while drawing");
    return out;
}

#endif

}  // namespace softcam::gl
