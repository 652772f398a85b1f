#include "raster/proxy_mesh.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/check.h"
#include "core/fp_env.h"
#include "core/math.h"
#include "raster/flat_hash.h"

namespace softcam::raster {

namespace {

// The lattice: root cell (i, j) spans lattice points [i 2^kLatticeBits, (i + 1) 2^kLatticeBits]
// in each axis, so a quadtree may descend kLatticeBits levels below a root. With root cells of
// at most 8 degrees this reaches single texels of inputs up to about 2^25 texels wide, and
// I * W stays below 2^53 (exact in double) for every lattice point.
constexpr int kLatticeBits = 20;
constexpr double kInfinity = std::numeric_limits<double>::infinity();
// D4: float texture-coordinate offsets stay within +-2^12 texels of the level they are sampled at.
constexpr double kMaxOffsetTexels = 4096;

uint64_t CellKey(int depth, int64_t i, int64_t j) {
    return (uint64_t(depth) << 58) | (uint64_t(i) << 29) | uint64_t(j);
}

// IEEE sqrt is correctly rounded on every target; hypot is a libm function (D2).
double Squared(double dx, double dy) { return dx * dx + dy * dy; }
double Distance(double dx, double dy) { return std::sqrt(Squared(dx, dy)); }

struct Cell {
    int depth = 0;
    int64_t i = 0, j = 0;
};

// One screen point, unwrapped across the output seam relative to a reference x.
double Unwrap(double x, double reference, double period) {
    if (period <= 0) return x;
    while (x - reference > 0.5 * period) x -= period;
    while (reference - x > 0.5 * period) x += period;
    return x;
}

class MeshBuilder {
public:
    MeshBuilder(const InputMapping& mapping, const View& view, const MeshOptions& options, ProxyMesh* mesh)
        : mapping_(mapping), view_(view), options_(options), mesh_(*mesh),
          worldToCamera_(glm::transpose(view.cameraToWorld)) {
        const double alpha = view.lens.EffectiveAlpha();
        mesh_.perspective = alpha == 0.0;
        mesh_.outputSeam = alpha == 1.0 && (view.lens.curved == LensType::Spherical ||
                                            view.lens.curved == LensType::Cylindrical);
        mesh_.seamPeriodPixels = mesh_.outputSeam ? dmath::kTwoPi * view.focal : 0.0;
        mesh_.fisheyeRim = alpha == 1.0 && view.lens.curved == LensType::Fisheye;
        cullZ_ = CullThreshold(view);
        period_ = mesh_.seamPeriodPixels;
        cosBoundary_ = dmath::Cos(options.boundaryCellDegrees * kDegrees);
        cosRootCell_ = dmath::Cos(16.0 * kDegrees);
        cosRim_ = dmath::Cos(1.0 / view.focal);
        const double minAngle = 1.0 / (64.0 * view.focal);
        minChord2_ = minAngle * minAngle;

        // Root grid: the angular extent in cells of at most rootCellDegrees on average. The
        // lattice is uniform in texels, so a planar (or tall cylindrical) input's cells are wider
        // in angle near its centre; EvaluateCell splits those before judging them invisible.
        const double cellRadians = options.rootCellDegrees * kDegrees;
        squareRootsU_ = std::max<int64_t>(1, int64_t(std::ceil(mapping.HorizontalExtent() / cellRadians - 1e-9)));
        squareRootsV_ = std::max<int64_t>(1, int64_t(std::ceil(mapping.VerticalExtent() / cellRadians - 1e-9)));
        SetRootAspect(0);
        wrapU_ = mapping.WrapU();
        const double halfPi = dmath::kPi / 2;
        topPole_ = mapping.projection == Projection::Spherical && std::fabs(mapping.top - halfPi) < 1e-12;
        bottomPole_ = mapping.projection == Projection::Spherical && std::fabs(mapping.bottom + halfPi) < 1e-12;
    }

    void Build() {
        // Typical frames make tens of thousands of vertices and cells: growing the containers
        // from empty costs more than the projections. Room for the wide lenses' frames (91,541
        // lattice points at 150 degrees, 1920x1080): growing from 2^15 copied them twice.
        mesh_.vertices.reserve(size_t(1) << 17);
        cellLattices_.reserve(size_t(1) << 15);
        std::vector<Cell> frontier = Roots();
        // The square roots' evaluation chooses the grid's aspect (ChooseRootAspect); another
        // aspect starts again from its own roots, before anything of the square ones is kept.
        bool aspectChosen = !options_.chooseRootAspect;

        // Breadth-first refinement under the global budget: every cell of one depth is decided
        // before any of the next, so the budget cuts evenly and deterministically.
        size_t leafCount = frontier.size();
        // Per frontier cell below the roots: its corners, which are lattice points of its parent
        // (numbered when the parent's were), so that only its five new points are numbered; and
        // its parent's index in the previous depth's frontier.
        std::vector<Corners> inherited;
        std::vector<uint32_t> parents;
        // The previous depth's frontier: each cell's neighbours and its first child's index.
        std::vector<FrontierNeighbours> parentNeighbours;
        std::vector<uint32_t> parentFirstChild;
        while (!frontier.empty()) {
            // The frontier's lattice points (numbered and projected in parallel, NumberLattice),
            // the cells' evaluations (parallel: pure functions), then the decisions (serial).
            // This depth's lattices, kept for the emission (Evaluation::lattice) after the
            // earlier depths': a leaf's triangles take their vertices from it.
            const size_t latticeBase = cellLattices_.size();
            cellLattices_.resize(latticeBase + frontier.size());
            CellLattice* const lattices = cellLattices_.data() + latticeBase;
            // The roots wholly behind the cull threshold (most of a sphere's, in a narrow view) are
            // decided from their nine directions alone, before any of their vertices is made.
            const std::vector<char> behind = inherited.empty() ? RootsBehind(frontier) : std::vector<char>();
            const auto isBehind = [&](size_t k) { return !behind.empty() && behind[k] != 0; };
            std::vector<FrontierNeighbours> neighbours(frontier.size());
            if (inherited.empty()) {
                RootNeighbours(behind, neighbours);
            } else {
                ChildNeighbours(parents, parentNeighbours, parentFirstChild, neighbours);
            }
            NumberLattice(frontier, behind, inherited, neighbours, lattices);
            std::vector<Evaluation> evaluations(frontier.size());
            const bool choosing = !aspectChosen;
            std::vector<AspectLeaves> rootLeaves(choosing ? frontier.size() : 0);
            tbb::parallel_for(tbb::blocked_range<size_t>(0, frontier.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
                ScopedFpEnvironment fp;
                TestErrors errors;
                for (size_t k = r.begin(); k < r.end(); ++k) {
                    if (isBehind(k)) {
                        evaluations[k].culled = true;  // as EvaluateCell culls it: no visible point
                        if (choosing) rootLeaves[k] = RootLeaves(evaluations[k], errors, true);
                        continue;
                    }
                    evaluations[k] = EvaluateCell(frontier[k], lattices[k], choosing ? &errors : nullptr);
                    if (choosing) rootLeaves[k] = RootLeaves(evaluations[k], errors, false);
                }
            });
            if (choosing) {
                aspectChosen = true;
                const int aspect = ChooseRootAspect(rootLeaves);
                if (aspect != 0) {
                    SetRootAspect(aspect);
                    mesh_.vertices.clear();
                    cellLattices_.clear();
                    latticeTerms_.unit = 0;
                    centroidTerms_.depth = -1;
                    frontier = Roots();
                    leafCount = frontier.size();
                    continue;
                }
            }
            std::vector<size_t> splitting;  // indices into frontier
            std::vector<uint32_t> firstChild(frontier.size(), kNoCell);
            for (size_t k = 0; k < frontier.size(); ++k) {
                const Cell& c = frontier[k];
                Evaluation& e = evaluations[k];
                if (!isBehind(k)) e.lattice = uint32_t(latticeBase + k);
                evaluated_.TryEmplace(Key(c), e);
                if (e.culled) culled_.Insert(Key(c));
                if (e.split) {
                    firstChild[k] = uint32_t(4 * splitting.size());
                    splitting.push_back(k);
                }
            }
            if (splitting.empty()) break;
            if (leafCount + 3 * splitting.size() > options_.maxCells) {
                mesh_.stats.budgetReached = true;
                break;
            }
            leafCount += 3 * splitting.size();
            std::vector<Cell> next;
            std::vector<Corners> nextCorners;
            std::vector<uint32_t> nextParents;
            next.reserve(4 * splitting.size());
            nextCorners.reserve(4 * splitting.size());
            nextParents.reserve(4 * splitting.size());
            for (const size_t k : splitting) {
                const Cell& c = frontier[k];
                split_.Insert(Key(c));
                for (int child = 0; child < 4; ++child) {
                    next.push_back(Child(c, child));
                    nextCorners.push_back(ChildCorners(lattices[k], child));
                    nextParents.push_back(uint32_t(k));
                }
            }
            frontier = std::move(next);
            inherited = std::move(nextCorners);
            parents = std::move(nextParents);
            parentNeighbours = std::move(neighbours);
            parentFirstChild = std::move(firstChild);
        }
        BalanceAndEmit();
    }

private:
    struct Evaluation {
        static constexpr uint32_t kNoLattice = ~uint32_t{0};
        bool culled = false;
        bool split = false;
        uint32_t lattice = kNoLattice;  ///< its lattice in cellLattices_ (none: decided without one)
        double error = 0;
    };

