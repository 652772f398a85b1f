// The proxy mesh of the GPU path (ALGORITHMS §2.4, §3.6 path B; DECISIONS D10, D11, D13;
// docs/rasterizer.md "Proxy mesh"): the input's texel grid tessellated onto its proxy surface
// (plane, unit cylinder, unit sphere) and projected through the output lens, refined
// adaptively where the view needs it.
//
// The tessellation is a quadtree over a lattice of the input's texel domain. A lattice point is
// identified by integers (I, J); its texel coordinates and its direction are a pure function of
// them, so a vertex shared by neighbouring cells is bit-identical wherever it is computed. The
// input seam (u = 0 and u = W of a 360-degree input) and the poles are copies (D11): the u = W
// column takes the direction of the u = 0 column, and every vertex on a pole row takes the exact
// pole direction while keeping its own column's texel coordinate (a quad strip, not a fan).
//
// Refinement (D13): a cell is split while the screen-space error of drawing it as triangles with
// interpolated texture coordinates exceeds the bound (D13's 0.125 px; for the screen-linear
// lenses 0.05 of a texel of the level sampled, MeshOptions), measured at seven test points
// (see docs/rasterizer.md for the model and why it bounds the error), while its texel extent is
// too large for the D4 offsets, or while it straddles the behind-camera cull threshold. Splitting
// proceeds breadth first with a global cell budget, then the quadtree is 2:1 balanced and each
// leaf triangulated with the edge midpoints of finer neighbours, so there are no T-junctions:
// the mesh is watertight by construction.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/input_mapping.h"
#include "core/view.h"

