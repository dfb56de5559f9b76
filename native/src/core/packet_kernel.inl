// The ray-packet kernel (Wald 2004), generic over the lane width W and the number of groups G:
// W*G coherent rays, such as neighbouring pixels' primary rays, walk the kd-tree together. A node
// is visited when any of them needs it, and each lane keeps exactly the interval and the masks the
// single-ray traversal (kdtree.hpp) would have, so a packet returns bit for bit the single-ray
// hits. What it saves is the per-node and per-triangle work, shared by the lanes of one instruction.
// Only rays that agree on every direction sign and on the watertight test's axis order can share
// a packet (the near child and the shear's axes are then common).
//
// The lanes are the compiler's vector extensions (GCC and Clang), so one source serves SSE, AVX2,
// AVX-512 and NEON without writing any instruction set by hand. Every operation is the IEEE
// operation of the scalar code lane by lane (the build disables FMA contraction), which is what
// makes a lane compute bit for bit what the single-ray code computes, whatever the width.
//
// packet_traversal.cpp includes this file once per instruction set, each time into its own namespace
// (KDCAST_PACKET_ISA), with its lane layout (KDCAST_PACKET_LANES x KDCAST_PACKET_GROUPS) and under
// that instruction set's target pragma: the vector code is then
// compiled for it from the start, and no copy built for a wider instruction set can be merged
// with, or reached from, the code that runs everywhere. Hence no include guard.