    // The cell's nine lattice vertices: corners c00 c10 c01 c11, edge midpoints top, bottom,
    // left, right, and the centre.
    using CellLattice = std::array<uint32_t, 9>;
    using Corners = std::array<uint32_t, 4>;  ///< c00 c10 c01 c11

    static uint64_t Key(const Cell& c) { return CellKey(c.depth, c.i, c.j); }
    static Cell Child(const Cell& c, int k) { return {c.depth + 1, 2 * c.i + (k & 1), 2 * c.j + (k >> 1)}; }
    int64_t Step(const Cell& c) const { return int64_t(1) << (kLatticeBits - c.depth); }

    double LatticeU(int64_t I) const { return double(I) * double(mapping_.width) / double(spanI_); }
    double LatticeV(int64_t J) const { return double(J) * double(mapping_.height) / double(spanJ_); }

    // The world direction of a lattice point: the input seam and the poles are copies (D11).
    Vec3 LatticeDirection(int64_t I, int64_t J) const {
        if (wrapU_ && I == spanI_) I = 0;
        if (topPole_ && J == 0) return mapping_.pose * Vec3(0, 1, 0);
        if (bottomPole_ && J == spanJ_) return mapping_.pose * Vec3(0, -1, 0);
        const int64_t unit = latticeTerms_.unit;
        if (unit != 0 && I % unit == 0 && J % unit == 0) {
            return mapping_.DirectionFromTerms(latticeTerms_.columns[size_t(I / unit)],
                                               latticeTerms_.rows[size_t(J / unit)]);
        }
        return mapping_.TexelToDirection(LatticeU(I), LatticeV(J));
    }

    // The mapping's column and row terms (InputMapping::ColumnTerms, RowTerms) of a depth's
    // lattice points and of its cells' centroid test points, worked out once per depth: a
    // level's points share a few thousand columns and rows, and evaluating the trigonometry
    // twice per point and per test point was a third of the projections' time. The same bits
    // as TexelToDirection (InputMapping's contract). Only where the grid is not much larger than
    // the points that use it (a deep level refines a few cells at a singular point).
    struct LatticeTerms {
        int64_t unit = 0;  ///< columns[k] holds lattice column k * unit; 0: none
        std::vector<InputMapping::AxisTerms> columns, rows;
    };
    // A cell's two triangle centroids along one axis, from its edges' coordinates c0 and c1: a
    // the one nearer c1, b the one nearer c0. EvaluateCell's test points and PrepareTerms' tables
    // take them from here, so that both have the same bits.
    struct Centroids {
        double a, b;
    };
    static Centroids CentroidsOf(double c0, double c1) { return {(c0 + 2 * c1) / 3, (2 * c0 + c1) / 3}; }
    struct CentroidTerms {
        int depth = -1;  ///< the cells' depth; -1: none
        /// Per cell column i (row j) at that depth: the terms of the two centroids' u (v).
        std::vector<InputMapping::AxisTerms> columnA, columnB, rowA, rowB;
    };
    void PrepareTerms(int depth, size_t points) {
        if (centroidTerms_.depth == depth) return;  // the roots' terms, prepared by RootsBehind
        const int64_t unit = Step(Cell{depth, 0, 0}) / 2;
        const size_t columns = size_t(spanI_ / unit) + 1, rows = size_t(spanJ_ / unit) + 1;
        latticeTerms_.unit = 0;
        centroidTerms_.depth = -1;
        if (unit == 0 || columns + rows > 2 * points + 64) return;
        latticeTerms_.columns.resize(columns);
        latticeTerms_.rows.resize(rows);
        const int64_t s = 2 * unit;  // the cells' side
        const size_t cellColumns = size_t(spanI_ / s), cellRows = size_t(spanJ_ / s);
        centroidTerms_.columnA.resize(cellColumns);
        centroidTerms_.columnB.resize(cellColumns);
        centroidTerms_.rowA.resize(cellRows);
        centroidTerms_.rowB.resize(cellRows);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, columns + rows, 256), [&](const tbb::blocked_range<size_t>& r) {
            ScopedFpEnvironment fp;
            for (size_t k = r.begin(); k < r.end(); ++k) {
                if (k < columns) {
                    latticeTerms_.columns[k] = mapping_.ColumnTerms(LatticeU(int64_t(k) * unit));
                    if (k < cellColumns) {
                        const Centroids u = CentroidsOf(LatticeU(int64_t(k) * s), LatticeU(int64_t(k + 1) * s));
                        centroidTerms_.columnA[k] = mapping_.ColumnTerms(u.a);
                        centroidTerms_.columnB[k] = mapping_.ColumnTerms(u.b);
                    }
                    continue;
                }
                const size_t j = k - columns;
                latticeTerms_.rows[j] = mapping_.RowTerms(LatticeV(int64_t(j) * unit));
                if (j < cellRows) {
                    const Centroids v = CentroidsOf(LatticeV(int64_t(j) * s), LatticeV(int64_t(j + 1) * s));
                    centroidTerms_.rowA[j] = mapping_.RowTerms(v.b);
                    centroidTerms_.rowB[j] = mapping_.RowTerms(v.a);
                }
            }
        });
        latticeTerms_.unit = unit;
        centroidTerms_.depth = depth;
    }

    // Per root cell: 1 where EvaluateCell would cull it for having no visible point while small
    // enough to be judged by its nine (alpha < 1: every point's camera Z at or below the cull
    // threshold, or not finite), worked out from the same directions with the same operations
    // (ProjectLattice, ProjectDirection, AngularSize), so the decision is the same; none of
    // its vertices is made. Its vertices are never needed: a culled leaf is neither balanced
    // nor emitted, and neighbours make their own. Empty where nothing is culled (alpha = 1).
    std::vector<char> RootsBehind(const std::vector<Cell>& roots) {
        if (!(view_.lens.EffectiveAlpha() < 1.0)) return {};
        PrepareTerms(0, 9 * roots.size());
        std::vector<char> behind(roots.size(), 0);
        // In parallel (pure functions of the roots; 2,070 roots of the perspective view took
        // 0.12 ms serially).
        tbb::parallel_for(tbb::blocked_range<size_t>(0, roots.size(), 128), [&](const tbb::blocked_range<size_t>& r) {
            ScopedFpEnvironment fp;  // R23 on every worker
            for (size_t k = r.begin(); k < r.end(); ++k) {
                const Cell& c = roots[k];
                const int64_t s = Step(c), I0 = c.i * s, J0 = c.j * s;
                Vec3 corner[4];
                bool anyVisible = false;
                for (int p = 0; p < 9 && !anyVisible; ++p) {
                    const Vec3 d = worldToCamera_ * LatticeDirection(I0 + (p % 3) * (s / 2), J0 + (p / 3) * (s / 2));
                    const bool finite = std::isfinite(d.x) && std::isfinite(d.y) && std::isfinite(d.z);
                    anyVisible = finite && d.z > cullZ_;
                    if (p == 0) corner[0] = d;
                    if (p == 2) corner[1] = d;
                    if (p == 6) corner[2] = d;
                    if (p == 8) corner[3] = d;
                }
                if (anyVisible) continue;
                behind[k] = AngularSizeOf(corner[0], corner[1], corner[2], corner[3]) >= cosRootCell_;
            }
        });
        return behind;
    }

