// softcam_llvmpipe_peer (issue 4): the reference scene rendered by Mesa's llvmpipe through headless
// EGL (surfaceless platform, GLES 3), timed per frame (RASTER_RULES §4.2, §6). It sets no environment
// variable itself: pin LP_NUM_THREADS and GALLIVM_PERF= outside (bench/llvmpipe_compare.sh does).
//
//   softcam_llvmpipe_peer [--size WxH] [--frames N] [--warmup N] [--fov DEG] [--texture rgba16f|rgba8]
//                         [--target auto|rgba16f|rgba8] [--readback] [--ppm FILE] [--json]
//
// Scene: a UV sphere of radius 1 seen from its centre. Vertex (i, j), i = 0..128, j = 0..64, index
// j*129 + i: u = i/128, v = j/64, in double theta = pi*v, phi = 2*pi*(i % 128)/128, st = sin(theta)
// (0 at j = 64), position (float(-st*sin(phi)), float(cos(theta)), float(st*cos(phi))), uv (float(u), float(v)):
// the seam column i = 128 repeats column 0's positions exactly with u = 1, and each pole is one point.
// Quads row by row (j outer, i inner), a = j*129 + i, b = a + 1, c = a + 129, d = c + 1, each as the
// triangles (a, c, b) then (b, c, d): 128 x 64 x 2 = 16,384 triangles, one glDrawElements (uint32
// indices) in that order; (a, c, b) for j = 0 and (b, c, d) for j = 63 have two vertices on a pole, so
// 256 of them have zero area. No culling, no depth buffer, no blending; cleared to (0, 0, 0, 1).
// Camera at the origin looking down -z, +y up (u = 0.5 straight ahead, u grows to the right, v = 0
// at the top); projection fx = 1/tan(fov/2) (horizontal fov), fy = fx*W/H, near 0.1, far 10.
// Texture: the pattern below at 2048x1024 (rgba16f, repeat s / clamp t covers the sphere 2:1) or
// 2048x2048 (rgba8, as in §6), a float pyramid by 2x2 box averages (floor chain down to 1x1),
// each level rounded on its own to half (nearest even) or to 8 bits, uploaded level by level;
// GL_LINEAR_MIPMAP_LINEAR, GL_REPEAT in s, GL_CLAMP_TO_EDGE in t.
// A frame is glClear + glDrawElements [+ glReadPixels] + glFinish, timed with steady_clock.
// Exit codes: 0 ok, 1 EGL/GL failure, 2 bad arguments.
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <numbers>
#include <numeric>
#include <string>
#include <vector>

namespace {
[[noreturn]] void Fail(const std::string& msg, int code = 1) {
    std::fprintf(stderr, "softcam_llvmpipe_peer: %s\n", msg.c_str());
    std::exit(code);
}

std::string Hex(unsigned v) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%x", v);
    return b;
}

struct Args {
    int width = 1920, height = 1080, frames = 20, warmup = 1;
    double fov = 90.0;
    std::string texture = "rgba16f", target = "auto", ppm;
    bool readback = false, json = false;
};