namespace softcam::raster {

struct MeshOptions {
    /// The screen-space interpolation error bound, pixels: D13's 0.125. The pure perspective lens
    /// is held to it (its texture coordinates are perspective-correct and each quad takes its
    /// LOD from its own derivatives).
    double maxErrorPixels = 0.125;
    /// The curved and blended lenses (screen-linear interpolation) are held to this much of a
    /// texel of the level they sample: maxErrorPixelsMinified / min(1, rho) pixels where a cell
    /// is magnified by 1 / rho (rho texels per pixel), and no more than maxErrorPixels. With
    /// screen-linear interpolation the LOD is constant per triangle, and its error is first order
    /// in the cell size (position error is second order): at 0.125 px everywhere, views of an
    /// input pole through the fisheye and spherical lenses measured 40.5-43 dB against the exact
    /// renderer, at 0.05 px everywhere 45.6 dB and up. Magnified, the sampler clamps the LOD to
    /// level 0 and a pixel's error is rho times as many texels (docs/rasterizer.md).
    double maxErrorPixelsMinified = 0.05;
    /// The most leaf cells the refinement may create (a leaf draws 2 to 8 triangles; the 2:1
    /// balance may add a few leaves beyond it).
    size_t maxCells = size_t(1) << 17;
    /// Root cells of curved proxies span at most this many degrees in longitude and latitude.
    double rootCellDegrees = 8;
    /// Let the view choose its root cells' aspect (MeshStats::rootAspect): up to 8 times as many
    /// rows or twice as many columns, where the square roots' errors say that fewer cells will
    /// meet the bound (a cylindrical lens's map is curved along one axis only). Every cell is
    /// held to the same bound either way.
    bool chooseRootAspect = true;
    /// Cells that straddle the cull threshold or the lens's domain are split until they are
    /// smaller than this angle (degrees), so that culling whole triangles leaves no hole on screen.
    double boundaryCellDegrees = 0.5;
};

/// How a vertex projects.
enum class VertexStatus : uint8_t {
    Visible,   ///< in the lens's domain and in front of the cull threshold
    Behind,    ///< alpha < 1 and Z at or below the cull threshold (D10): never visible
    Invalid,   ///< outside the lens's domain (fisheye rim, cylinder pole) or not finite
};

/// A projected mesh vertex.
struct MeshVertex {
    double u = 0, v = 0;        ///< level-0 texel coordinates (exact lattice values)
    /// Homogeneous pixel coordinates: the screen position (y down, pixel centres at +0.5) is
    /// (x / w, y / w). Perspective (alpha = 0): w = Z of the camera direction, so the clipper can
    /// clip against the near plane and interpolation is perspective-correct. Curved and blended
    /// lenses: w = 1, screen-linear.
    double x = 0, y = 0, w = 1;
    /// Camera-space direction (unit), for the seam, pole and rim rules of the clipper.
    double cx = 0, cy = 0, cz = 1;
    VertexStatus status = VertexStatus::Visible;
};

struct MeshStats {
    size_t rootCells = 0;
    /// The root grid's aspect: 2^rootAspect times as many rows as the square grid (> 0), or
    /// 2^-rootAspect times as many columns (< 0); MeshOptions::chooseRootAspect.
    int rootAspect = 0;
    size_t leafCells = 0;       ///< leaves after balancing (emitted or culled)
    size_t culledCells = 0;     ///< leaves culled as invisible
    size_t balanceSplits = 0;   ///< splits added by the 2:1 balance
    int maxDepth = 0;
    bool budgetReached = false; ///< refinement stopped at MeshOptions::maxCells
    /// Emitted leaves whose measured error still exceeds the bound: where refinement stopped at
    /// 1/64 pixel of angle (at the lens's singular points: the spherical lens's poles, the fisheye's
    /// antipode) or at the budget.
    size_t cellsOverBound = 0;
    /// Emitted leaves with a vertex behind the cull threshold or outside the lens's domain (their
    /// triangles are culled or clipped whole).
    size_t boundaryCells = 0;
};

struct ProxyMesh {
    std::vector<MeshVertex> vertices;
    /// Triangles in a deterministic order (root cells row by row, each quadtree depth first),
    /// clockwise in texel space with v down (setup normalises the winding anyway).
    std::vector<std::array<uint32_t, 3>> triangles;
    /// Pure perspective (w = Z, clip against the near plane); else w = 1.
    bool perspective = false;
    /// The lens is a pure spherical or cylindrical one (alpha = 1): triangles that cross the
    /// output seam at longitude +-pi must be drawn twice, shifted by +-2 pi f (ALGORITHMS §3.6).
    bool outputSeam = false;
    double seamPeriodPixels = 0;  ///< 2 pi f
    /// The lens is a pure fisheye: triangles that wrap around the antipode are culled.
    bool fisheyeRim = false;
    MeshStats stats;
};

/// The lens's behind-camera cull threshold for alpha < 1 (D10): the camera Z of a ray 4 degrees
/// further out than the most oblique ray through the screen's corners and edge midpoints (from
/// the lens inverse), and never below 1e-6 (nothing with Z <= 0 is visible below alpha = 1).
/// Returns -2 (no culling) for alpha = 1.
double CullThreshold(const View& view);

/// Projects a camera-space unit direction with the view's lens (ALGORITHMS §3.4) into *out's
/// x, y, w, cx, cy, cz, status. `longitudeHint` (may be null) is a direction whose camera
/// longitude stands in where the direction is on the lens's own pole (rho = 0) for the pure
/// spherical and cylindrical lenses (D11: a pole vertex takes its own column's longitude).
void ProjectDirection(const View& view, double cullZ, const Vec3& cameraDir, const Vec3* longitudeHint,
                      MeshVertex* out);

/// ALGORITHMS §3.6 rule 4: a pure fisheye's triangle with a vertex in the back hemisphere whose
/// vertices' azimuths wind around the optical axis wraps around the antipode (the rim circle) and
/// must be culled.
bool WrapsFisheyeAntipode(const MeshVertex& a, const MeshVertex& b, const MeshVertex& c);
bool WrapsFisheyeAntipode(const ProxyMesh& mesh, size_t triangle);

/// Builds the view's proxy mesh for the input.
ProxyMesh BuildProxyMesh(const InputMapping& mapping, const View& view, const MeshOptions& options = {});

/// D13's error model, for tests: the screen-space error of drawing the texel point (u, v) inside
/// mesh triangle t (barycentric weights b in texel space) as the rasterizer interpolates it,
/// i.e. the distance between where the triangle draws that texture coordinate and where the
/// point truly projects. Returns a negative value where the point does not project.
double InterpolationError(const ProxyMesh& mesh, const InputMapping& mapping, const View& view, size_t t,
                          const std::array<double, 3>& b);

}  // namespace softcam::raster