    // The root grid: the square one (cells of at most rootCellDegrees of extent on average,
    // squareRootsU_ x squareRootsV_) with 2^aspect times as many rows (aspect > 0) or 2^-aspect
    // times as many columns (aspect < 0).
    std::pair<int64_t, int64_t> RootGrid(int aspect) const {
        return {aspect < 0 ? squareRootsU_ << -aspect : squareRootsU_, aspect > 0 ? squareRootsV_ << aspect : squareRootsV_};
    }
    void SetRootAspect(int aspect) {
        SOFTCAM_CHECK(RootAspectFits(aspect));
        std::tie(rootsU_, rootsV_) = RootGrid(aspect);
        spanI_ = rootsU_ << kLatticeBits;
        spanJ_ = rootsV_ << kLatticeBits;
        mesh_.stats.rootAspect = aspect;
    }
    // Whether the grid of that aspect keeps every cell's indices within CellKey's 29 bits at the
    // deepest depth, and its roots within a quarter of the refinement's budget.
    bool RootAspectFits(int aspect) const {
        const auto [u, v] = RootGrid(aspect);
        constexpr int64_t kKeyLimit = int64_t(1) << 29;
        return (u << (kLatticeBits - 1)) < kKeyLimit && (v << (kLatticeBits - 1)) < kKeyLimit &&
               size_t(u * v) <= options_.maxCells / 4;
    }
    std::vector<Cell> Roots() {
        std::vector<Cell> roots;
        roots.reserve(size_t(rootsU_ * rootsV_));
        for (int64_t j = 0; j < rootsV_; ++j)
            for (int64_t i = 0; i < rootsU_; ++i) roots.push_back({0, i, j});
        mesh_.stats.rootCells = roots.size();
        return roots;
    }

    /// A cell's seven test points' errors as (dx, dy) in pixels, in EvaluateCell's order (the
    /// top, bottom, left and right edges' midpoints, the centre, the two centroids); Inf where
    /// unknown.
    using TestErrors = std::array<double, 14>;

    // The root grid's aspect, from the square roots' errors (MeshOptions::chooseRootAspect;
    // RootLeaves, ChooseRootAspect).
    // Over a cell with parameters (s, t) in [0, 1]^2, a quadratic map P misses by Q_ss / 8 at
    // the midpoints of the edges along s, by Q_tt / 8 at those along t and by
    // (Q_ss + 2 Q_st + Q_tt) / 8 at the diagonal's midpoint: so each root's errors give its
    // second derivatives, and from those the depth at which the cells of a root of another
    // aspect would meet the bound (their sides scale Q_ss, Q_st and Q_tt by the squares and the
    // product). The estimate is 2^|aspect| roots of 4^depth leaves each, summed over the
    // visible roots, and the roots themselves; roots whose model wants 8 levels or more (near a lens's singular point,
    // where the map is not quadratic at this scale) do not count. Another aspect is taken only
    // where it needs under 0.8 of the square grid's leaves. It changes how many cells meet the
    // bound, never the bound: every cell is checked as before. Candidates: up to 8 times the rows
    // (a cylindrical lens curves only along its axis) and twice the columns (measured on the
    // sample's views, docs/rasterizer.md).
    static constexpr int kFewestRows = -1, kMostRows = 3;  ///< the candidate aspects
    /// Per candidate aspect (kFewestRows first): the leaves a square root's area would take.
    using AspectLeaves = std::array<double, kMostRows - kFewestRows + 1>;

    // One square root's share of ChooseRootAspect's estimate (in the evaluation's parallel
    // loop): itself (about a leaf's cost; a tenth of that when behind, decided without
    // vertices), and where its errors model it, the leaves of its area at each aspect.
    AspectLeaves RootLeaves(const Evaluation& e, const TestErrors& t, bool behind) const {
        constexpr int kMaxDepth = 8;
        AspectLeaves leaves;
        for (int aspect = kFewestRows; aspect <= kMostRows; ++aspect) {
            leaves[size_t(aspect - kFewestRows)] = std::ldexp(behind ? 0.125 : 1.0, std::abs(aspect));
        }
        if (behind || e.culled || !std::isfinite(e.error)) return leaves;
        for (const double x : t) {
            if (!std::isfinite(x)) return leaves;
        }
        // Q_ss from the top and bottom edges, Q_tt from the left and right ones (averaged),
        // Q_st from the centre.
        const double ssX = -4 * (t[0] + t[2]), ssY = -4 * (t[1] + t[3]);
        const double ttX = -4 * (t[4] + t[6]), ttY = -4 * (t[5] + t[7]);
        const double stX = 0.5 * (-8 * t[8] - ssX - ttX), stY = 0.5 * (-8 * t[9] - ssY - ttY);
        const double ss = Distance(ssX, ssY), tt = Distance(ttX, ttY);
        // The largest of the three errors of a cell of sides (a, b) of the root's.
        const auto error = [&](double a, double b) {
            const double diagonal = Distance(ssX * a * a + 2 * stX * a * b + ttX * b * b,
                                             ssY * a * a + 2 * stY * a * b + ttY * b * b);
            return std::max({ss * a * a, tt * b * b, diagonal}) / 8;
        };
        // The curved lenses' bound where they minify (EvaluateCell: magnified cells may take up
        // to maxErrorPixels; the estimate does not work out rho).
        const double bound = mesh_.perspective ? options_.maxErrorPixels
                                               : std::min(options_.maxErrorPixels, options_.maxErrorPixelsMinified);
        AspectLeaves model;
        for (int aspect = kFewestRows; aspect <= kMostRows; ++aspect) {
            const double a0 = aspect < 0 ? std::ldexp(1.0, aspect) : 1.0, b0 = aspect > 0 ? std::ldexp(1.0, -aspect) : 1.0;
            int depth = 0;
            while (depth < kMaxDepth && error(std::ldexp(a0, -depth), std::ldexp(b0, -depth)) > bound) ++depth;
            if (depth == kMaxDepth) return leaves;  // not quadratic at this scale: no say
            model[size_t(aspect - kFewestRows)] = std::ldexp(1.0, std::abs(aspect) + 2 * depth);
        }
        for (size_t a = 0; a < leaves.size(); ++a) leaves[a] += model[a];
        return leaves;
    }

    // The roots' estimates summed in root order, and the aspect they choose (among those that
    // fit, RootAspectFits).
    int ChooseRootAspect(const std::vector<AspectLeaves>& roots) const {
        AspectLeaves total{};
        for (const AspectLeaves& r : roots) {
            for (size_t a = 0; a < total.size(); ++a) total[a] += r[a];
        }
        const auto leaves = [&](int aspect) { return total[size_t(aspect - kFewestRows)]; };
        int best = 0;
        for (int aspect = kFewestRows; aspect <= kMostRows; ++aspect) {
            if (RootAspectFits(aspect) && leaves(aspect) < leaves(best)) best = aspect;
        }
        return leaves(best) < 0.8 * leaves(0) ? best : 0;
    }

    // The lattice's numbering. A cell's nine points are numbered in CellLattice's order (its
    // slots), cell after cell in frontier order, each point the first time a cell has it: the
    // numbering one serial walk with an index of the points would give, for any thread count.
    // Where a point first appears, at the coarsest depth whose lattice has it, it is one cell's
    // centre, or the midpoint of the edge two cells of that depth share, or (a root's corner)
    // a corner of up to four roots; no other cell of that depth has it, and deeper cells only
    // have it as a corner, taken from their parent (ChildCorners). So a frontier needs no index
    // of the points: each cell knows which of its points an earlier cell of the frontier has
    // from its neighbours along its edges.
    static constexpr uint32_t kNoCell = ~uint32_t{0};
    /// A frontier cell's neighbours of its own depth in the frontier (side 0 left, 1 right, 2
    /// top, 3 bottom, as Neighbour), kNoCell where there is none. None wraps across a 360-degree
    /// input's seam: column spanI_ is a point of its own, a copy of column 0 (D11).
    using FrontierNeighbours = std::array<uint32_t, 4>;
    // The slots of CellLattice: c00 c10 c01 c11, top, bottom, left, right, centre; slot s lies
    // kSlotColumn[s] and kSlotRow[s] half sides from the cell's c00.
    static constexpr int kTop = 4, kBottom = 5, kLeft = 6, kRight = 7, kCentre = 8;
    static constexpr int kSlotColumn[9] = {0, 2, 0, 2, 1, 1, 0, 2, 1}, kSlotRow[9] = {0, 0, 2, 2, 0, 2, 1, 1, 1};

    void RootNeighbours(const std::vector<char>& behind, std::vector<FrontierNeighbours>& out) const {
        const auto root = [&](int64_t i, int64_t j) {
            if (i < 0 || i >= rootsU_ || j < 0 || j >= rootsV_) return kNoCell;
            const size_t k = size_t(j * rootsU_ + i);
            return !behind.empty() && behind[k] != 0 ? kNoCell : uint32_t(k);
        };
        for (int64_t j = 0; j < rootsV_; ++j) {
            for (int64_t i = 0; i < rootsU_; ++i) {
                out[size_t(j * rootsU_ + i)] = {root(i - 1, j), root(i + 1, j), root(i, j - 1), root(i, j + 1)};
            }
        }
    }