Args Parse(int argc, char** argv) {
    Args a;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) Fail(arg + " needs a value", 2);
            return argv[++i];
        };
        if (arg == "--size") {
            if (std::sscanf(next().c_str(), "%dx%d", &a.width, &a.height) != 2 || a.width < 1 || a.height < 1)
                Fail("--size expects WxH", 2);
        } else if (arg == "--frames") {
            a.frames = std::max(1, std::atoi(next().c_str()));
        } else if (arg == "--warmup") {
            a.warmup = std::max(0, std::atoi(next().c_str()));
        } else if (arg == "--fov") {
            a.fov = std::atof(next().c_str());
            if (!(a.fov > 0.0 && a.fov < 180.0)) Fail("--fov expects degrees in (0, 180)", 2);
        } else if (arg == "--texture" || arg == "--format") {
            a.texture = next();
            if (a.texture != "rgba16f" && a.texture != "rgba8") Fail(arg + " expects rgba16f or rgba8", 2);
        } else if (arg == "--target") {
            a.target = next();
            if (a.target != "auto" && a.target != "rgba16f" && a.target != "rgba8")
                Fail("--target expects auto, rgba16f or rgba8", 2);
        } else if (arg == "--readback") {
            a.readback = true;
        } else if (arg == "--ppm") {
            a.ppm = next();
        } else if (arg == "--json") {
            a.json = true;
        } else if (arg == "--help" || arg == "-h") {
            std::printf("softcam_llvmpipe_peer [--size WxH] [--frames N] [--warmup N] [--fov DEG]\n"
                        "  [--texture rgba16f|rgba8] [--target auto|rgba16f|rgba8] [--readback] [--ppm FILE] [--json]\n");
            std::exit(0);
        } else {
            Fail("unknown argument " + arg, 2);
        }
    }
    return a;
}

// IEEE binary16, round to nearest even.
uint16_t FloatToHalf(float f) {
    uint32_t x;
    std::memcpy(&x, &f, 4);
    const uint32_t sign = (x >> 16) & 0x8000u, a = x & 0x7fffffffu;
    if (a >= 0x7f800000u) return uint16_t(sign | 0x7c00u | (a > 0x7f800000u ? 0x200u : 0u));  // inf, NaN
    if (a >= 0x477ff000u) return uint16_t(sign | 0x7c00u);                                   // overflow
    if (a < 0x38800000u) {                                                                   // subnormal
        float af;
        std::memcpy(&af, &a, 4);
        return uint16_t(sign | uint32_t(std::lrint(af * 16777216.0f)));
    }
    uint32_t h = (((a >> 23) - 112u) << 10) | ((a & 0x7fffffu) >> 13);
    const uint32_t rest = a & 0x1fffu;
    if (rest > 0x1000u || (rest == 0x1000u && (h & 1u))) ++h;
    return uint16_t(sign | h);
}

float HalfToFloat(uint16_t h) {
    const int e = (h >> 10) & 31, m = h & 1023;
    const float v = e == 0 ? std::ldexp(float(m), -24) : e == 31 ? (m ? NAN : INFINITY) : std::ldexp(float(m | 1024), e - 25);
    return (h & 0x8000) ? -v : v;
}

// The level-0 texel (x, y) of a w x h texture: 64-texel checker, gradients, a 16-texel grid.
void Pattern(int x, int y, int w, int h, float rgba[4]) {
    const float u = (float(x) + 0.5f) / float(w), v = (float(y) + 0.5f) / float(h);
    const bool check = (((x >> 6) ^ (y >> 6)) & 1) != 0, grid = x % 16 == 0 || y % 16 == 0;
    rgba[0] = check ? 0.25f + 0.75f * u : 0.05f;
    rgba[1] = check ? 0.05f : 0.25f + 0.75f * v;
    rgba[2] = grid ? 1.0f : 0.5f * u * v;
    rgba[3] = 1.0f;
}

struct Level {
    int w, h;
    std::vector<float> rgba;
};

std::vector<Level> Pyramid(int w, int h) {
    std::vector<Level> levels{{w, h, std::vector<float>(size_t(w) * h * 4)}};
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) Pattern(x, y, w, h, &levels[0].rgba[(size_t(y) * w + x) * 4]);
    while (levels.back().w > 1 || levels.back().h > 1) {
        const Level& s = levels.back();
        Level d{std::max(1, s.w / 2), std::max(1, s.h / 2), {}};
        d.rgba.resize(size_t(d.w) * d.h * 4);
        for (int y = 0; y < d.h; ++y)
            for (int x = 0; x < d.w; ++x) {
                const int x0 = std::min(2 * x, s.w - 1), x1 = std::min(2 * x + 1, s.w - 1);
                const int y0 = std::min(2 * y, s.h - 1), y1 = std::min(2 * y + 1, s.h - 1);
                auto at = [&](int xx, int yy, int c) { return s.rgba[(size_t(yy) * s.w + xx) * 4 + c]; };
                for (int c = 0; c < 4; ++c)
                    d.rgba[(size_t(y) * d.w + x) * 4 + c] = ((at(x0, y0, c) + at(x1, y0, c)) + (at(x0, y1, c) + at(x1, y1, c))) * 0.25f;
            }
        levels.push_back(std::move(d));
    }
    return levels;
}