namespace kdcast {
namespace KDCAST_PACKET_ISA {

namespace simd {

// Lanes<W>::f holds W floats, Lanes<W>::m W masks (a lane all ones: true, zero: false).
template <int W>
struct Lanes;
template <>
struct Lanes<4> {
    typedef float f __attribute__((vector_size(16)));
    typedef std::int32_t m __attribute__((vector_size(16)));
};
template <>
struct Lanes<8> {
    typedef float f __attribute__((vector_size(32)));
    typedef std::int32_t m __attribute__((vector_size(32)));
};
template <>
struct Lanes<16> {
    typedef float f __attribute__((vector_size(64)));
    typedef std::int32_t m __attribute__((vector_size(64)));
};
using f4 = Lanes<4>::f;
using m4 = Lanes<4>::m;

// Every lane s (written as an initializer list, which the compiler turns into one broadcast).
template <class V, class S, std::size_t... I>
KDCAST_SIMD_INLINE V splat_lanes(S s, std::index_sequence<I...>) {
    using T = std::remove_reference_t<decltype(V{}[0])>;
    return V{((void)I, T(s))...};
}
template <class V, class S>
KDCAST_SIMD_INLINE V splat(S s) { return splat_lanes<V>(s, std::make_index_sequence<sizeof(V) / 4>{}); }

// A whole vector from / to memory (no alignment needed).
template <class V, class S>
KDCAST_SIMD_INLINE V load(const S* p) {
    V v;
    std::memcpy(&v, p, sizeof v);
    return v;
}
template <class V, class S>
KDCAST_SIMD_INLINE void store(S* p, V v) { std::memcpy(p, &v, sizeof v); }

// (m ? a : b) lane by lane, as bit operations (portable across the two compilers).
template <class F, class M>
KDCAST_SIMD_INLINE F select(M m, F a, F b) { return F((M(a) & m) | (M(b) & ~m)); }
template <class M>
KDCAST_SIMD_INLINE M select_mask(M m, M a, M b) { return (a & m) | (b & ~m); }

// The same argument order and tie behaviour as std::min / std::max.
template <class F>
KDCAST_SIMD_INLINE F min(F a, F b) { return select(b < a, b, a); }
template <class F>
KDCAST_SIMD_INLINE F max(F a, F b) { return select(a < b, b, a); }
template <class F>
KDCAST_SIMD_INLINE F abs(F a) {
    using M = decltype(a < a);
    return F(M(a) & 0x7fffffff);
}

// One bit per lane, lane 0 in bit 0: the instruction set's movemask where this copy is compiled
// for it (KDCAST_PACKET_X86_WIDTH, the widest vector of its target), else four lanes at a time.
KDCAST_SIMD_INLINE int bits(Lanes<4>::m m) {
#if defined(KDCAST_PACKET_X86_WIDTH)
    return _mm_movemask_ps(__m128(m));
#else
    return (m[0] ? 1 : 0) | (m[1] ? 2 : 0) | (m[2] ? 4 : 0) | (m[3] ? 8 : 0);
#endif
}
KDCAST_SIMD_INLINE int bits(Lanes<8>::m m) {
#if defined(KDCAST_PACKET_X86_WIDTH) && KDCAST_PACKET_X86_WIDTH >= 8
    return _mm256_movemask_ps(__m256(m));
#else
    return bits(Lanes<4>::m(__builtin_shufflevector(m, m, 0, 1, 2, 3))) |
           bits(Lanes<4>::m(__builtin_shufflevector(m, m, 4, 5, 6, 7))) << 4;
#endif
}
KDCAST_SIMD_INLINE int bits(Lanes<16>::m m) {
#if defined(KDCAST_PACKET_X86_WIDTH) && KDCAST_PACKET_X86_WIDTH >= 16
    return int(_mm512_cmplt_epi32_mask(__m512i(m), _mm512_setzero_si512()));
#else
    return bits(Lanes<8>::m(__builtin_shufflevector(m, m, 0, 1, 2, 3, 4, 5, 6, 7))) |
           bits(Lanes<8>::m(__builtin_shufflevector(m, m, 8, 9, 10, 11, 12, 13, 14, 15))) << 8;
#endif
}
template <class M>
KDCAST_SIMD_INLINE bool any(M m) { return bits(m) != 0; }

// A wider packet kept as G groups of W lanes: group g in bits W*g .. W*g + W-1.
template <class M, int G>
KDCAST_SIMD_INLINE int bits(const M (&m)[G]) {
    constexpr int width = int(sizeof(M) / sizeof(std::int32_t));
    int r = 0;
    for (int g = 0; g < G; ++g) r |= bits(m[g]) << (width * g);
    return r;
}
template <class M, int G>
KDCAST_SIMD_INLINE bool any(const M (&m)[G]) {
    M r = m[0];
    for (int g = 1; g < G; ++g) r |= m[g];
    return any(r);
}

// The nine corner coordinates of n <= W triangles (refs[0..n)) as nine vectors, lane j holding
// triangle j's: column q is coordinate q of p0.x, p0.y, ..., p2.z. Lanes from n on repeat
// triangle n - 1. The first eight coordinates of each triangle are one unaligned load (the
// triangle is 36 bytes) and a transpose; the ninth is gathered lane by lane.
template <int W, class F = typename Lanes<W>::f>
KDCAST_SIMD_INLINE void corner_columns(const TriangleVertices* corners, const std::uint32_t* refs, std::uint32_t n,
                                       F (&column)[9]) {
    static_assert(W == 4 || W == 8, "leaf groups are four or eight triangles");
    const float* tri[W];
    for (int j = 0; j < W; ++j) tri[j] = corners[refs[std::min<std::uint32_t>(std::uint32_t(j), n - 1)]].coordinates();
    if constexpr (W == 8) {
        F r[8];
        for (int j = 0; j < 8; ++j) r[j] = load<F>(tri[j]);
        // 8 x 8 transpose: pairs of rows interleaved, then pairs of pairs, then the 128-bit halves.
        F t[8], u[8];
        for (int j = 0; j < 8; j += 2) {
            t[j] = __builtin_shufflevector(r[j], r[j + 1], 0, 8, 1, 9, 4, 12, 5, 13);
            t[j + 1] = __builtin_shufflevector(r[j], r[j + 1], 2, 10, 3, 11, 6, 14, 7, 15);
        }
        for (int j = 0; j < 8; j += 4) {
            u[j] = __builtin_shufflevector(t[j], t[j + 2], 0, 1, 8, 9, 4, 5, 12, 13);
            u[j + 1] = __builtin_shufflevector(t[j], t[j + 2], 2, 3, 10, 11, 6, 7, 14, 15);
            u[j + 2] = __builtin_shufflevector(t[j + 1], t[j + 3], 0, 1, 8, 9, 4, 5, 12, 13);
            u[j + 3] = __builtin_shufflevector(t[j + 1], t[j + 3], 2, 3, 10, 11, 6, 7, 14, 15);
        }
        for (int q = 0; q < 4; ++q) {
            column[q] = __builtin_shufflevector(u[q], u[q + 4], 0, 1, 2, 3, 8, 9, 10, 11);
            column[q + 4] = __builtin_shufflevector(u[q], u[q + 4], 4, 5, 6, 7, 12, 13, 14, 15);
        }
    } else {
        for (int half = 0; half < 2; ++half) {
            F r[4];
            for (int j = 0; j < 4; ++j) r[j] = load<F>(tri[j] + 4 * half);
            const F t0 = __builtin_shufflevector(r[0], r[1], 0, 4, 1, 5), t1 = __builtin_shufflevector(r[2], r[3], 0, 4, 1, 5);
            const F t2 = __builtin_shufflevector(r[0], r[1], 2, 6, 3, 7), t3 = __builtin_shufflevector(r[2], r[3], 2, 6, 3, 7);
            column[4 * half] = __builtin_shufflevector(t0, t1, 0, 1, 4, 5);
            column[4 * half + 1] = __builtin_shufflevector(t0, t1, 2, 3, 6, 7);
            column[4 * half + 2] = __builtin_shufflevector(t2, t3, 0, 1, 4, 5);
            column[4 * half + 3] = __builtin_shufflevector(t2, t3, 2, 3, 6, 7);
        }
    }
    for (int j = 0; j < W; ++j) column[8][j] = tri[j][8];
}

}  // namespace simd

// The watertight test's per-ray constants for a packet of G groups of W lanes (the axes are common).
// Kept as plain floats: filled ray by ray, read a whole group at a time (simd::load).
template <int W, int G>
struct PacketShear {
    int kx = 0, ky = 1, kz = 2;
    alignas(64) float sx[W * G], sy[W * G], sz[W * G], ox[W * G], oy[W * G], oz[W * G];
};

// One triangle's corners in the shear's axis order, each coordinate splatted across the lanes:
// loaded once per triangle and shared by every group of the packet.
template <int W>
struct SplatTriangle {
    using F = typename simd::Lanes<W>::f;
    F a[3], b[3], c[3];  // [0] = kx, [1] = ky, [2] = kz
};
template <int W>
KDCAST_SIMD_INLINE SplatTriangle<W> splat_triangle(const TriangleVertices& tri, int kx, int ky, int kz) {
    using F = typename simd::Lanes<W>::f;
    const float* c9 = tri.coordinates();
    const int k[3] = {kx, ky, kz};
    SplatTriangle<W> out;
    for (int i = 0; i < 3; ++i) {
        out.a[i] = simd::splat<F>(c9[k[i]]);
        out.b[i] = simd::splat<F>(c9[3 + k[i]]);
        out.c[i] = simd::splat<F>(c9[6 + k[i]]);
    }
    return out;
}

// intersect_watertight (triangle.hpp) on group g of a packet against one triangle: the same
// operations in the same order, lane by lane. Returns the lanes (of `lanes`) that hit inside
// [tmin, tmax].
template <int W, int G, class F = typename simd::Lanes<W>::f, class M = typename simd::Lanes<W>::m>
KDCAST_SIMD_INLINE M intersect_watertight_lanes(const PacketShear<W, G>& s, int g, const SplatTriangle<W>& tri,
                                                M lanes, F tmin, F tmax, F& t_out, F& u_out, F& v_out) {
    const F sx = simd::load<F>(s.sx + W * g), sy = simd::load<F>(s.sy + W * g);
    const F ox = simd::load<F>(s.ox + W * g), oy = simd::load<F>(s.oy + W * g), oz = simd::load<F>(s.oz + W * g);
    const F az = tri.a[2] - oz, bz = tri.b[2] - oz, cz = tri.c[2] - oz;
    const F ax = (tri.a[0] - ox) - sx * az, ay = (tri.a[1] - oy) - sy * az;
    const F bx = (tri.b[0] - ox) - sx * bz, by = (tri.b[1] - oy) - sy * bz;
    const F cx = (tri.c[0] - ox) - sx * cz, cy = (tri.c[1] - oy) - sy * cz;
    F u = cx * by - cy * bx;
    F v = ax * cy - ay * cx;
    F w = bx * ay - by * ax;
    const F zero = simd::splat<F>(0.0f);
    // The scalar test's min/max form (std::min / std::max, same argument order).
    const auto mixed = [&](F a, F b, F c) {
        return (simd::min(a, simd::min(b, c)) < zero) & (simd::max(a, simd::max(b, c)) > zero);
    };
    M ok = lanes & ~mixed(u, v, w);
    if (!simd::any(ok)) return ok;
    // Exact zeros are redone in double, lane by lane, as the single-ray test does.
    const int redo = simd::bits(M(ok & ((u == zero) | (v == zero) | (w == zero))));
    if (redo) {
        for (int i = 0; i < W; ++i) {
            if (!(redo & (1 << i))) continue;
            u[i] = float(double(cx[i]) * double(by[i]) - double(cy[i]) * double(bx[i]));
            v[i] = float(double(ax[i]) * double(cy[i]) - double(ay[i]) * double(cx[i]));
            w[i] = float(double(bx[i]) * double(ay[i]) - double(by[i]) * double(ax[i]));
        }
        ok &= ~mixed(u, v, w);
    }
    const F det = u + v + w;
    ok &= det != zero;
    const F t_scaled = u * az + v * bz + w * cz;
    const F t = t_scaled * (simd::load<F>(s.sz + W * g) / det);
    ok &= (t >= tmin) & (t <= tmax) & (simd::abs(t) < simd::splat<F>(std::numeric_limits<float>::infinity()));
    if (!simd::any(ok)) return ok;
    const F inv_det = simd::splat<F>(1.0f) / det;
    t_out = t;
    u_out = v * inv_det;
    v_out = w * inv_det;
    return ok;
}

// Whether the W*G rays can share a packet: every direction component nonzero, with ray 0's
// signs, and the same axis order for the watertight shear. When they can, `shear` holds their
// shear constants (built once here, used by the traversal). Checked and built a group of lanes
// at a time: each lane makes RayShear's comparisons and divisions (triangle.hpp), so its axes
// agree with ray 0's exactly when RayShear's would and its constants are bit for bit RayShear's.
template <int W, int G>
KDCAST_SIMD_INLINE bool packet_shear(const Ray* rays, PacketShear<W, G>& shear) {
    using F = typename simd::Lanes<W>::f;
    using M = typename simd::Lanes<W>::m;
    constexpr int N = W * G;
    alignas(64) float origin[3][N], direction[3][N];
    for (int i = 0; i < N; ++i)
        for (int a = 0; a < 3; ++a) {
            origin[a][i] = rays[i].origin[a];
            direction[a][i] = rays[i].direction[a];
        }
    const RayShear first(rays[0]);
    shear.kx = first.kx; shear.ky = first.ky; shear.kz = first.kz;
    const int kx = first.kx, ky = first.ky, kz = first.kz;
    // RayShear's axes follow from the major axis (max_axis) and the sign of that component.
    const auto all_if = [](bool b) { return simd::splat<M>(b ? -1 : 0); };
    const M positive0[3] = {all_if(direction[0][0] > 0.0f), all_if(direction[1][0] > 0.0f),
                            all_if(direction[2][0] > 0.0f)};
    const M negative_major0 = all_if(direction[kz][0] < 0.0f);
    const F zero = simd::splat<F>(0.0f), one = simd::splat<F>(1.0f);
    M differs = simd::splat<M>(0);
    F d[3][G];
    for (int g = 0; g < G; ++g) {
        for (int a = 0; a < 3; ++a) {
            d[a][g] = simd::load<F>(direction[a] + W * g);
            differs |= (d[a][g] == zero) | ((d[a][g] > zero) ^ positive0[a]);
        }
        // max_axis lane by lane: x if x >= y and x >= z, else y if y >= z, else z (NaN: z).
        const F ax = simd::abs(d[0][g]), ay = simd::abs(d[1][g]), az = simd::abs(d[2][g]);
        const M x_at_least_y = ax >= ay;
        const M major_x = x_at_least_y & (ax >= az), major_y = ~x_at_least_y & (ay >= az);
        const M major = kz == 0 ? major_x : kz == 1 ? major_y : ~(major_x | major_y);
        differs |= ~major | ((d[kz][g] < zero) ^ negative_major0);
    }
    if (simd::any(differs)) return false;
    for (int g = 0; g < G; ++g) {
        simd::store(shear.sx + W * g, F(d[kx][g] / d[kz][g]));
        simd::store(shear.sy + W * g, F(d[ky][g] / d[kz][g]));
        simd::store(shear.sz + W * g, F(one / d[kz][g]));
        simd::store(shear.ox + W * g, simd::load<F>(origin[kx] + W * g));
        simd::store(shear.oy + W * g, simd::load<F>(origin[ky] + W * g));
        simd::store(shear.oz + W * g, simd::load<F>(origin[kz] + W * g));
    }
    return true;
}

// Triangles per group of leaf_lanes: eight (one AVX2 vector; AVX-512's sixteen would mostly test
// padding, leaves hold a few triangles), four where the lanes are four wide.
constexpr int leaf_width = KDCAST_PACKET_LANES < 8 ? KDCAST_PACKET_LANES : 8;
// What one lane's group of leaf_width triangles costs, in packet triangle tests of one group:
// the gather and transpose of the corners about doubles a test.
constexpr std::uint32_t lane_block_cost = 2;

// Whether a leaf of `count` triangles costs less lane by lane (each active lane tests the
// triangles leaf_width at a time, gathering them first) than as a packet (each triangle against
// every group with an active lane).
template <int W, int G>
KDCAST_SIMD_INLINE bool lane_by_lane_pays(int active_bits, std::uint32_t count) {
    int groups = 0;
    for (int g = 0; g < G; ++g) groups += (active_bits >> (W * g)) & ((1 << W) - 1) ? 1 : 0;
    const std::uint32_t blocks = (count + leaf_width - 1) / leaf_width;
    return std::uint32_t(__builtin_popcount(unsigned(active_bits))) * blocks * lane_block_cost < count * std::uint32_t(groups);
}

template <int W, int G, bool AnyHit, bool Counting, class F, class M>
KDCAST_SIMD_INLINE void leaf_lane_by_lane(const KdTree& tree, const std::uint32_t* refs, std::uint32_t count,
                                          const Ray* rays, const PacketShear<W, G>& shear, int lanes, F* closest,
                                          F* best_u, F* best_v, M* best_triangle, M* found, M* triangle_tests);

// The packet traversal of W*G compatible rays. Closest hit (AnyHit false): fills hits. Any hit:
// returns the lanes that hit something, and stops once all lanes that entered the tree have.
// Every per-ray quantity is an array of G groups of W lanes; a node costs one load, one branch
// and G vectors of arithmetic, shared by all W*G rays. Counting: each lane adds the nodes, leaves
// and triangle tests the packet did while the lane was active (ray_counts.hpp) to counts[lane];
// without it (the uncounted copy) none of that code exists.
template <int W, int G, bool AnyHit, bool Counting = false>
KDCAST_SIMD_INLINE int traverse_packet(const KdTree& tree, const Ray* rays, const PacketShear<W, G>& shear,
                                       Hit* hits, RayCounts* counts = nullptr) {
    using F = typename simd::Lanes<W>::f;
    using M = typename simd::Lanes<W>::m;
    // The rays' fields copied into plain arrays, then loaded a group at a time (inserting single
    // lanes into wide vectors costs a shuffle each), and the set-up done a group at a time:
    // KdTree::ray_setup's operations in its order, lane by lane, so every lane holds bit for bit
    // the interval and error bounds the single-ray traversal starts from.
    constexpr int N = W * G;
    alignas(64) float s_origin[3][N], s_direction[3][N], s_tmin[N], s_tmax[N];
    for (int i = 0; i < N; ++i) {
        const Ray& ray = rays[i];
        for (int a = 0; a < 3; ++a) {
            s_origin[a][i] = ray.origin[a];
            s_direction[a][i] = ray.direction[a];
        }
        s_tmin[i] = ray.tmin;
        s_tmax[i] = ray.tmax;
    }
    F origin[3][G], inverse[3][G], error[3][G], t0[G], t1[G], tmin[G], closest[G], best_u[G], best_v[G];
    M lanes[G], found[G], best_triangle[G];
    {
        const BBox3f& bounds = tree.bounds();
        const F zero = simd::splat<F>(0.0f), one = simd::splat<F>(1.0f);
        const F relative = simd::splat<F>(KdTree::relative_slack<float>());
        const F infinity = simd::splat<F>(std::numeric_limits<float>::infinity());
        const F extent = simd::splat<F>(std::max(max_component(abs(bounds.lower)), max_component(abs(bounds.upper))));
        const M in_tree = simd::splat<M>(tree.nodes().empty() ? 0 : -1);
        for (int g = 0; g < G; ++g) {
            tmin[g] = simd::load<F>(s_tmin + W * g);
            closest[g] = simd::load<F>(s_tmax + W * g);
            // The slab test against the root box (KdTree::clip_to_bounds); a NaN from 0 * inf
            // fails every comparison and keeps the old bound, as there.
            F enter = tmin[g], exit = closest[g];
            for (int a = 0; a < 3; ++a) {
                const F o = simd::load<F>(s_origin[a] + W * g), d = simd::load<F>(s_direction[a] + W * g);
                const F inv = one / d;
                origin[a][g] = o;
                inverse[a][g] = inv;
                error[a][g] = simd::select(d == zero, zero, relative * (extent + simd::abs(o)) * simd::abs(inv));
                const F tn = (simd::splat<F>(bounds.lower[a]) - o) * inv;
                const F tf = (simd::splat<F>(bounds.upper[a]) - o) * inv;
                const M swap = tn > tf;
                const F near = simd::select(swap, tf, tn), far = simd::select(swap, tn, tf);
                enter = simd::select(near > enter, near, enter);
                exit = simd::select(far < exit, far, exit);
            }
            const M bounded = ~((enter == infinity) | (exit == -infinity));
            const F slack = relative * simd::max(simd::abs(enter), simd::abs(exit)) +
                            simd::max(error[0][g], simd::max(error[1][g], error[2][g]));
            t0[g] = simd::max(tmin[g], enter - slack);
            t1[g] = simd::min(closest[g], exit + slack);
            lanes[g] = in_tree & bounded & (t0[g] <= t1[g]);
            found[g] = simd::splat<M>(0);
            best_triangle[g] = simd::splat<M>(-1);
            best_u[g] = best_v[g] = simd::splat<F>(0.0f);
        }
    }
    // Per-lane counters, counted down by the active masks (a true lane is -1).
    M node_visits[G], leaf_visits[G], triangle_tests[G];
    if constexpr (Counting)
        for (int g = 0; g < G; ++g) node_visits[g] = leaf_visits[g] = triangle_tests[g] = simd::splat<M>(0);
    const auto store_counts = [&] {
        if constexpr (Counting) {
            alignas(64) std::int32_t s_nodes[N], s_leaves[N], s_tests[N];
            for (int g = 0; g < G; ++g) {
                simd::store(s_nodes + W * g, -node_visits[g]);
                simd::store(s_leaves + W * g, -leaf_visits[g]);
                simd::store(s_tests + W * g, -triangle_tests[g]);
            }
            for (int i = 0; i < N; ++i) {
                counts[i].nodes += std::uint32_t(s_nodes[i]);
                counts[i].leaves += std::uint32_t(s_leaves[i]);
                counts[i].tests += std::uint32_t(s_tests[i]);
            }
        }
    };
    const int entered = simd::bits(lanes);
    if (entered) {
        // Which child comes first along each axis: the same for all rays of the packet.
        const bool positive[3] = {rays[0].direction.x > 0.0f, rays[0].direction.y > 0.0f, rays[0].direction.z > 0.0f};
        const F relative = simd::splat<F>(KdTree::relative_slack<float>());
        const KdNode* nodes = tree.nodes().data();
        const std::uint32_t* all_refs = tree.refs().data();
        const std::uint8_t* empty_children = tree.empty_children().data();
        const Mesh& mesh = tree.mesh();
        const TriangleVertices* corners = mesh.size() ? &mesh.corners(0) : nullptr;
        struct Todo { std::uint32_t node; M lanes[G]; F t0[G], t1[G]; };
        Todo todo[KdTree::max_supported_depth + 1];
        int todo_size = 0;
        std::uint32_t node_index = 0;
        // The lanes that work on the current node. A lane whose hit is closer than a node's entry
        // skips it (kdtree.hpp says why); for an any-hit query, a lane that hit anything is done.
        // Only a leaf changes the hits, and a leaf is always followed by a pop, the only step that
        // changes the entry distances: so the mask is worked out after each pop, and on the way
        // down it is what the interior steps hand on (never empty, they only go where a lane goes).
        M active[G];
        for (int g = 0; g < G; ++g) active[g] = lanes[g];  // no hits yet
        // Moves to the nearest deferred node some lane still needs; false when there is none.
        const auto pop_next = [&]() -> bool {
            while (todo_size > 0) {
                const Todo& next = todo[--todo_size];
                node_index = next.node;
                for (int g = 0; g < G; ++g) {
                    t0[g] = next.t0[g];
                    t1[g] = next.t1[g];
                    active[g] = AnyHit ? next.lanes[g] & ~found[g]
                                       : next.lanes[g] & ~(found[g] & (closest[g] < t0[g]));
                }
                if (simd::any(active)) return true;
            }
            return false;
        };
        for (;;) {
            const KdNode node = nodes[node_index];
            if (!node.is_leaf()) {
                if constexpr (Counting)
                    for (int g = 0; g < G; ++g) node_visits[g] += active[g];
                const int axis = node.split_axis();
                const F split = simd::splat<F>(node.split_position());
                const std::uint32_t below = node_index + 1, above = node.above_child();
                const std::uint32_t first = positive[axis] ? below : above;
                const std::uint32_t second = positive[axis] ? above : below;
                F t_plane[G], slack[G];
                M need_first[G], need_second[G];
                for (int g = 0; g < G; ++g) {
                    t_plane[g] = (split - origin[axis][g]) * inverse[axis][g];
                    slack[g] = relative * simd::abs(t_plane[g]) + error[axis][g];
                    // The ray reaches the plane after leaving the node: first child only; it
                    // reached the plane before entering the node: second child only.
                    need_first[g] = active[g] & ~(t_plane[g] < t0[g] - slack[g]);
                    need_second[g] = active[g] & ~(t_plane[g] > t1[g] + slack[g]);
                }
                // An empty leaf child is never entered (uncounted walks; a counted one keeps the
                // visit the counts describe): it holds nothing to test.
                const unsigned empty = Counting ? 0u : empty_children[node_index];
                const bool first_empty = empty & (positive[axis] ? 1u : 2u);
                const bool second_empty = empty & (positive[axis] ? 2u : 1u);
                if (!simd::any(need_second)) {
                    if (first_empty) { if (pop_next()) continue; break; }
                    node_index = first;
                } else if (!simd::any(need_first)) {
                    if (second_empty) { if (pop_next()) continue; break; }
                    node_index = second;
                } else if (second_empty) {
                    if (first_empty) { if (pop_next()) continue; break; }
                    for (int g = 0; g < G; ++g) {
                        active[g] = need_first[g];
                        t1[g] = simd::min(t1[g], t_plane[g] + slack[g]);
                    }
                    node_index = first;
                } else if (first_empty) {
                    // What popping `second` after the empty `first` would set up.
                    for (int g = 0; g < G; ++g) {
                        t0[g] = simd::max(t0[g], t_plane[g] - slack[g]);
                        active[g] = AnyHit ? need_second[g] & ~found[g]
                                           : need_second[g] & ~(found[g] & (closest[g] < t0[g]));
                    }
                    if (!simd::any(active)) { if (pop_next()) continue; break; }
                    node_index = second;
                } else {
                    Todo& later = todo[todo_size++];
                    later.node = second;
                    for (int g = 0; g < G; ++g) {
                        later.lanes[g] = need_second[g];
                        later.t0[g] = simd::max(t0[g], t_plane[g] - slack[g]);
                        later.t1[g] = t1[g];
                        active[g] = need_first[g];
                        t1[g] = simd::min(t1[g], t_plane[g] + slack[g]);
                    }
                    node_index = first;
                }
                continue;
            }
            if constexpr (Counting)
                for (int g = 0; g < G; ++g) leaf_visits[g] += active[g];
            const std::uint32_t count = node.ref_count();
            if (count == 0) {  // most leaves are empty: nothing to choose or test
                if (pop_next()) continue;
                break;
            }
            const std::uint32_t* refs = all_refs + node.first_ref();
            // Few active lanes: each tests the leaf several triangles at a time, as a single
            // ray does, instead of the whole packet testing one triangle at a time.
            const int active_bits = simd::bits(active);
            if (lane_by_lane_pays<W, G>(active_bits, count)) {
                leaf_lane_by_lane<W, G, AnyHit, Counting>(tree, refs, count, rays, shear, active_bits, closest,
                                                          best_u, best_v, best_triangle, found, triangle_tests);
                if (AnyHit && simd::bits(found) == entered) {
                    store_counts();
                    return entered;
                }
                goto next_node;
            }
            for (std::uint32_t i = 0; i < count; ++i) {
                const std::uint32_t tri = refs[i];
                const SplatTriangle<W> corner = splat_triangle<W>(corners[tri], shear.kx, shear.ky, shear.kz);
                for (int g = 0; g < G; ++g) {
                    if (G > 1 && !simd::any(active[g])) continue;
                    if constexpr (Counting) triangle_tests[g] += active[g];
                    F t, u, v;
                    M hit = intersect_watertight_lanes(shear, g, corner, active[g], tmin[g], closest[g], t, u, v);
                    if (!simd::any(hit)) continue;
                    if (mesh.sliver(tri)) {
                        for (int k = 0; k < W; ++k) {
                            const Ray& ray = rays[W * g + k];
                            if (hit[k] && !hit_within_bounds(corners[tri], ray.origin, ray.direction, t[k]))
                                hit[k] = 0;
                        }
                    }
                    if (AnyHit) {
                        found[g] |= hit;
                        active[g] &= ~hit;
                        continue;
                    }
                    const M index = simd::splat<M>(std::int32_t(tri));
                    const M better =
                        hit & (~found[g] | (t < closest[g]) | ((t == closest[g]) & (index < best_triangle[g])));
                    closest[g] = simd::select(better, t, closest[g]);
                    best_u[g] = simd::select(better, u, best_u[g]);
                    best_v[g] = simd::select(better, v, best_v[g]);
                    best_triangle[g] = simd::select_mask(better, index, best_triangle[g]);
                    found[g] |= better;
                }
                if (AnyHit && simd::bits(found) == entered) {
                    store_counts();
                    return entered;
                }
            }
        next_node:
            if (!pop_next()) break;
        }
    }
    store_counts();
    if (AnyHit) return simd::bits(found);
    alignas(64) float s_t[N], s_u[N], s_v[N];
    alignas(64) std::int32_t s_triangle[N];
    for (int g = 0; g < G; ++g) {
        simd::store(s_t + W * g, closest[g]);
        simd::store(s_u + W * g, best_u[g]);
        simd::store(s_v + W * g, best_v[g]);
        simd::store(s_triangle + W * g, best_triangle[g]);
    }
    for (int i = 0; i < N; ++i) {
        if (s_triangle[i] < 0) continue;
        hits[i].t = s_t[i];
        hits[i].u = s_u[i];
        hits[i].v = s_v[i];
        hits[i].triangle = s_triangle[i];
    }
    return simd::bits(found);
}

// Closest hits (AnyHit false) or occlusion (AnyHit true) of W*G rays as one packet; false when
// they cannot share one (nothing written then).
// With Counting, each ray's work is added to counts[i] (only when they share a packet).
template <int W, int G, bool AnyHit, bool Counting = false>
KDCAST_SIMD_INLINE bool trace_packet(const KdTree& tree, const Ray* rays, Hit* hits, bool* occluded,
                                     RayCounts* counts = nullptr) {
    PacketShear<W, G> shear;
    if (!packet_shear(rays, shear)) return false;
    const int lanes = traverse_packet<W, G, AnyHit, Counting>(tree, rays, shear, hits, counts);
    if (AnyHit)
        for (int i = 0; i < W * G; ++i) occluded[i] = (lanes >> i) & 1;
    return true;
}

// One ray against a leaf's triangles, W at a time (lanes = triangles): the single-ray traversal's
// leaf test for leaves long enough to fill lanes (packet_kernels.cpp hands them over). Each lane
// does intersect_watertight's operations (triangle.hpp) in the same order, so each triangle's
// answer is bit for bit the one-by-one test's; the hits are then offered to `best` in the leaf's
// order, which picks the nearest by the one-by-one rule. A group's triangles are tested against
// the best hit as it stood before the group: a farther hit the one-by-one loop would have rejected
// is rejected by the offer instead. Returns true when an any-hit query is answered. `counter`
// gets the triangles tested as the one-by-one loop counts them (ray_counts.hpp).
template <int W, bool AnyHit, class Counter = NoCounts>
KDCAST_SIMD_INLINE bool leaf_lanes(const KdTree& tree, const std::uint32_t* refs, std::uint32_t count,
                                   const Ray& ray, const RayShear& s, KdTree::BestHit<float>& best,
                                   const Counter& counter = {}) {
    using F = typename simd::Lanes<W>::f;
    using M = typename simd::Lanes<W>::m;
    const Mesh& mesh = tree.mesh();
    const TriangleVertices* corners = &mesh.corners(0);
    const int k[3] = {s.kx, s.ky, s.kz};
    const F sx = simd::splat<F>(s.sx), sy = simd::splat<F>(s.sy), sz = simd::splat<F>(s.sz);
    const F ox = simd::splat<F>(s.ox), oy = simd::splat<F>(s.oy), oz = simd::splat<F>(s.oz);
    const F zero = simd::splat<F>(0.0f), tmin = simd::splat<F>(ray.tmin);
    alignas(64) std::int32_t lane_index[W];
    for (int j = 0; j < W; ++j) lane_index[j] = j;
    const M lane = simd::load<M>(lane_index);
    for (std::uint32_t first = 0; first < count; first += W) {
        const std::uint32_t n = std::min<std::uint32_t>(W, count - first);
        // The group's corners, coordinate by coordinate (lanes past the leaf's end repeat its last
        // triangle and are masked off), then picked in the shear's axis order.
        F c[9];
        simd::corner_columns<W>(corners, refs + first, n, c);
        const F az = c[k[2]] - oz, bz = c[3 + k[2]] - oz, cz = c[6 + k[2]] - oz;
        const F ax = (c[k[0]] - ox) - sx * az, ay = (c[k[1]] - oy) - sy * az;
        const F bx = (c[3 + k[0]] - ox) - sx * bz, by = (c[3 + k[1]] - oy) - sy * bz;
        const F cx = (c[6 + k[0]] - ox) - sx * cz, cy = (c[6 + k[1]] - oy) - sy * cz;
        F u = cx * by - cy * bx;
        F v = ax * cy - ay * cx;
        F w = bx * ay - by * ax;
        const auto mixed = [&](F a, F b, F c3) {
            return (simd::min(a, simd::min(b, c3)) < zero) & (simd::max(a, simd::max(b, c3)) > zero);
        };
        M ok = (lane < simd::splat<M>(std::int32_t(n))) & ~mixed(u, v, w);
        if (!simd::any(ok)) continue;
        // Exact zeros are redone in double, lane by lane, as the one-by-one test does.
        const int redo = simd::bits(M(ok & ((u == zero) | (v == zero) | (w == zero))));
        if (redo) {
            for (int i = 0; i < W; ++i) {
                if (!(redo & (1 << i))) continue;
                u[i] = float(double(cx[i]) * double(by[i]) - double(cy[i]) * double(bx[i]));
                v[i] = float(double(ax[i]) * double(cy[i]) - double(ay[i]) * double(cx[i]));
                w[i] = float(double(bx[i]) * double(ay[i]) - double(by[i]) * double(ax[i]));
            }
            ok &= ~mixed(u, v, w);
        }
        const F det = u + v + w;
        ok &= det != zero;
        const F t = (u * az + v * bz + w * cz) * (sz / det);
        ok &= (t >= tmin) & (t <= simd::splat<F>(best.closest)) &
              (simd::abs(t) < simd::splat<F>(std::numeric_limits<float>::infinity()));
        int hits = simd::bits(ok);
        if (!hits) continue;
        const F inv_det = simd::splat<F>(1.0f) / det;
        const F hit_u = v * inv_det, hit_v = w * inv_det;
        for (; hits; hits &= hits - 1) {
            const int j = __builtin_ctz(unsigned(hits));
            const std::uint32_t tri = refs[first + std::uint32_t(j)];
            if (!credible_hit(mesh, tri, ray, t[j])) continue;
            if (AnyHit) {
                counter.tests(first + std::uint32_t(j) + 1);
                return true;
            }
            best.offer(t[j], hit_u[j], hit_v[j], std::int32_t(tri));
        }
    }
    counter.tests(count);
    return false;
}

// A packet's leaf, lane by lane: each active lane runs the single ray's leaf test (leaf_lanes) on
// its own best hit, which it then writes back. leaf_lanes keeps the packet's tie rule (the nearer
// hit, then the lower index), so the hits are the ones the packet loop finds. Counting: each
// lane's tests, as leaf_lanes counts them (those of a single ray), go to its triangle_tests lane,
// counted down as the packet's masks count.
template <int W, int G, bool AnyHit, bool Counting, class F, class M>
KDCAST_SIMD_INLINE void leaf_lane_by_lane(const KdTree& tree, const std::uint32_t* refs, std::uint32_t count,
                                          const Ray* rays, const PacketShear<W, G>& shear, int lanes, F* closest,
                                          F* best_u, F* best_v, M* best_triangle, M* found, M* triangle_tests) {
    RayShear s;
    s.kx = shear.kx; s.ky = shear.ky; s.kz = shear.kz;
    for (; lanes; lanes &= lanes - 1) {
        const int i = __builtin_ctz(unsigned(lanes)), g = i / W, k = i % W;
        s.sx = shear.sx[i]; s.sy = shear.sy[i]; s.sz = shear.sz[i];
        s.ox = shear.ox[i]; s.oy = shear.oy[i]; s.oz = shear.oz[i];
        KdTree::BestHit<float> best{closest[g][k]};
        if (found[g][k]) {
            best.triangle = best_triangle[g][k];
            best.u = best_u[g][k];
            best.v = best_v[g][k];
        }
        bool answered;
        if constexpr (Counting) {
            RayCounts work;
            answered = leaf_lanes<leaf_width, AnyHit>(tree, refs, count, rays[i], s, best, CountInto{&work});
            triangle_tests[g][k] -= std::int32_t(work.tests);
        } else {
            answered = leaf_lanes<leaf_width, AnyHit>(tree, refs, count, rays[i], s, best);
        }
        if (AnyHit) {
            if (answered) found[g][k] = -1;
        } else if (best.triangle >= 0) {
            closest[g][k] = best.closest;
            best_u[g][k] = best.u;
            best_v[g][k] = best.v;
            best_triangle[g][k] = best.triangle;
            found[g][k] = -1;
        }
    }
}

// This copy's entry points: packet_size rays as KDCAST_PACKET_GROUPS groups of
// KDCAST_PACKET_LANES lanes (the layout that suits its instruction set), chosen by the dispatch in
// packet_traversal.cpp.
bool closest(const KdTree& tree, const Ray* rays, Hit* hits) {
    return trace_packet<KDCAST_PACKET_LANES, KDCAST_PACKET_GROUPS, false>(tree, rays, hits, nullptr);
}
bool any_hit(const KdTree& tree, const Ray* rays, bool* occluded) {
    return trace_packet<KDCAST_PACKET_LANES, KDCAST_PACKET_GROUPS, true>(tree, rays, nullptr, occluded);
}
// The same, adding each ray's work to counts[i] (ray_counts.hpp).
bool closest_counted(const KdTree& tree, const Ray* rays, Hit* hits, RayCounts* counts) {
    return trace_packet<KDCAST_PACKET_LANES, KDCAST_PACKET_GROUPS, false, true>(tree, rays, hits, nullptr, counts);
}
bool any_hit_counted(const KdTree& tree, const Ray* rays, bool* occluded, RayCounts* counts) {
    return trace_packet<KDCAST_PACKET_LANES, KDCAST_PACKET_GROUPS, true, true>(tree, rays, nullptr, occluded, counts);
}
// A single ray's leaf of `count` triangles, leaf_width at a time (see leaf_lanes).
bool leaf_closest(const KdTree& tree, const std::uint32_t* refs, std::uint32_t count, const Ray& ray,
                  const RayShear& shear, KdTree::BestHit<float>& best) {
    return leaf_lanes<leaf_width, false>(tree, refs, count, ray, shear, best);
}
bool leaf_any_hit(const KdTree& tree, const std::uint32_t* refs, std::uint32_t count, const Ray& ray,
                  const RayShear& shear, KdTree::BestHit<float>& best) {
    return leaf_lanes<leaf_width, true>(tree, refs, count, ray, shear, best);
}
bool leaf_closest_counted(const KdTree& tree, const std::uint32_t* refs, std::uint32_t count, const Ray& ray,
                          const RayShear& shear, KdTree::BestHit<float>& best, RayCounts* counts) {
    return leaf_lanes<leaf_width, false>(tree, refs, count, ray, shear, best, CountInto{counts});
}
bool leaf_any_hit_counted(const KdTree& tree, const std::uint32_t* refs, std::uint32_t count, const Ray& ray,
                          const RayShear& shear, KdTree::BestHit<float>& best, RayCounts* counts) {
    return leaf_lanes<leaf_width, true>(tree, refs, count, ray, shear, best, CountInto{counts});
}

}  // namespace KDCAST_PACKET_ISA
}  // namespace kdcast

// The parameters belong to this inclusion only; the next copy defines its own.
#undef KDCAST_PACKET_ISA
#undef KDCAST_PACKET_LANES
#undef KDCAST_PACKET_GROUPS
#undef KDCAST_PACKET_X86_WIDTH