    // Child ch (x = ch & 1, y = ch >> 1) of a cell is the neighbour of its siblings, and of the
    // children of its parent's neighbours along the parent's sides.
    static void ChildNeighbours(const std::vector<uint32_t>& parents, const std::vector<FrontierNeighbours>& parentNeighbours,
                                const std::vector<uint32_t>& parentFirstChild, std::vector<FrontierNeighbours>& out) {
        for (size_t k = 0; k < parents.size(); ++k) {
            const uint32_t first = uint32_t(k & ~size_t(3));
            const int ch = int(k & 3), x = ch & 1, y = ch >> 1;
            const FrontierNeighbours& p = parentNeighbours[parents[k]];
            // Child `facing` of the parent's neighbour on `side`.
            const auto across = [&](int side, int facing) {
                const uint32_t q = p[size_t(side)];
                if (q == kNoCell || parentFirstChild[q] == kNoCell) return kNoCell;
                return parentFirstChild[q] + uint32_t(facing);
            };
            out[k] = {x == 1 ? first + uint32_t(ch - 1) : across(0, ch + 1),
                      x == 0 ? first + uint32_t(ch + 1) : across(1, ch - 1),
                      y == 1 ? first + uint32_t(ch - 2) : across(2, ch + 2),
                      y == 0 ? first + uint32_t(ch + 2) : across(3, ch - 2)};
        }
    }

    // Which cell of the frontier numbers slot `slot` of cell k, and in which of its slots.
    struct SlotOwner {
        uint32_t cell;
        int slot;
    };
    SlotOwner OwnerOf(size_t k, int slot, bool roots, const std::vector<char>& behind,
                      const std::vector<FrontierNeighbours>& neighbours) const {
        if (roots) {
            // The roots around the point, in frontier (row) order; the first one made numbers it.
            // Positions in half-cells: slot s of root (i, j) lies at (2 i + column, 2 j + row).
            static constexpr int kSlotAt[3][3] = {{0, kTop, 1}, {kLeft, kCentre, kRight}, {2, kBottom, 3}};
            const int64_t i = int64_t(k) % rootsU_, j = int64_t(k) / rootsU_;
            const int64_t A = 2 * i + kSlotColumn[slot], B = 2 * j + kSlotRow[slot];
            for (int64_t jj = std::max<int64_t>(0, (B - 1) / 2); jj <= std::min(rootsV_ - 1, B / 2); ++jj) {
                for (int64_t ii = std::max<int64_t>(0, (A - 1) / 2); ii <= std::min(rootsU_ - 1, A / 2); ++ii) {
                    const size_t r = size_t(jj * rootsU_ + ii);
                    if (!behind.empty() && behind[r] != 0) continue;
                    return {uint32_t(r), kSlotAt[B - 2 * jj][A - 2 * ii]};
                }
            }
            SOFTCAM_CHECK(false);  // cell k itself has the point
        }
        // An edge's midpoint: the neighbour across the edge has it in the facing slot.
        static constexpr int kSide[9] = {-1, -1, -1, -1, 2, 3, 0, 1, -1};
        static constexpr int kFacing[9] = {-1, -1, -1, -1, kBottom, kTop, kRight, kLeft, -1};
        if (kSide[slot] >= 0) {
            const uint32_t n = neighbours[k][size_t(kSide[slot])];
            if (n != kNoCell && n < k) return {n, kFacing[slot]};
        }
        return {uint32_t(k), slot};
    }