GLuint Shader(GLenum type, const char* src) {
    const GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &src, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[1024] = {};
        glGetShaderInfoLog(s, sizeof log, nullptr, log);
        Fail(std::string("shader compile failed: ") + log);
    }
    return s;
}

double Median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double Round(double v, int digits) {
    const double s = std::pow(10.0, digits);
    return std::round(v * s) / s;
}

const char* kVs = "#version 300 es\nlayout(location=0) in vec3 pos; layout(location=1) in vec2 uv; uniform mat4 mvp;\n"
                  "out vec2 tc; void main() { tc = uv; gl_Position = mvp * vec4(pos, 1.0); }\n";
const char* kFs = "#version 300 es\nprecision highp float; uniform highp sampler2D tex; in vec2 tc;\n"
                  "layout(location=0) out vec4 o; void main() { o = texture(tex, tc); }\n";
}  // namespace

int main(int argc, char** argv) {
    const Args args = Parse(argc, argv);
    const char* perf = std::getenv("GALLIVM_PERF");
    if (perf && *perf) std::fprintf(stderr, "softcam_llvmpipe_peer: WARNING: GALLIVM_PERF=%s changes llvmpipe's sampling; pin it empty for comparisons\n", perf);

    // ---- EGL: surfaceless platform display, GLES 3 context, no surface (RASTER_RULES §4.2) ----
    const char* clientExt = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    auto getPlatformDisplay = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    EGLDisplay dpy = EGL_NO_DISPLAY;
    if (getPlatformDisplay && clientExt && std::strstr(clientExt, "EGL_MESA_platform_surfaceless"))
        dpy = getPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (dpy == EGL_NO_DISPLAY) dpy = eglGetDisplay(EGL_DEFAULT_DISPLAY);  // honours EGL_PLATFORM=surfaceless
    EGLint eglMajor = 0, eglMinor = 0;
    if (dpy == EGL_NO_DISPLAY || !eglInitialize(dpy, &eglMajor, &eglMinor))
        Fail("no EGL display (EGL error " + Hex(unsigned(eglGetError())) +
             "); install libegl-mesa0 libgl1-mesa-dri and set EGL_PLATFORM=surfaceless");
    const char* dpyExt = eglQueryString(dpy, EGL_EXTENSIONS);
    if (!dpyExt || !std::strstr(dpyExt, "EGL_KHR_surfaceless_context")) Fail("EGL_KHR_surfaceless_context is missing");
    if (!eglBindAPI(EGL_OPENGL_ES_API)) Fail("eglBindAPI(EGL_OPENGL_ES_API) failed");
    const EGLint configAttribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_ES3_BIT, EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_NONE};
    EGLConfig config = nullptr;  // EGL_NO_CONFIG_KHR
    EGLint numConfigs = 0;
    if (!eglChooseConfig(dpy, configAttribs, &config, 1, &numConfigs) || numConfigs < 1) {
        if (!std::strstr(dpyExt, "EGL_KHR_no_config_context")) Fail("no EGL config with GLES 3 and no EGL_KHR_no_config_context");
        config = nullptr;
    }
    const EGLint ctxAttribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 0, EGL_NONE};
    const EGLContext ctx = eglCreateContext(dpy, config, EGL_NO_CONTEXT, ctxAttribs);
    if (ctx == EGL_NO_CONTEXT) Fail("eglCreateContext (GLES 3.0) failed, EGL error " + Hex(unsigned(eglGetError())));
    if (!eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) Fail("eglMakeCurrent without a surface failed");

    const std::string renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    const std::string version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
    if (renderer.find("llvmpipe") == std::string::npos)
        std::fprintf(stderr, "softcam_llvmpipe_peer: WARNING: GL_RENDERER is '%s', not llvmpipe\n", renderer.c_str());
    GLint glMajor = 0, glMinor = 0, numExt = 0;
    glGetIntegerv(GL_MAJOR_VERSION, &glMajor);
    glGetIntegerv(GL_MINOR_VERSION, &glMinor);
    glGetIntegerv(GL_NUM_EXTENSIONS, &numExt);
    bool floatTarget = glMajor > 3 || (glMajor == 3 && glMinor >= 2);  // ES 3.2 makes RGBA16F colour-renderable
    for (GLint i = 0; i < numExt; ++i) {
        const std::string e = reinterpret_cast<const char*>(glGetStringi(GL_EXTENSIONS, GLuint(i)));
        if (e == "GL_EXT_color_buffer_float" || e == "GL_EXT_color_buffer_half_float") floatTarget = true;
    }
    std::string target = args.target == "auto" ? args.texture : args.target;
    if (target == "rgba16f" && !floatTarget) {
        if (args.target == "rgba16f") Fail("--target rgba16f needs GL_EXT_color_buffer_float or GL_EXT_color_buffer_half_float");
        std::fprintf(stderr, "softcam_llvmpipe_peer: WARNING: no float colour buffers; rendering to RGBA8\n");
        target = "rgba8";
    }

    // ---- Render target, texture, mesh, program ----
    const int W = args.width, H = args.height;
    GLuint fbo = 0, rbo = 0;
    glGenRenderbuffers(1, &rbo);
    glBindRenderbuffer(GL_RENDERBUFFER, rbo);
    glRenderbufferStorage(GL_RENDERBUFFER, target == "rgba16f" ? GL_RGBA16F : GL_RGBA8, W, H);
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rbo);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) Fail("the " + target + " framebuffer is incomplete");

    const bool half = args.texture == "rgba16f";
    const std::vector<Level> levels = Pyramid(2048, half ? 1024 : 2048);
    GLuint tex = 0;
    glGenTextures(1, &tex);
    glBindTexture(GL_TEXTURE_2D, tex);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexStorage2D(GL_TEXTURE_2D, GLsizei(levels.size()), half ? GL_RGBA16F : GL_RGBA8, levels[0].w, levels[0].h);
    for (size_t l = 0; l < levels.size(); ++l) {
        const Level& lv = levels[l];
        if (half) {
            std::vector<uint16_t> q(lv.rgba.size());
            std::transform(lv.rgba.begin(), lv.rgba.end(), q.begin(), FloatToHalf);
            glTexSubImage2D(GL_TEXTURE_2D, GLint(l), 0, 0, lv.w, lv.h, GL_RGBA, GL_HALF_FLOAT, q.data());
        } else {
            std::vector<uint8_t> q(lv.rgba.size());
            std::transform(lv.rgba.begin(), lv.rgba.end(), q.begin(),
                           [](float f) { return uint8_t(std::clamp(f, 0.0f, 1.0f) * 255.0f + 0.5f); });
            glTexSubImage2D(GL_TEXTURE_2D, GLint(l), 0, 0, lv.w, lv.h, GL_RGBA, GL_UNSIGNED_BYTE, q.data());
        }
    }
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);

    constexpr int kSeg = 128, kRings = 64;  // 128 x 64 quads = 16,384 triangles
    std::vector<float> verts;
    for (int j = 0; j <= kRings; ++j)
        for (int i = 0; i <= kSeg; ++i) {
            const double u = double(i) / kSeg, v = double(j) / kRings;
            const double theta = std::numbers::pi * v, phi = 2.0 * std::numbers::pi * double(i % kSeg) / kSeg;
            const double st = j == kRings ? 0.0 : std::sin(theta), ct = std::cos(theta);  // exact poles and seam
            verts.insert(verts.end(), {float(-st * std::sin(phi)), float(ct), float(st * std::cos(phi)), float(u), float(v)});
        }
    std::vector<uint32_t> idx;
    for (uint32_t j = 0; j < kRings; ++j)
        for (uint32_t i = 0; i < kSeg; ++i) {
            const uint32_t a = j * (kSeg + 1) + i, b = a + 1, c = a + kSeg + 1, d = c + 1;
            idx.insert(idx.end(), {a, c, b, b, c, d});
        }
    const int triangles = int(idx.size() / 3);
    GLuint vao = 0, buf[2] = {};
    glGenVertexArrays(1, &vao);
    glBindVertexArray(vao);
    glGenBuffers(2, buf);
    glBindBuffer(GL_ARRAY_BUFFER, buf[0]);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(verts.size() * sizeof(float)), verts.data(), GL_STATIC_DRAW);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, buf[1]);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(idx.size() * sizeof(uint32_t)), idx.data(), GL_STATIC_DRAW);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 5 * sizeof(float), nullptr);
    glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, 5 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
    glEnableVertexAttribArray(0);
    glEnableVertexAttribArray(1);

    const GLuint prog = glCreateProgram(), vs = Shader(GL_VERTEX_SHADER, kVs), fs = Shader(GL_FRAGMENT_SHADER, kFs);
    glAttachShader(prog, vs);
    glAttachShader(prog, fs);
    glLinkProgram(prog);
    GLint linked = 0;
    glGetProgramiv(prog, GL_LINK_STATUS, &linked);
    if (!linked) Fail("program link failed");
    glUseProgram(prog);
    glUniform1i(glGetUniformLocation(prog, "tex"), 0);
    const double n = 0.1, f = 10.0, fx = 1.0 / std::tan(args.fov * std::numbers::pi / 360.0), fy = fx * W / H;
    const float mvp[16] = {float(fx), 0, 0, 0, 0, float(fy), 0, 0, 0, 0, float((f + n) / (n - f)), -1,
                           0, 0, float(2 * f * n / (n - f)), 0};  // column-major; view = identity
    glUniformMatrix4fv(glGetUniformLocation(prog, "mvp"), 1, GL_FALSE, mvp);
    glViewport(0, 0, W, H);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    glDisable(GL_BLEND);
    glClearColor(0.0f, 0.0f, 0.0f, 1.0f);

    // Readback type: bytes for RGBA8; for RGBA16F half floats when the implementation prefers them, else floats.
    GLenum readType = GL_UNSIGNED_BYTE;
    if (target == "rgba16f") {
        GLint fmt = 0, type = 0;
        glGetIntegerv(GL_IMPLEMENTATION_COLOR_READ_FORMAT, &fmt);
        glGetIntegerv(GL_IMPLEMENTATION_COLOR_READ_TYPE, &type);
        readType = fmt == GL_RGBA && type == GL_HALF_FLOAT ? GL_HALF_FLOAT : GL_FLOAT;
    }
    const size_t texelBytes = readType == GL_UNSIGNED_BYTE ? 4 : readType == GL_HALF_FLOAT ? 8 : 16;
    std::vector<uint8_t> pixels(size_t(W) * H * texelBytes);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    if (const GLenum err = glGetError(); err != GL_NO_ERROR) Fail("GL error " + Hex(err) + " during setup");

    // ---- Timed frames ----
    std::vector<double> ms;
    for (int frame = 0; frame < args.warmup + args.frames; ++frame) {
        const auto t0 = std::chrono::steady_clock::now();
        glClear(GL_COLOR_BUFFER_BIT);
        glDrawElements(GL_TRIANGLES, GLsizei(idx.size()), GL_UNSIGNED_INT, nullptr);
        if (args.readback) glReadPixels(0, 0, W, H, GL_RGBA, readType, pixels.data());
        glFinish();
        const double t = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        if (frame >= args.warmup) ms.push_back(t);
    }
    if (const GLenum err = glGetError(); err != GL_NO_ERROR) Fail("GL error " + Hex(err) + " while rendering");

    if (!args.ppm.empty()) {  // the last frame, linear values clamped to 8 bits, top row first
        if (!args.readback) glReadPixels(0, 0, W, H, GL_RGBA, readType, pixels.data());
        FILE* out = std::fopen(args.ppm.c_str(), "wb");
        if (!out) Fail("cannot write " + args.ppm);
        std::fprintf(out, "P6\n%d %d\n255\n", W, H);
        std::vector<uint8_t> row(size_t(W) * 3);
        for (int y = H - 1; y >= 0; --y) {
            for (int x = 0; x < W; ++x)
                for (int c = 0; c < 3; ++c) {
                    const size_t k = (size_t(y) * W + x) * 4 + c;
                    float v;
                    if (readType == GL_UNSIGNED_BYTE) v = pixels[k] / 255.0f;
                    else if (readType == GL_HALF_FLOAT) v = HalfToFloat(reinterpret_cast<const uint16_t*>(pixels.data())[k]);
                    else v = reinterpret_cast<const float*>(pixels.data())[k];
                    row[size_t(x) * 3 + c] = uint8_t(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f);
                }
            std::fwrite(row.data(), 1, row.size(), out);
        }
        if (std::fclose(out) != 0) Fail("cannot write " + args.ppm);
    }

    const double median = Median(ms), mean = std::accumulate(ms.begin(), ms.end(), 0.0) / double(ms.size());
    const double mpix = double(W) * H / (median * 1e-3) / 1e6;
    if (args.json) {
        nlohmann::ordered_json j = {{"bench", "llvmpipe"}, {"renderer", renderer}, {"version", version},
                                    {"width", W}, {"height", H}, {"triangles", triangles}, {"texture", args.texture},
                                    {"target", target}, {"readback", args.readback},
                                    {"read_type", readType == GL_UNSIGNED_BYTE ? "ubyte" : readType == GL_HALF_FLOAT ? "half" : "float"}, {"fov", args.fov},
                                    {"warmup", args.warmup}, {"frames", args.frames}, {"ms_per_frame", Round(median, 3)},
                                    {"ms_mean", Round(mean, 3)}, {"ms_min", Round(*std::min_element(ms.begin(), ms.end()), 3)},
                                    {"mpix_per_s", Round(mpix, 2)}};
        const char* threads = std::getenv("LP_NUM_THREADS");
        char* end = nullptr;
        const long t = threads ? std::strtol(threads, &end, 10) : 0;
        j["lp_num_threads"] = !threads ? nlohmann::ordered_json(nullptr)
                              : (*threads && !*end) ? nlohmann::ordered_json(t) : nlohmann::ordered_json(threads);
        j["gallivm_perf"] = perf ? nlohmann::ordered_json(perf) : nlohmann::ordered_json(nullptr);
        std::printf("%s\n", j.dump().c_str());
    } else {
        std::printf("%s | %s | %dx%d, %d triangles, texture %s, target %s%s: median %.2f ms, mean %.2f ms, %.1f Mpix/s (%d frames)\n",
                    renderer.c_str(), version.c_str(), W, H, triangles, args.texture.c_str(), target.c_str(),
                    args.readback ? ", readback" : "", median, mean, mpix, args.frames);
    }

    glDeleteProgram(prog);
    glDeleteShader(vs);
    glDeleteShader(fs);
    glDeleteBuffers(2, buf);
    glDeleteVertexArrays(1, &vao);
    glDeleteTextures(1, &tex);
    glDeleteFramebuffers(1, &fbo);
    glDeleteRenderbuffers(1, &rbo);
    eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(dpy, ctx);
    eglTerminate(dpy);
    return 0;
}