    // Numbers, makes and projects the frontier's new lattice points (in parallel: which cell
    // numbers which point is known from the neighbours alone, and how many points come before
    // a cell's from a prefix sum), and writes each cell's lattice.
    void NumberLattice(const std::vector<Cell>& frontier, const std::vector<char>& behind,
                       const std::vector<Corners>& inherited, const std::vector<FrontierNeighbours>& neighbours,
                       CellLattice* lattices) {
        const bool roots = inherited.empty();
        const size_t n = frontier.size();
        const auto isBehind = [&](size_t k) { return !behind.empty() && behind[k] != 0; };
        // Per cell: the slots it numbers (a bit each) and, after the sum, its first number.
        std::vector<uint16_t> owned(n, 0);
        std::vector<uint32_t> first(n, 0);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t k = r.begin(); k < r.end(); ++k) {
                if (isBehind(k)) continue;
                unsigned bits = 0;
                for (int slot = roots ? 0 : kTop; slot < 9; ++slot) {
                    if (OwnerOf(k, slot, roots, behind, neighbours).cell == k) bits |= 1u << slot;
                }
                owned[k] = uint16_t(bits);
            }
        });
        uint32_t total = uint32_t(mesh_.vertices.size());
        for (size_t k = 0; k < n; ++k) {
            first[k] = total;
            total += uint32_t(std::popcount(unsigned(owned[k])));
        }
        const size_t made = mesh_.vertices.size();
        mesh_.vertices.resize(total);
        PrepareTerms(frontier[0].depth, total - made);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
            ScopedFpEnvironment fp;  // R23 on every worker
            for (size_t k = r.begin(); k < r.end(); ++k) {
                if (isBehind(k)) continue;
                const Cell& c = frontier[k];
                const int64_t s = Step(c), I0 = c.i * s, J0 = c.j * s;
                CellLattice& lattice = lattices[k];
                for (int slot = 0; slot < 9; ++slot) {
                    if (!roots && slot < kTop) {
                        lattice[size_t(slot)] = inherited[k][size_t(slot)];
                        continue;
                    }
                    const SlotOwner o = OwnerOf(k, slot, roots, behind, neighbours);
                    const uint32_t id =
                        first[o.cell] + uint32_t(std::popcount(unsigned(owned[o.cell]) & ((1u << o.slot) - 1)));
                    lattice[size_t(slot)] = id;
                    if (o.cell == k) {
                        const auto [I, J] = SlotPoint(I0, J0, s, slot);
                        mesh_.vertices[id] = ProjectLattice(I, J);
                    }
                }
            }
        });
    }

    // The lattice point in slot `slot` of the cell at (I0, J0) with side s.
    static std::pair<int64_t, int64_t> SlotPoint(int64_t I0, int64_t J0, int64_t s, int slot) {
        return {I0 + kSlotColumn[slot] * (s / 2), J0 + kSlotRow[slot] * (s / 2)};
    }

    // The vertex of lattice point (I, J) if a cell has made it: from the lattice of a cell of the
    // depth the point first appears at (the numbering's comment above), found by its key.
    bool FindVertex(int64_t I, int64_t J, uint32_t* id) const {
        const auto from = [&](int depth, int64_t i, int64_t j, int slot) {
            if (i < 0 || j < 0 || i >= (rootsU_ << depth) || j >= (rootsV_ << depth)) return false;
            const Evaluation* e = evaluated_.Find(CellKey(depth, i, j));
            if (e == nullptr || e->lattice == Evaluation::kNoLattice) return false;
            *id = cellLattices_[e->lattice][size_t(slot)];
            return true;
        };
        const int zeros = std::countr_zero(uint64_t(I) | uint64_t(J));  // 64 for (0, 0)
        if (zeros >= kLatticeBits) {
            const int64_t i = I >> kLatticeBits, j = J >> kLatticeBits;  // a corner of the roots around
            return from(0, i - 1, j - 1, 3) || from(0, i, j - 1, 2) || from(0, i - 1, j, 1) || from(0, i, j, 0);
        }
        const int depth = kLatticeBits - 1 - zeros;
        const int64_t s = int64_t(2) << zeros, i = I / s, j = J / s;
        const bool oddI = ((I >> zeros) & 1) != 0, oddJ = ((J >> zeros) & 1) != 0;
        if (oddI && oddJ) return from(depth, i, j, kCentre);
        if (oddI) return from(depth, i, j, kTop) || from(depth, i, j - 1, kBottom);
        return from(depth, i, j, kLeft) || from(depth, i - 1, j, kRight);
    }

    // The vertex of lattice point (I, J), made and projected on first use (the balance's cells;
    // the frontiers' are NumberLattice's).
    uint32_t Vertex(int64_t I, int64_t J) {
        uint32_t id;
        if (FindVertex(I, J, &id)) return id;
        mesh_.vertices.push_back(ProjectLattice(I, J));
        return uint32_t(mesh_.vertices.size() - 1);
    }

    // A pure function of (I, J): the same bits whichever cell or thread asks.
    MeshVertex ProjectLattice(int64_t I, int64_t J) const {
        MeshVertex v;
        v.u = LatticeU(I);
        v.v = LatticeV(J);
        const Vec3 camera = worldToCamera_ * LatticeDirection(I, J);
        // The longitude a vertex on the lens's pole takes: its own column's (D11), from a point a
        // little way down (or up) the column. Only the pure spherical lens has such a pole.
        if (mesh_.outputSeam && camera.x * camera.x + camera.z * camera.z < 1e-20) {
            const double dv = double(mapping_.height) / double(spanJ_);
            const double hintV = J == spanJ_ ? LatticeV(J) - dv : LatticeV(J) + dv;
            // The seam column's hint is column 0's too: a copy, never recomputed (D11).
            const int64_t column = wrapU_ && I == spanI_ ? 0 : I;
            const Vec3 hint = worldToCamera_ * mapping_.TexelToDirection(LatticeU(column), hintV);
            ProjectDirection(view_, cullZ_, camera, &hint, &v);
        } else {
            ProjectDirection(view_, cullZ_, camera, nullptr, &v);
        }
        return v;
    }

    // Screen position of a homogeneous sum of vertices, unwrapped around the first vertex's x.
    bool Drawn(std::initializer_list<uint32_t> ids, double* x, double* y) const {
        const MeshVertex& ref = mesh_.vertices[*ids.begin()];
        double sx = 0, sy = 0, sw = 0;
        for (uint32_t id : ids) {
            const MeshVertex& v = mesh_.vertices[id];
            if (v.status != VertexStatus::Visible) return false;
            sx += Unwrap(v.x, ref.x, period_ * v.w);
            sy += v.y;
            sw += v.w;
        }
        if (!(sw > 0)) return false;
        *x = sx / sw;
        *y = sy / sw;
        return true;
    }

    // The true screen position of texel point (u, v).
    bool Truth(double u, double v, double referenceX, double* x, double* y) const {
        return TruthOf(mapping_.TexelToDirection(u, v), referenceX, x, y);
    }
    bool TruthOf(const Vec3& world, double referenceX, double* x, double* y) const {
        MeshVertex p;
        ProjectDirection(view_, cullZ_, worldToCamera_ * world, nullptr, &p);
        if (p.status != VertexStatus::Visible || !(p.w > 0)) return false;
        *x = Unwrap(p.x / p.w, referenceX, period_);
        *y = p.y / p.w;
        return true;
    }

    // Evaluations are remembered: the balance's final round emits each leaf from its evaluation.
    Evaluation Evaluate(const Cell& c) {
        if (const Evaluation* found = evaluated_.Find(Key(c))) return *found;
        const CellLattice lattice = Lattice(c);
        Evaluation e = EvaluateCell(c, lattice);
        e.lattice = uint32_t(cellLattices_.size());
        cellLattices_.push_back(lattice);
        evaluated_.TryEmplace(Key(c), e);
        return e;
    }

    // Its points found or made in slot order (the balance's cells; the frontiers' are
    // NumberLattice's, which numbers them in the same order).
    CellLattice Lattice(const Cell& c) {
        const int64_t s = Step(c), I0 = c.i * s, J0 = c.j * s;
        CellLattice lattice;
        for (int slot = 0; slot < 9; ++slot) {
            const auto [I, J] = SlotPoint(I0, J0, s, slot);
            lattice[size_t(slot)] = Vertex(I, J);
        }
        return lattice;
    }
    // Child k's corners among its parent's lattice points, a 3x3 grid: c00 top c10 / left centre
    // right / c01 bottom c11.
    static Corners ChildCorners(const CellLattice& parent, int k) {
        const uint32_t grid[3][3] = {{parent[0], parent[4], parent[1]},
                                     {parent[6], parent[8], parent[7]},
                                     {parent[2], parent[5], parent[3]}};
        const int x = k & 1, y = k >> 1;
        return {grid[y][x], grid[y][x + 1], grid[y + 1][x], grid[y + 1][x + 1]};
    }

    // Read-only: safe to run for many cells at once once their vertices are projected.
    // With testErrors: each test point's error (TestErrors), where the cell has nine visible
    // points and its test points are reached.
    Evaluation EvaluateCell(const Cell& c, const CellLattice& lattice, TestErrors* testErrors = nullptr) const {
        if (testErrors) testErrors->fill(kInfinity);
        Evaluation e;
        const int64_t s = Step(c), I0 = c.i * s, J0 = c.j * s, I1 = I0 + s, J1 = J0 + s;
        const int64_t Im = I0 + s / 2, Jm = J0 + s / 2;
        const uint32_t c00 = lattice[0], c10 = lattice[1], c01 = lattice[2], c11 = lattice[3];
        // Cells may go below a texel (a lens singularity needs cells proportional to their
        // distance from it), but not below 1/64 pixel at the view centre's scale: at a
        // singular point itself (the spherical lens's pole, the fisheye's antipode) the error
        // does not shrink with the cell, and that is where refinement stops.
        // (Children one level short of the lattice's last still have midpoints to test.)
        const bool canSplit = c.depth + 1 < kLatticeBits && Chord2(c00, c11) > minChord2_ && Chord2(c10, c01) > minChord2_;
        int visible = 0, invalid = 0;
        for (uint32_t id : lattice) {
            visible += mesh_.vertices[id].status == VertexStatus::Visible;
            invalid += mesh_.vertices[id].status == VertexStatus::Invalid;
        }
        // Judging a cell by its nine points is only safe when every point of it lies within the
        // cull margin (4 degrees) of one of them, i.e. its diagonals are at most 16 degrees: root
        // cells are 8 degrees of extent on average, but the lattice is uniform in texels, and a
        // planar or tall cylindrical input's central cells can be much wider in angle.
        const bool smallEnough = AngularSize(c00, c10, c01, c11) >= cosRootCell_;
        if (visible == 0) {
            if (smallEnough) {
                e.culled = true;
            } else {
                e.error = kInfinity;
                e.split = canSplit;
            }
            return e;
        }
        if (visible < 9) {
            // Its visible points all far off screen on one side (near the cylinder lens's poles,
            // beyond the cull threshold's margin): culled like a visible cell would be.
            if (smallEnough && ValidPointsOffScreen(lattice)) {
                e.culled = true;
                return e;
            }
            // Straddles the cull threshold or the lens's domain: refine to small cells, so that
            // culling (or clipping) whole triangles there leaves no hole on screen. The cull
            // threshold lies 4 degrees outside the view, so half a degree will do there; the
            // lens's rim is on screen, so cells there go down to a pixel.
            e.error = kInfinity;
            const double cosLimit = invalid > 0 ? std::max(cosBoundary_, cosRim_) : cosBoundary_;
            e.split = canSplit && AngularSize(c00, c10, c01, c11) < cosLimit;
            return e;
        }

        // D13's error model: seven test points, where the rasterizer draws each one's texture
        // coordinate against where it truly projects.
        const MeshVertex& v00 = mesh_.vertices[c00];
        const double uM = LatticeU(Im), vM = LatticeV(Jm);
        const double u0 = LatticeU(I0), u1 = LatticeU(I1), w0 = LatticeV(J0), w1 = LatticeV(J1);
        const Centroids cu = CentroidsOf(u0, u1), cv = CentroidsOf(w0, w1);
        // The edge midpoints and the centre are lattice points, already projected (`truth`);
        // the two centroids are not.
        constexpr uint32_t kNone = ~0u;
        struct Test {
            std::initializer_list<uint32_t> ids;
            uint32_t truth;
            double u, v;
        };
        const Test tests[7] = {
            {{c00, c10}, lattice[4], uM, w0},
            {{c01, c11}, lattice[5], uM, w1},
            {{c00, c01}, lattice[6], u0, vM},
            {{c10, c11}, lattice[7], u1, vM},
            {{c00, c11}, lattice[8], uM, vM},
            {{c00, c10, c11}, kNone, cu.a, cv.b},
            {{c00, c11, c01}, kNone, cu.b, cv.a},
        };
        double minX = kInfinity, maxX = -kInfinity, minY = kInfinity, maxY = -kInfinity;
        double error2 = 0;  // the largest squared distance
        for (const Test& t : tests) {
            double dx, dy, tx, ty;
            bool known = Drawn(t.ids, &dx, &dy);
            if (known && t.truth != kNone) {
                const MeshVertex& p = mesh_.vertices[t.truth];
                tx = Unwrap(p.x / p.w, dx, period_), ty = p.y / p.w;
            } else if (known) {
                // The two centroids (tests 5 and 6), from the depth's terms where prepared.
                const bool first = &t == &tests[5];
                if (centroidTerms_.depth == c.depth) {
                    const CentroidTerms& ct = centroidTerms_;
                    const Vec3 world = mapping_.DirectionFromTerms(first ? ct.columnA[size_t(c.i)] : ct.columnB[size_t(c.i)],
                                                                   first ? ct.rowA[size_t(c.j)] : ct.rowB[size_t(c.j)]);
                    known = TruthOf(world, dx, &tx, &ty);
                } else {
                    known = Truth(t.u, t.v, dx, &tx, &ty);
                }
            }
            if (!known) {
                error2 = kInfinity;
                continue;
            }
            error2 = std::max(error2, Squared(tx - dx, ty - dy));
            if (testErrors) {
                const size_t index = size_t(&t - tests);
                (*testErrors)[2 * index] = tx - dx;
                (*testErrors)[2 * index + 1] = ty - dy;
            }
            minX = std::min({minX, dx, tx}), maxX = std::max({maxX, dx, tx});
            minY = std::min({minY, dy, ty}), maxY = std::max({maxY, dy, ty});
        }
        // The largest distance, one square root: sqrt is monotonic and correctly rounded, so
        // this is the largest Distance bit for bit (seven dependent square roots were a third of
        // a cell's evaluation).
        e.error = std::sqrt(error2);
        for (uint32_t id : lattice) {
            const MeshVertex& v = mesh_.vertices[id];
            const double x = Unwrap(v.x / v.w, v00.x / v00.w, period_), y = v.y / v.w;
            minX = std::min(minX, x), maxX = std::max(maxX, x);
            minY = std::min(minY, y), maxY = std::max(maxY, y);
        }
        if (std::isfinite(e.error)) {
            // Off screen, even allowing for the curvature the error measures (but no more than
            // half the cell's own extent: the eleven points sampled bound its image that well,
            // and a cell far beyond the screen, near the cylinder's poles say, keeps a huge
            // error): culled. (Near the output seam a cell may show on the other side too.)
            const double margin = 2 + std::min(2 * e.error, 0.5 * std::max(maxX - minX, maxY - minY));
            const auto offScreen = [&](double shift) {
                return maxX + shift < -margin || minX + shift > view_.width + margin ||
                       maxY < -margin || minY > view_.height + margin;
            };
            if (offScreen(0) && (period_ == 0 || (offScreen(period_) && offScreen(-period_)))) {
                e.culled = true;
                return e;
            }
        }
        // Screen-linear lenses: within maxErrorPixelsMinified of the sampled level's texels, in
        // pixels min(maxErrorPixels, maxErrorPixelsMinified / min(1, rho)) (MeshOptions).
        const double minified = options_.maxErrorPixelsMinified;
        const bool overBound =
            e.error > options_.maxErrorPixels ||
            (!mesh_.perspective && e.error > minified &&
             !(e.error * e.error * LodScale2(c, lattice) <= minified * minified));
        e.split = canSplit && (overBound || OffsetsTooLarge(c00, c10, c01, c11));
        return e;
    }

    // The largest squared LOD scale rho^2 (texels per pixel along the longer screen axis, as the
    // rasterizer's LOD takes it from a triangle's constant derivatives) of a screen-linear cell:
    // the largest of its two triangles' and its quadrants' eight, times the largest ratio
    // between a quadrant's triangle and the cell triangle it lies in squared (extrapolating the
    // variation from the quadrants' centroids out to the cell's corners). NaN for a degenerate
    // cell. Exact double operations only (D2).
    double LodScale2(const Cell& c, const CellLattice& lattice) const {
        struct P {
            double x, y;
        };
        P g[3][3];
        const MeshVertex& ref = mesh_.vertices[lattice[0]];
        const double refX = ref.x / ref.w;
        const uint32_t ids[3][3] = {{lattice[0], lattice[4], lattice[1]},
                                    {lattice[6], lattice[8], lattice[7]},
                                    {lattice[2], lattice[5], lattice[3]}};
        for (int r = 0; r < 3; ++r) {
            for (int k = 0; k < 3; ++k) {
                const MeshVertex& v = mesh_.vertices[ids[r][k]];
                g[r][k] = {Unwrap(v.x / v.w, refX, period_), v.y / v.w};
            }
        }
        const int64_t s = Step(c), I0 = c.i * s, J0 = c.j * s;
        const double du = LatticeU(I0 + s / 2) - LatticeU(I0), dv = LatticeV(J0 + s / 2) - LatticeV(J0);
        // rho^2 of the triangle whose screen derivatives along u and v are su and sv (pixels
        // per texel): the inverse Jacobian's longer column, squared.
        const auto rho2 = [](P su, P sv) {
            const double det = su.x * sv.y - sv.x * su.y;
            return std::max(sv.y * sv.y + su.y * su.y, sv.x * sv.x + su.x * su.x) / (det * det);
        };
        const auto diff = [](P a, P b, double d) { return P{(a.x - b.x) / d, (a.y - b.y) / d}; };
        // Triangle (a, b, d) of a square a b / c d: su = b - a, sv = d - b; (a, d, c): su = d - c,
        // sv = c - a (the emitted triangulation, c00 c10 c11 and c00 c11 c01).
        const double parentA = rho2(diff(g[0][2], g[0][0], 2 * du), diff(g[2][2], g[0][2], 2 * dv));
        const double parentB = rho2(diff(g[2][2], g[2][0], 2 * du), diff(g[2][0], g[0][0], 2 * dv));
        double largest = std::max(parentA, parentB), ratio = 1;
        const auto against = [&](double child, double parent) {
            largest = std::max(largest, child);
            ratio = std::max({ratio, child / parent, parent / child});
        };
        for (int qr = 0; qr < 2; ++qr) {
            for (int qc = 0; qc < 2; ++qc) {
                const P a = g[qr][qc], b = g[qr][qc + 1], cc = g[qr + 1][qc], d = g[qr + 1][qc + 1];
                const double childA = rho2(diff(b, a, du), diff(d, b, dv));
                const double childB = rho2(diff(d, cc, du), diff(cc, a, dv));
                // Top right quadrant: both in triangle A; bottom left: both in B.
                against(childA, qr == 1 && qc == 0 ? parentB : parentA);
                against(childB, qr == 0 && qc == 1 ? parentA : parentB);
            }
        }
        return largest * ratio * ratio;
    }

    bool ValidPointsOffScreen(const CellLattice& lattice) const {
        double minX = kInfinity, maxX = -kInfinity, minY = kInfinity, maxY = -kInfinity;
        double reference = 0;
        bool first = true;
        for (uint32_t id : lattice) {
            const MeshVertex& v = mesh_.vertices[id];
            if (v.status != VertexStatus::Visible || !(v.w > 0)) continue;
            const double y = v.y / v.w;
            double x = v.x / v.w;
            if (first) reference = x, first = false;
            x = Unwrap(x, reference, period_);
            minX = std::min(minX, x), maxX = std::max(maxX, x);
            minY = std::min(minY, y), maxY = std::max(maxY, y);
        }
        if (first) return false;  // nothing to go by
        const double margin = 2 + 0.5 * std::max(maxX - minX, maxY - minY);
        // Across the output seam a cell may show at the other side: only rows decide there.
        const bool offX = period_ == 0 && (maxX < -margin || minX > view_.width + margin);
        return offX || maxY < -margin || minY > view_.height + margin;
    }

    // The squared chord between two vertices' unit camera directions (about the angle squared).
    double Chord2(uint32_t p, uint32_t q) const {
        const MeshVertex& a = mesh_.vertices[p];
        const MeshVertex& b = mesh_.vertices[q];
        const double dx = a.cx - b.cx, dy = a.cy - b.cy, dz = a.cz - b.cz;
        return dx * dx + dy * dy + dz * dz;
    }

    // The cosine of the largest angle between opposite corners (smaller = larger cell).
    double AngularSize(uint32_t a, uint32_t b, uint32_t c, uint32_t d) const {
        const auto direction = [&](uint32_t p) {
            const MeshVertex& v = mesh_.vertices[p];
            return Vec3(v.cx, v.cy, v.cz);
        };
        return AngularSizeOf(direction(a), direction(b), direction(c), direction(d));
    }
    // The same of four camera directions c00 c10 c01 c11 (RootsBehind has no vertices).
    static double AngularSizeOf(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
        const auto dot = [](const Vec3& x, const Vec3& y) { return x.x * y.x + x.y * y.y + x.z * y.z; };
        return std::min({dot(a, d), dot(b, c), dot(a, b), dot(a, c)});
    }

    // D4: a triangle's float offsets must stay within +-2^12 texels at the finest level it is
    // sampled at, estimated from the cell's edges as the smallest texels-per-pixel ratio.
    bool OffsetsTooLarge(uint32_t c00, uint32_t c10, uint32_t c01, uint32_t c11) const {
        const MeshVertex* v[4] = {&mesh_.vertices[c00], &mesh_.vertices[c10], &mesh_.vertices[c11], &mesh_.vertices[c01]};
        double extent = 0, ratio = kInfinity;
        for (int k = 0; k < 4; ++k) {
            const MeshVertex& a = *v[k];
            const MeshVertex& b = *v[(k + 1) % 4];
            const double texels = Distance(b.u - a.u, b.v - a.v);
            const double ax = a.x / a.w, bx = Unwrap(b.x / b.w, ax, period_);
            const double pixels = Distance(bx - ax, b.y / b.w - a.y / a.w);
            extent = std::max(extent, texels);
            // An edge's ratio can exceed the LOD's rho by up to sqrt 2 (rho is the longer axis).
            if (pixels > 0) ratio = std::min(ratio, 0.70710678118654752 * texels / pixels);
        }
        // ilogb and ldexp are exact: no libm rounding feeds the mesh (D2).
        const double levelScale = ratio >= 2 && std::isfinite(ratio) ? std::ldexp(1.0, std::ilogb(ratio)) : 1.0;
        return extent > kMaxOffsetTexels * levelScale;
    }

    // What one root cell's leaves emit.
    struct Emitted {
        std::vector<std::array<uint32_t, 3>> triangles;
        MeshStats stats;
    };

    // 2:1 balance: a leaf whose neighbour has children split again must split too, so that every
    // leaf edge carries at most one extra (midpoint) vertex and the fan triangulation closes.
    // Each round walks the leaves per root cell in parallel (read-only), finding the leaves to
    // split (joined in root order, the order one walk over the roots would find them in) and
    // emitting the leaves' triangles as it goes: the round that finds none has emitted the mesh
    // (a separate walk for the emission took as long as the balance's).
    void BalanceAndEmit() {
        for (;;) {
            std::vector<std::vector<Cell>> markedPerRoot(RootCount());
            std::vector<Emitted> emitted(RootCount());
            ForEachRootInParallel([&](const Cell& root, size_t r) {
                CollectLeavesFrom(root, [&](const Cell& leaf) { VisitLeaf(leaf, markedPerRoot[r], emitted[r]); });
            });
            std::vector<Cell> marked;
            for (const std::vector<Cell>& m : markedPerRoot) marked.insert(marked.end(), m.begin(), m.end());
            if (marked.empty()) {
                JoinEmitted(emitted);
                return;
            }
            for (const Cell& c : marked) {
                split_.Insert(Key(c));
                ++mesh_.stats.balanceSplits;
                for (int k = 0; k < 4; ++k) {
                    const Cell child = Child(c, k);
                    if (Evaluate(child).culled) culled_.Insert(Key(child));
                }
            }
        }
    }

    size_t RootCount() const { return size_t(rootsU_ * rootsV_); }
    // f(root cell, its index in row order) for every root cell, on the frame's workers. Leaves
    // are visited root cells row by row, each quadtree depth first (children in reading order).
    template <typename F>
    void ForEachRootInParallel(const F& f) const {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, RootCount(), 8), [&](const tbb::blocked_range<size_t>& r) {
            ScopedFpEnvironment fp;  // R23 on every worker
            for (size_t k = r.begin(); k < r.end(); ++k) f(Cell{0, int64_t(k) % rootsU_, int64_t(k) / rootsU_}, k);
        });
    }

    // One leaf in a round of BalanceAndEmit: marked when a neighbour's children along their shared
    // edge are split again, else (while its root has nothing marked: a marked root's emission is
    // thrown away) its triangles emitted.
    void VisitLeaf(const Cell& leaf, std::vector<Cell>& marked, Emitted& out) const {
        MeshStats& stats = out.stats;
        ++stats.leafCells;
        stats.maxDepth = std::max(stats.maxDepth, leaf.depth);
        if (culled_.Contains(Key(leaf))) {
            ++stats.culledCells;
            return;
        }
        bool finer[4];  // per side (Neighbour's): the neighbour there is split
        for (int side = 0; side < 4; ++side) {
            Cell n;
            finer[side] = Neighbour(leaf, side, &n) && split_.Contains(Key(n));
            if (!finer[side] || leaf.depth + 2 > kLatticeBits) continue;
            // The neighbour's two children along the shared edge.
            const int facing = side ^ 1;  // 0 left, 1 right, 2 top, 3 bottom
            Cell a = Child(n, 0), b = Child(n, 0);
            if (facing == 0) a = Child(n, 0), b = Child(n, 2);
            if (facing == 1) a = Child(n, 1), b = Child(n, 3);
            if (facing == 2) a = Child(n, 0), b = Child(n, 1);
            if (facing == 3) a = Child(n, 2), b = Child(n, 3);
            if (split_.Contains(Key(a)) || split_.Contains(Key(b))) {
                marked.push_back(leaf);
                return;
            }
        }
        if (marked.empty()) Emit(leaf, finer, out);
    }

    // side: 0 left (i - 1), 1 right (i + 1), 2 top (j - 1), 3 bottom (j + 1); wraps in i for
    // 360-degree inputs.
    bool Neighbour(const Cell& c, int side, Cell* n) const {
        const int64_t countI = rootsU_ << c.depth, countJ = rootsV_ << c.depth;
        *n = c;
        if (side == 0) n->i -= 1;
        if (side == 1) n->i += 1;
        if (side == 2) n->j -= 1;
        if (side == 3) n->j += 1;
        if (n->j < 0 || n->j >= countJ) return false;
        if (n->i < 0 || n->i >= countI) {
            if (!wrapU_) return false;
            n->i = (n->i + countI) % countI;
        }
        return true;
    }

    // The roots' triangles joined in root order.
    void JoinEmitted(const std::vector<Emitted>& emitted) {
        size_t total = mesh_.triangles.size();
        for (const Emitted& e : emitted) total += e.triangles.size();
        mesh_.triangles.reserve(total);
        MeshStats& stats = mesh_.stats;
        for (const Emitted& e : emitted) {
            mesh_.triangles.insert(mesh_.triangles.end(), e.triangles.begin(), e.triangles.end());
            stats.leafCells += e.stats.leafCells;
            stats.culledCells += e.stats.culledCells;
            stats.boundaryCells += e.stats.boundaryCells;
            stats.cellsOverBound += e.stats.cellsOverBound;
            stats.maxDepth = std::max(stats.maxDepth, e.stats.maxDepth);
        }
    }

    // A visible leaf's triangles (read-only: every vertex it uses is one of its lattice points,
    // made and stored with it when it was evaluated); finer[side]: the neighbour on that side
    // (Neighbour's numbering) is split.
    void Emit(const Cell& c, const bool finer[4], Emitted& out) const {
        MeshStats& stats = out.stats;
        auto& triangles = out.triangles;
        const Evaluation* e = evaluated_.Find(Key(c));
        SOFTCAM_CHECK(e != nullptr && e->lattice != Evaluation::kNoLattice);  // every leaf was evaluated
        // c00 c10 c01 c11, then the midpoints of the top, bottom, left and right edges, the centre.
        const CellLattice& lattice = cellLattices_[e->lattice];
        const uint32_t c00 = lattice[0], c10 = lattice[1], c01 = lattice[2], c11 = lattice[3];
        if (std::isinf(e->error)) {
            ++stats.boundaryCells;
        } else if (e->error > options_.maxErrorPixels) {
            ++stats.cellsOverBound;
        }
        const bool top = finer[2], right = finer[1], bottom = finer[3], left = finer[0];
        if (!(top || right || bottom || left)) {
            triangles.push_back({c00, c10, c11});
            triangles.push_back({c00, c11, c01});
            return;
        }
        // A fan around the centre through the corners and the finer neighbours' midpoints.
        const uint32_t centre = lattice[8];
        uint32_t ring[8];
        int n = 0;
        ring[n++] = c00;
        if (top) ring[n++] = lattice[4];
        ring[n++] = c10;
        if (right) ring[n++] = lattice[7];
        ring[n++] = c11;
        if (bottom) ring[n++] = lattice[5];
        ring[n++] = c01;
        if (left) ring[n++] = lattice[6];
        for (int k = 0; k < n; ++k) triangles.push_back({centre, ring[k], ring[(k + 1) % n]});
    }

    template <typename F>
    void CollectLeavesFrom(const Cell& root, const F& f) const {
        std::vector<Cell> stack{root};
        while (!stack.empty()) {
            const Cell c = stack.back();
            stack.pop_back();
            if (split_.Contains(Key(c))) {
                for (int k = 3; k >= 0; --k) stack.push_back(Child(c, k));
            } else {
                f(c);
            }
        }
    }

    const InputMapping& mapping_;
    const View& view_;
    const MeshOptions& options_;
    ProxyMesh& mesh_;
    Mat3 worldToCamera_;
    double cullZ_ = -2;
    double period_ = 0;
    double cosBoundary_ = 1;
    double cosRootCell_ = 1;
    double minChord2_ = 0;
    double cosRim_ = 1;
    int64_t squareRootsU_ = 1, squareRootsV_ = 1;  ///< the square root grid (SetRootAspect)
    int64_t rootsU_ = 1, rootsV_ = 1, spanI_ = 0, spanJ_ = 0;
    bool wrapU_ = false, topPole_ = false, bottomPole_ = false;
    // Sized for typical frames (tens of thousands of vertices and cells, the vertices as for
    // mesh_.vertices in Build): growing from empty costs more than the projections.
    FlatHashSet split_{size_t(1) << 12};
    FlatHashSet culled_{size_t(1) << 12};
    FlatHashMap<Evaluation> evaluated_{size_t(1) << 15};
    std::vector<CellLattice> cellLattices_;  ///< the evaluated cells' lattices (Evaluation::lattice)
    LatticeTerms latticeTerms_;
    CentroidTerms centroidTerms_;
};

}  // namespace

double CullThreshold(const View& view) {
    const double alpha = view.lens.EffectiveAlpha();
    if (alpha >= 1.0) return -2.0;
    // The rays through the screen's border: Z is smallest at the corners for these separable,
    // monotone lenses, but the edge midpoints cost nothing.
    double zMin = 1.0;
    const double xs[3] = {0.0, 0.5 * view.width, double(view.width)};
    const double ys[3] = {0.0, 0.5 * view.height, double(view.height)};
    for (double x : xs) {
        for (double y : ys) {
            Vec3 d;
            if (view.lens.Inverse(view.PixelToLens(x, y), &d)) zMin = std::min(zMin, d.z / glm::length(d));
        }
    }
    constexpr double kMargin = 4.0 * kDegrees;
    const double angle = dmath::Acos(std::clamp(zMin, -1.0, 1.0)) + kMargin;
    // Below alpha = 1 nothing with Z <= 0 is ever visible (ALGORITHMS §3.4); tan() would give a
    // wrong-sign but finite position there.
    constexpr double kFloor = 1e-6;
    return angle >= dmath::kPi / 2 ? kFloor : std::max(kFloor, dmath::Cos(angle));
}

void ProjectDirection(const View& view, double cullZ, const Vec3& cameraDir, const Vec3* longitudeHint,
                      MeshVertex* out) {
    const Vec3 d = cameraDir;
    out->cx = d.x, out->cy = d.y, out->cz = d.z;
    out->x = out->y = 0;
    out->w = 1;
    if (!(std::isfinite(d.x) && std::isfinite(d.y) && std::isfinite(d.z))) {
        out->status = VertexStatus::Invalid;
        return;
    }
    const double alpha = view.lens.EffectiveAlpha();
    const double cxs = 0.5 * view.width, cys = 0.5 * view.height, f = view.focal;
    if (alpha == 0.0) {
        // Homogeneous pixel coordinates: x / w = W/2 + f X / Z, y / w = H/2 - f Y / Z.
        out->x = cxs * d.z + f * d.x;
        out->y = cys * d.z - f * d.y;
        out->w = d.z;
        out->status = d.z > cullZ ? VertexStatus::Visible : VertexStatus::Behind;
        return;
    }
    if (alpha < 1.0 && !(d.z > cullZ)) {
        out->status = VertexStatus::Behind;
        return;
    }
    if (alpha == 1.0 && view.lens.curved == LensType::Fisheye) {
        // The rim band (D11, ALGORITHMS §3.6 rule 4): within two pixels of the rim, triangles turn
        // into chords of the rim circle that cut deep inside it (near the antipode of an
        // equidistant fisheye their azimuths span the whole circle). Vertices there are outside
        // the domain, so their triangles are culled and a band about two pixels wide stays empty.
        // A direction in the front hemisphere is at most 90 degrees off the axis: where the band
        // starts well beyond that, the test cannot fail and its arctangent is not needed (the
        // lens's own Forward takes another).
        const double band = FisheyeMaxTheta(view.lens.fisheye) - 2.0 / view.focal;
        if (!(d.z >= 0 && band > dmath::kPi / 2 + 1e-6)) {
            const double theta = dmath::Atan2(std::sqrt(d.x * d.x + d.y * d.y), d.z);
            if (theta > band) {
                out->status = VertexStatus::Invalid;
                return;
            }
        }
    }
    Vec2 ab;
    const bool poleLens = alpha == 1.0 && (view.lens.curved == LensType::Spherical ||
                                           view.lens.curved == LensType::Cylindrical);
    const double rho2 = d.x * d.x + d.z * d.z;
    if (poleLens && rho2 < 1e-24 && longitudeHint != nullptr) {
        // On the lens's own pole the longitude is undefined: take the column's (D11).
        if (view.lens.curved == LensType::Cylindrical) {
            out->status = VertexStatus::Invalid;
            return;
        }
        ab = Vec2(dmath::Atan2(longitudeHint->x, longitudeHint->z), d.y > 0 ? dmath::kPi / 2 : -dmath::kPi / 2);
    } else if (!view.lens.Forward(d, &ab)) {
        out->status = VertexStatus::Invalid;
        return;
    }
    out->x = cxs + f * ab.x;
    out->y = cys - f * ab.y;
    out->status = std::isfinite(out->x) && std::isfinite(out->y) ? VertexStatus::Visible : VertexStatus::Invalid;
}

bool WrapsFisheyeAntipode(const MeshVertex& a, const MeshVertex& b, const MeshVertex& c) {
    const MeshVertex* v[3] = {&a, &b, &c};
    bool back = false;
    for (const MeshVertex* p : v) back = back || p->cz < 0;
    if (!back) return false;
    double azimuth[3];
    for (int k = 0; k < 3; ++k) azimuth[k] = dmath::Atan2(v[k]->cy, v[k]->cx);
    // The winding of the azimuths: +-2 pi around the axis (the antipode inside), else 0.
    double winding = 0;
    for (int k = 0; k < 3; ++k) {
        double d = azimuth[(k + 1) % 3] - azimuth[k];
        if (d > dmath::kPi) d -= dmath::kTwoPi;
        if (d < -dmath::kPi) d += dmath::kTwoPi;
        winding += d;
    }
    return std::fabs(winding) > dmath::kPi;
}

bool WrapsFisheyeAntipode(const ProxyMesh& mesh, size_t triangle) {
    const std::array<uint32_t, 3>& t = mesh.triangles[triangle];
    return WrapsFisheyeAntipode(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]);
}

ProxyMesh BuildProxyMesh(const InputMapping& mapping, const View& view, const MeshOptions& options) {
    ScopedFpEnvironment fp;  // R23: the serial projections too, whatever the caller's MXCSR
    if (!(options.rootCellDegrees >= 1 && options.rootCellDegrees <= 90)) {
        throw std::invalid_argument("MeshOptions::rootCellDegrees must lie in [1, 90]");
    }
    ProxyMesh mesh;
    MeshBuilder builder(mapping, view, options, &mesh);
    builder.Build();
    return mesh;
}

double InterpolationError(const ProxyMesh& mesh, const InputMapping& mapping, const View& view, size_t t,
                          const std::array<double, 3>& b) {
    const std::array<uint32_t, 3>& tri = mesh.triangles[t];
    double u = 0, v = 0, x = 0, y = 0, w = 0;
    const double period = mesh.seamPeriodPixels;
    const MeshVertex& ref = mesh.vertices[tri[0]];
    for (int k = 0; k < 3; ++k) {
        const MeshVertex& p = mesh.vertices[tri[k]];
        if (p.status != VertexStatus::Visible) return -1;
        u += b[k] * p.u;
        v += b[k] * p.v;
        x += b[k] * Unwrap(p.x, ref.x, period * p.w);
        y += b[k] * p.y;
        w += b[k] * p.w;
    }
    if (!(w > 0)) return -1;
    MeshVertex truth;
    ProjectDirection(view, CullThreshold(view), glm::transpose(view.cameraToWorld) * mapping.TexelToDirection(u, v),
                     nullptr, &truth);
    if (truth.status != VertexStatus::Visible) return -1;
    const double dx = x / w, dy = y / w;
    const double tx = Unwrap(truth.x / truth.w, dx, period), ty = truth.y / truth.w;
    return Distance(tx - dx, ty - dy);
}

}  // namespace softcam::raster
