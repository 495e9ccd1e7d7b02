// Fused CPU step of torchfrac: the nine stages of torchfrac.kernels.fast.staged_step in one pass over the grid.
//
// The step is a chain of eight 2x2 stencil levels (node -> cell -> node ...). Instead of writing every
// level's fields to memory, each thread sweeps its band of node rows once per step ("wavefront"): at
// sweep index r it runs stage s on row r - LAG[s], so every row a stage reads was produced a moment
// earlier and still sits in a ring of four rows in cache. Per step the kernel reads the State and the
// model constants once and writes the next State once. Bands of different threads overlap by the
// stencil depth (halo rows are recomputed, not exchanged); a batch whose size is a multiple of the
// thread count runs whole members per thread instead. Formulas and summation order follow
// torchfrac/kernels/fast.py term by term (see the stage methods there), so results agree to round-off.
//
// Plain C ABI (loaded with ctypes by torchfrac/kernels/cpu_kernel.py); no torch headers.
#include <omp.h>
#if defined(__SSE2__)
#include <immintrin.h>
#endif

#include <atomic>
#include <climits>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>
#if defined(__linux__)
#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace {

#define SIMD _Pragma("omp simd")

constexpr int K = 4;  // rows per ring (every field is read at most 3 sweep indices after it is written)

// The band mode's barrier once per step: spin a few microseconds, then sleep in the kernel (futex) until the last
// thread arrives. An OpenMP barrier spins for much longer (GOMP_SPINCOUNT); where the two vCPUs of a VM share
// one physical core's time, the spinning thread takes that time from the one it waits for (docs/performance.md).
class StepBarrier {
 public:
  explicit StepBarrier(int n) : n_(n) {}
  void wait() {
    const int g = gen_.load(std::memory_order_acquire);
    if (count_.fetch_add(1, std::memory_order_acq_rel) == n_ - 1) {
      count_.store(0, std::memory_order_relaxed);
      gen_.fetch_add(1, std::memory_order_release);
#if defined(__linux__)
      if (sleepers_.load(std::memory_order_seq_cst) > 0)
        syscall(SYS_futex, reinterpret_cast<int*>(&gen_), FUTEX_WAKE_PRIVATE, INT_MAX, nullptr, nullptr, 0);
#endif
      return;
    }
    for (int k = 0; k < SPIN; ++k) {
      if (gen_.load(std::memory_order_acquire) != g) return;
#if defined(__SSE2__)
      _mm_pause();
#endif
    }
#if defined(__linux__)
    sleepers_.fetch_add(1, std::memory_order_seq_cst);
    while (gen_.load(std::memory_order_seq_cst) == g)
      syscall(SYS_futex, reinterpret_cast<int*>(&gen_), FUTEX_WAIT_PRIVATE, g, nullptr, nullptr, 0);
    sleepers_.fetch_sub(1, std::memory_order_relaxed);
#else
    while (gen_.load(std::memory_order_acquire) == g) {
    }
#endif
  }

 private:
  static constexpr int SPIN = 2000;  // pause instructions: about 10-40 us
  const int n_;
  alignas(64) std::atomic<int> count_{0};
  alignas(64) std::atomic<int> gen_{0};
  std::atomic<int> sleepers_{0};
};
static_assert(sizeof(std::atomic<int>) == sizeof(int), "futex on std::atomic<int>");

template <typename T>
struct Args {
  int64_t B, ny, nx, n_steps, threads;
  T dt, inv_dx, eta, keep, keep_h, half_dt, dx2, lap_s, void_c, diss_c, neg_dx;
  T jmin, jg, slope0, c_j2, c_j3, inv_jmin, inv_2jmin;
  // per member [B]
  const T *b2dt, *kin, *inv_ec, *rem_c;
  // constants: nr distinct rows [nr, nx] (free: two channels [2, nr, nx]); node row j reads row crow[j]; wy [ny],
  // wx [nx]. A strip has 3 distinct rows (bottom, interior, top), so these reads stay in cache
  const T *free, *area, *hia, *cmass, *wy, *wx;
  const int64_t* crow;
  int64_t nr;
  bool nt;  // write the next State with non-temporal stores (it does not fit in cache anyway)
  int64_t tile_cols;  // own columns per column tile (0: make_tiles' default)
  // state in, and the two output sets: u p phi force rate strain dissipated
  const T *in[7];
  T *A[7], *Bo[7];
};

template <typename T>
struct Ring {
  T* base = nullptr;
  int64_t stride = 0;
  T* row(int64_t j) const { return base + (j & (K - 1)) * stride; }
};

template <typename T>
struct Work {
  std::vector<T> mem;
  T* zero;  // a row of zeros (cell row -1 / ny-1, edge row -1 / ny-1)
  Ring<T> ph, Phh, gwh, dgh, Pvh, ph_p[2], vvh, u1[2], W1, sig[8], qm, phi1, Ph1, gw1, dg1, Pv1, vv1, q1, f1[2], p1[2],
      rt1;
  static constexpr int NR = 32;
  Ring<T>* rings[NR];
  int64_t width = 0;
  // zero every ring row from index m on (the zero boundary of a tile of m columns after a wider one)
  void clear_from(int64_t m) {
    if (m >= width) return;
    for (Ring<T>* R : rings)
      for (int64_t k = 0; k < K; ++k) std::memset(R->row(k) + m, 0, (width - m) * sizeof(T));
  }
  explicit Work(int64_t nx) {
    // every row padded to whole cache lines (cell rows: index 0 and nx stay zero); node rows start on a line,
    // cell rows one element before one, so that cell 0 (index 1) does: the vector loads and stores of the row
    // loops are aligned where they read and write index i
    constexpr int64_t L = 64 / sizeof(T);
    const int64_t w = (nx + 8 + L - 1) / L * L;
    Ring<T>* all[] = {&ph, &Phh, &gwh, &dgh, &Pvh, &ph_p[0], &ph_p[1], &vvh, &u1[0], &u1[1], &W1,
                      &sig[0], &sig[1], &sig[2], &sig[3], &sig[4], &sig[5], &sig[6], &sig[7], &qm, &phi1, &Ph1,
                      &gw1, &dg1, &Pv1, &vv1, &q1, &f1[0], &f1[1], &p1[0], &p1[1], &rt1};
    const Ring<T>* cells[] = {&gwh, &dgh, &W1, &sig[0], &sig[1], &sig[2], &sig[3], &sig[4], &sig[5], &sig[6],
                              &sig[7], &qm, &gw1, &dg1, &q1};
    const int64_t n = sizeof(all) / sizeof(all[0]);
    static_assert(sizeof(all) / sizeof(all[0]) == NR, "ring count");
    for (int64_t k = 0; k < n; ++k) rings[k] = all[k];
    width = w;
    mem.assign((n * K + 1) * w + 2 * L, T(0));
    T* first = mem.data() + L;  // one line in front: a cell ring's index -1 of row 0
    first += (L - (reinterpret_cast<uintptr_t>(first) / sizeof(T)) % L) % L;
    for (int64_t k = 0; k < n; ++k) {
      bool cell = false;
      for (const Ring<T>* c : cells) cell = cell || c == all[k];
      all[k]->base = first + k * K * w - (cell ? 1 : 0);
      all[k]->stride = w;
    }
    zero = first + n * K * w;
  }
};

template <typename T>
inline T g_of(T p) {
  T p2 = p * p;
  return (p2 * p) * (T(4) - T(3) * p);
}
template <typename T>
inline T dg_of(T p) {
  return ((T(12) * p) * p) * (T(1) - p);
}
template <typename T>
inline T min0(T x) {  // torch.clamp(x, max=0) (NaN stays NaN)
  return x > T(0) ? T(0) : x;
}
template <typename T>
inline T maxi(T a, T b) {  // torch.maximum(a, b)
  return a < b ? b : a;
}

// W and P = dW/dF of one triangle (mu units); NEO: regularised neo-Hookean (torchfrac/materials.py), else linear
template <typename T>
struct Law {  // constants of inv_j2 (torchfrac/materials.py), copied by value so loops see no aliasing
  T jmin, jg, slope0, c_j2, c_j3, inv_jmin, inv_2jmin;
};

// Law from the five constants of torchfrac.model.law_constants: jmin, jg, slope0, c_j2, c_j3
template <typename T>
inline Law<T> make_law(const double* d) {
  const T jmin = static_cast<T>(d[0]);
  return Law<T>{jmin, static_cast<T>(d[1]), static_cast<T>(d[2]), static_cast<T>(d[3]), static_cast<T>(d[4]),
                T(1) / jmin, T(1) / (jmin + jmin)};
}

template <typename T, bool NEO>
inline void material(const Law<T> a, T F11, T F12, T F21, T F22, T& W, T& P11, T& P12, T& P21, T& P22) {
  if constexpr (NEO) {
    T d = F11 * F22 - F12 * F21;
    // inv_j2: 1/max(d, jmin) and 1/(clamp(d, jg, jmin) + jmin); only one of the two depends on d
    bool hi = d >= a.jmin;
    T dl = d < a.jg ? a.jg : d;
    T e = hi ? d : dl + a.jmin;
    T ie = T(1) / e;
    T inv1 = hi ? ie : a.inv_jmin;
    T inv2 = hi ? a.inv_2jmin : ie;
    T dm = d - a.jg;
    T h = ((inv1 * inv1 + (T(8) * inv2) * inv2) - a.c_j2) + a.slope0 * (dm > T(0) ? T(0) : dm);
    T dh = ((((T(-2) * inv1) * inv1) * inv1) - (((T(16) * inv2) * inv2) * inv2)) + a.c_j3;
    W = T(0.5) * (((((F11 * F11 + F12 * F12) + F21 * F21) + F22 * F22) + h) - T(3));
    T c = T(0.5) * dh;
    P11 = F11 + c * F22;
    P12 = F12 - c * F21;
    P21 = F21 - c * F12;
    P22 = F22 + c * F11;
  } else {
    T e11 = F11 - T(1), e22 = F22 - T(1), e12 = T(0.5) * (F12 + F21), tr = e11 + e22;
    W = ((e11 * e11 + e22 * e22) + (T(2) * e12) * e12) + tr * tr;
    T s = T(2) * e12;
    P11 = T(2) * e11 + T(2) * tr;
    P12 = s;
    P21 = s;
    P22 = T(2) * e22 + T(2) * tr;
  }
}

// 0.25 ((C(j,i) + C(j,i-1)) + (C(j-1,i) + C(j-1,i-1))): _avg_T of padded cell rows hi (cell row j), lo (j-1)
template <typename T>
inline T avgT(const T* __restrict hi, const T* __restrict lo, int64_t i) {
  return T(0.25) * ((hi[i + 1] + hi[i]) + (lo[i + 1] + lo[i]));
}

// Cell row between node rows A0, A1 of a phase field: g + eta and g' of the cell mean (into padded cell rows
// gw, dg at index i for cell i), and the weighted vertical edge differences wx (A1 - A0) (c_phi_half, c_phi)
template <typename T>
inline void phase_cells(const T* __restrict A0, const T* __restrict A1, T* __restrict gw, T* __restrict dg,
                        T* __restrict pv, const T* __restrict wx, T eta, int64_t nx) {
  SIMD for (int64_t i = 0; i < nx - 1; ++i) {
    T pc = T(0.25) * (((A0[i] + A0[i + 1]) + A1[i]) + A1[i + 1]);
    gw[i] = g_of(pc) + eta;
    dg[i] = dg_of(pc);
  }
  SIMD for (int64_t i = 0; i < nx; ++i) pv[i] = wx[i] * (A1[i] - A0[i]);
}

// Cell mean of |v|^2 over the four corners of cell i between node rows 0 and 1 (the kinetic term, f = g), from
// the nodes' |v|^2 (vx^2 + vy^2, computed once per node by the stage that computes v)
template <typename T>
inline T v2_mean(const T* __restrict vv0, const T* __restrict vv1, int64_t i) {
  return T(0.25) * (((vv0[i] + vv0[i + 1]) + vv1[i]) + vv1[i + 1]);
}

// Copy a finished row of the next State from the ring to memory: plain stores, or, where the State does not fit in
// the caches, non-temporal ones (no read-for-ownership of the destination: 9 words per node less memory traffic).
// Either way the same values; band() ends with a store fence.
template <typename T>
inline void put_row(T* __restrict dst, const T* __restrict src, int64_t n, bool nt) {
#if defined(__SSE2__)
  if (nt) {
    int64_t i = 0;
    for (; i < n && (reinterpret_cast<uintptr_t>(dst + i) & 63) != 0; ++i) dst[i] = src[i];
    if constexpr (sizeof(T) == 4) {
#if defined(__AVX512F__)
      for (; i + 16 <= n; i += 16) _mm512_stream_ps(reinterpret_cast<float*>(dst + i), _mm512_loadu_ps(reinterpret_cast<const float*>(src + i)));
#elif defined(__AVX__)
      for (; i + 8 <= n; i += 8) _mm256_stream_ps(reinterpret_cast<float*>(dst + i), _mm256_loadu_ps(reinterpret_cast<const float*>(src + i)));
#else
      for (; i + 4 <= n; i += 4) _mm_stream_ps(reinterpret_cast<float*>(dst + i), _mm_loadu_ps(reinterpret_cast<const float*>(src + i)));
#endif
    } else {
#if defined(__AVX512F__)
      for (; i + 8 <= n; i += 8) _mm512_stream_pd(reinterpret_cast<double*>(dst + i), _mm512_loadu_pd(reinterpret_cast<const double*>(src + i)));
#elif defined(__AVX__)
      for (; i + 4 <= n; i += 4) _mm256_stream_pd(reinterpret_cast<double*>(dst + i), _mm256_loadu_pd(reinterpret_cast<const double*>(src + i)));
#else
      for (; i + 2 <= n; i += 2) _mm_stream_pd(reinterpret_cast<double*>(dst + i), _mm_loadu_pd(reinterpret_cast<const double*>(src + i)));
#endif
    }
    for (; i < n; ++i) dst[i] = src[i];
    return;
  }
#endif
  std::memcpy(dst, src, n * sizeof(T));
}

// Weighted horizontal edge differences of a node row into e[1..nx-1] (e[0], e[nx] stay zero)
template <typename T>
inline void row_edges(const T* __restrict o, T* __restrict e, T wy, int64_t nx) {
  SIMD for (int64_t i = 1; i < nx; ++i) e[i] = wy * (o[i] - o[i - 1]);
}

// A column tile of a member: own node columns [o0, o1), computed columns [c0, c0 + m) (own + halo)
struct Tile {
  int64_t o0, o1, c0, m;
};

// Column tiles of at most `cols` own columns, near-equal, with 4 halo columns inside the grid on either side.
// Default (cols 0): in float32 1536 columns, so that the rings of a tile (~800 KB) stay in L2 (1430 x 4286: 3
// tiles, 12 % faster on 2 threads of the 2-core VM); float64 untiled (tiles of 768 or 1536 columns were 8-16 %
// slower there: shorter vector rows, and at 1536 the rings do not fit in L2 anyway). The tiles depend only on
// nx, the dtype and `cols`, never on the thread count.
template <typename T>
std::vector<Tile> make_tiles(int64_t nx, int64_t cols) {
  if (cols <= 0) cols = sizeof(T) == 4 ? 1536 : nx;
  int64_t n = (nx + cols - 1) / cols;
  n = n < 1 ? 1 : (n > nx ? nx : n);
  std::vector<Tile> out;
  for (int64_t k = 0; k < n; ++k) {
    const int64_t o0 = nx * k / n, o1 = nx * (k + 1) / n;
    const int64_t c0 = o0 - 4 < 0 ? 0 : o0 - 4, c1 = o1 + 4 > nx ? nx : o1 + 4;
    out.push_back(Tile{o0, o1, c0, c1 - c0});
  }
  return out;
}

// One member, node rows [r0, r1) and columns tl.o0 .. tl.o1 of the final stage (own nodes), one step: src -> dst.
// The rows run on columns tl.c0 .. tl.c0 + tl.m: the own columns and up to 4 halo columns on either side (the
// stencil depth, as for rows), local index i = global column - tl.c0. A tile edge inside the grid is treated as
// a free edge, which makes the 4 outer columns wrong; they are not written.
template <typename T, bool DEG, bool QUENCH, bool NEO>
void band(const Args<T>& a, Work<T>& w, const Tile& tl, int64_t b, int64_t r0, int64_t r1, const T* const* src,
          T* const* dst, double& sum_d, double& sum_r) {
  const int64_t ny = a.ny, nx = a.nx, nn = ny * nx, nc = (ny - 1) * (nx - 1);
  const int64_t m = tl.m, c0 = tl.c0, io0 = tl.o0 - c0, no = tl.o1 - tl.o0;
  const int64_t io1 = io0 + no, nco = (tl.o1 < nx - 1 ? tl.o1 : nx - 1) - tl.o0;  // own nodes, own cells
  // inputs at local column 0 of the tile, outputs at its first own column
  const T* u = src[0] + b * 2 * nn + c0;
  const T* p = src[1] + b * 2 * nn + c0;
  const T* phi = src[2] + b * nn + c0;
  const T* force = src[3] + b * 2 * nn + c0;
  const T* rate = src[4] + b * nn + c0;
  const T* strain = src[5] + b * nc + c0;
  T* uo = dst[0] + b * 2 * nn + tl.o0;
  T* po = dst[1] + b * 2 * nn + tl.o0;
  T* phio = dst[2] + b * nn + tl.o0;
  T* fo = dst[3] + b * 2 * nn + tl.o0;
  T* ro = dst[4] + b * nn + tl.o0;
  T* Wo = dst[5] + b * nc + tl.o0;
  const T* cfree = a.free + c0;
  const T* carea = a.area + c0;
  const T* chia = a.hia + c0;
  const T* ccm = a.cmass + c0;
  const T b2dt = a.b2dt[b], kin = a.kin[b], inv_ec = a.inv_ec[b];
  const T dt = a.dt, eta = a.eta, keep = a.keep, keep_h = a.keep_h, half_dt = a.half_dt, dx2 = a.dx2;
  const T lap_s = a.lap_s, void_c = a.void_c, neg_dx = a.neg_dx, inv = a.inv_dx;
  const Law<T> law{a.jmin, a.jg, a.slope0, a.c_j2, a.c_j3, a.inv_jmin, a.inv_2jmin};
  const T* __restrict wxv = a.wx + c0;
  const bool nt = a.nt;
  const T* zero = w.zero;
  // rows each stage computes (lo inclusive, hi exclusive), from the stencil cone of the own rows
  static constexpr int LAG[9] = {0, 1, 1, 2, 2, 3, 3, 4, 4};
  static constexpr int HLO[9] = {4, 4, 3, 3, 2, 2, 1, 1, 0};
  static constexpr int HHI[9] = {4, 3, 3, 2, 2, 1, 1, 0, 0};
  int64_t lo[9], hi[9];
  for (int s = 0; s < 9; ++s) {
    const int64_t top = (s % 2 == 0) ? ny : ny - 1;  // node stages even, cell stages odd
    lo[s] = r0 - HLO[s] < 0 ? 0 : r0 - HLO[s];
    hi[s] = r1 + HHI[s] > top ? top : r1 + HHI[s];
  }
  auto cell = [&](const Ring<T>& R, int64_t j) -> const T* { return (j < 0 || j >= ny - 1) ? zero : R.row(j); };
  w.clear_from(m);  // ring entries past this tile's width (a wider tile's values) read as zero
  double sd = 0.0, sr = 0.0;
  for (int64_t r = r0 - 4; r < r1 + 4; ++r) {
    int64_t j;
    // S0 n_half: phi* = max(phi + dt/2 min(rate, 0), sqrt(theta) phi); horizontal edge differences of phi*
    j = r - LAG[0];
    if (j >= lo[0] && j < hi[0]) {
      const T* __restrict f = phi + j * nx;
      const T* __restrict rt = rate + j * nx;
      T* __restrict o = w.ph.row(j);
      T* __restrict e = w.Phh.row(j);
      SIMD for (int64_t i = 0; i < m; ++i) o[i] = maxi(f[i] + half_dt * min0(rt[i]), keep_h * f[i]);
      row_edges(o, e, a.wy[j], m);
    }
    // S1 c_phi_half: g + eta, g' of the cell mean of phi*; vertical edge differences
    j = r - LAG[1];
    if (j >= lo[1] && j < hi[1]) phase_cells(w.ph.row(j), w.ph.row(j + 1), w.gwh.row(j) + 1, w.dgh.row(j) + 1,
                                             w.Pvh.row(j), wxv, eta, m);
    // S2 n_drift: p* = p + dt/2 beta^2 F, v* = p*/M(phi*), u' = u + dt v*
    j = r - LAG[2];
    if (j >= lo[2] && j < hi[2]) {
      const T* __restrict gh = cell(w.gwh, j);
      const T* __restrict gl = cell(w.gwh, j - 1);
      const T* __restrict cm = ccm + a.crow[j] * nx;
      const bool own = j >= r0 && j < r1;
      const T* __restrict px = p + j * nx;
      const T* __restrict py = p + nn + j * nx;
      const T* __restrict fx = force + j * nx;
      const T* __restrict fy = force + nn + j * nx;
      const T* __restrict ux = u + j * nx;
      const T* __restrict uy = u + nn + j * nx;
      T* __restrict phx = w.ph_p[0].row(j);
      T* __restrict phy = w.ph_p[1].row(j);
      T* __restrict vv = w.vvh.row(j);
      T* __restrict u1x = w.u1[0].row(j);
      T* __restrict u1y = w.u1[1].row(j);
      SIMD for (int64_t i = 0; i < m; ++i) {
        const T M = DEG ? dx2 * avgT(gh, gl, i) : cm[i];
        const T hx = px[i] + b2dt * fx[i], hy = py[i] + b2dt * fy[i];
        const T ax = hx / M, ay = hy / M;
        phx[i] = hx;
        phy[i] = hy;
        if constexpr (DEG) vv[i] = ax * ax + ay * ay;
        u1x[i] = ux[i] + dt * ax;
        u1y[i] = uy[i] + dt * ay;
      }
      if (own) {
        put_row(uo + j * nx, u1x + io0, no, nt);
        put_row(uo + nn + j * nx, u1y + io0, no, nt);
      }
    }
    // S3 c_strain: W(u') and the eight edge stresses (four triangles), phi drive at the midpoint
    j = r - LAG[3];
    if (j >= lo[3] && j < hi[3]) {
      const T* __restrict x0 = w.u1[0].row(j);
      const T* __restrict x1 = w.u1[0].row(j + 1);
      const T* __restrict y0 = w.u1[1].row(j);
      const T* __restrict y1 = w.u1[1].row(j + 1);
      const T* __restrict vv0 = w.vvh.row(j);
      const T* __restrict vv1 = w.vvh.row(j + 1);
      const T* __restrict st = strain + j * (nx - 1);
      const T* __restrict dg = w.dgh.row(j) + 1;
      T* __restrict Wr = w.W1.row(j) + 1;
      T* __restrict q = w.qm.row(j) + 1;
      T* __restrict s0 = w.sig[0].row(j) + 1;
      T* __restrict s1 = w.sig[1].row(j) + 1;
      T* __restrict s2 = w.sig[2].row(j) + 1;
      T* __restrict s3 = w.sig[3].row(j) + 1;
      T* __restrict s4 = w.sig[4].row(j) + 1;
      T* __restrict s5 = w.sig[5].row(j) + 1;
      T* __restrict s6 = w.sig[6].row(j) + 1;
      T* __restrict s7 = w.sig[7].row(j) + 1;
      SIMD for (int64_t i = 0; i < m - 1; ++i) {
        T xb = (x0[i + 1] - x0[i]) * inv, xt = (x1[i + 1] - x1[i]) * inv;
        T xl = (x1[i] - x0[i]) * inv, xr = (x1[i + 1] - x0[i + 1]) * inv;
        T yb = (y0[i + 1] - y0[i]) * inv, yt = (y1[i + 1] - y1[i]) * inv;
        T yl = (y1[i] - y0[i]) * inv, yr = (y1[i + 1] - y0[i + 1]) * inv;
        T Wa, Wb, Wc, Wd, a11, a12, a21, a22, b11, b12, b21, b22, c11, c12, c21, c22, d11, d12, d21, d22;
        material<T, NEO>(law, T(1) + xb, xl, yb, T(1) + yl, Wa, a11, a12, a21, a22);  // SW
        material<T, NEO>(law, T(1) + xb, xr, yb, T(1) + yr, Wb, b11, b12, b21, b22);  // SE
        material<T, NEO>(law, T(1) + xt, xl, yt, T(1) + yl, Wc, c11, c12, c21, c22);  // NW
        material<T, NEO>(law, T(1) + xt, xr, yt, T(1) + yr, Wd, d11, d12, d21, d22);  // NE
        T W = T(0.25) * (((Wa + Wb) + Wc) + Wd);
        Wr[i] = W;
        s0[i] = T(0.25) * (a11 + b11);
        s1[i] = T(0.25) * (c11 + d11);
        s2[i] = T(0.25) * (a12 + c12);
        s3[i] = T(0.25) * (b12 + d12);
        s4[i] = T(0.25) * (a21 + b21);
        s5[i] = T(0.25) * (c21 + d21);
        s6[i] = T(0.25) * (a22 + c22);
        s7[i] = T(0.25) * (b22 + d22);
        T qq = (T(0.5) * (st[i] + W)) * inv_ec - T(1);
        if constexpr (DEG) {
          qq = qq - kin * v2_mean(vv0, vv1, i);
        }
        q[i] = dg[i] * qq;
      }
      if (j >= r0 && j < r1 && nco > 0) put_row(Wo + j * (nx - 1), Wr + io0, nco, nt);
    }
    // S4 n_phi: phi' = max(phi + dt min(R*, 0), theta phi); horizontal edge differences of phi'
    j = r - LAG[4];
    if (j >= lo[4] && j < hi[4]) {
      const T* __restrict f = phi + j * nx;
      const T* __restrict eh = w.Phh.row(j);
      const T* __restrict ev = cell(w.Pvh, j);
      const T* __restrict evl = cell(w.Pvh, j - 1);
      const T* __restrict qh = cell(w.qm, j);
      const T* __restrict ql = cell(w.qm, j - 1);
      const T* __restrict hia = chia + a.crow[j] * nx;
      T* __restrict o = w.phi1.row(j);
      T* __restrict e = w.Ph1.row(j);
      SIMD for (int64_t i = 0; i < m; ++i) {
        T lap = ((eh[i + 1] - eh[i]) + (ev[i] - evl[i])) * lap_s;  // eh[0], eh[m] stay zero
        T rr = (lap - avgT(qh, ql, i)) * hia[i];
        o[i] = maxi(f[i] + dt * min0(rr), keep * f[i]);
      }
      row_edges(o, e, a.wy[j], m);
      if (j >= r0 && j < r1) put_row(phio + j * nx, o + io0, no, nt);
    }
    // S5 c_phi: g + eta, g' of the cell mean of phi'; vertical edge differences
    j = r - LAG[5];
    if (j >= lo[5] && j < hi[5]) phase_cells(w.phi1.row(j), w.phi1.row(j + 1), w.gw1.row(j) + 1, w.dg1.row(j) + 1,
                                             w.Pv1.row(j), wxv, eta, m);
    // S6 n_kick: force of (g + eta) sigma, p' = p* + dt/2 beta^2 F', void quench, v' = p'/M(phi')
    j = r - LAG[6];
    if (j >= lo[6] && j < hi[6]) {
      const T* __restrict gh = cell(w.gw1, j);
      const T* __restrict gl = cell(w.gw1, j - 1);
      const T* sh[8];
      const T* sl[8];
      for (int k = 0; k < 8; ++k) {
        sh[k] = cell(w.sig[k], j);
        sl[k] = cell(w.sig[k], j - 1);
      }
      const T* __restrict fx = cfree + a.crow[j] * nx;
      const T* __restrict fy = cfree + (a.nr + a.crow[j]) * nx;
      const T* __restrict ar = carea + a.crow[j] * nx;
      const T* __restrict cm = ccm + a.crow[j] * nx;
      const T* __restrict phx = w.ph_p[0].row(j);
      const T* __restrict phy = w.ph_p[1].row(j);
      T* __restrict vv = w.vv1.row(j);
      const bool own = j >= r0 && j < r1;
      T* __restrict fox = w.f1[0].row(j);
      T* __restrict foy = w.f1[1].row(j);
      T* __restrict pox = w.p1[0].row(j);
      T* __restrict poy = w.p1[1].row(j);
      T rem = T(0);  // per row in T (as torch sums), rows summed in double
      const T *__restrict h0 = sh[0], *__restrict h1 = sh[1], *__restrict h2 = sh[2], *__restrict h3 = sh[3];
      const T *__restrict h4 = sh[4], *__restrict h5 = sh[5], *__restrict h6 = sh[6], *__restrict h7 = sh[7];
      const T *__restrict l0 = sl[0], *__restrict l1 = sl[1], *__restrict l2 = sl[2], *__restrict l3 = sl[3];
      const T *__restrict l4 = sl[4], *__restrict l5 = sl[5], *__restrict l6 = sl[6], *__restrict l7 = sl[7];
      _Pragma("omp simd reduction(+ : rem)") for (int64_t i = 0; i < m; ++i) {
        // corner (a, b) of the node's cells: (0,0) cell (j, i), (0,1) (j, i-1), (1,0) (j-1, i), (1,1) (j-1, i-1)
        const T g00 = gh[i + 1], g01 = gh[i], g10 = gl[i + 1], g11 = gl[i];
        T cx = ((-(g00 * h0[i + 1]) - g00 * h2[i + 1]) + (g01 * h0[i] - g01 * h3[i])) +
               ((g10 * l2[i + 1] - g10 * l1[i + 1]) + (g11 * l1[i] + g11 * l3[i]));
        T cy = ((-(g00 * h4[i + 1]) - g00 * h6[i + 1]) + (g01 * h4[i] - g01 * h7[i])) +
               ((g10 * l6[i + 1] - g10 * l5[i + 1]) + (g11 * l5[i] + g11 * l7[i]));
        T f1x = (neg_dx * cx) * fx[i];
        T f1y = (neg_dx * cy) * fy[i];
        T p1x = phx[i] + b2dt * f1x;
        T p1y = phy[i] + b2dt * f1y;
        T M = DEG ? dx2 * (T(0.25) * ((g00 + g01) + (g10 + g11))) : cm[i];
        if constexpr (QUENCH) {
          T kp = M < void_c * ar[i] ? T(0) : T(1);
          T ke = (p1x * p1x + p1y * p1y) / M;
          rem += (i >= io0 && i < io1) ? (T(1) - kp) * ke : T(0);  // own nodes only
          p1x = p1x * kp;
          p1y = p1y * kp;
        }
        if constexpr (DEG) {
          const T vx = p1x / M, vy = p1y / M;
          vv[i] = vx * vx + vy * vy;
        }
        fox[i] = f1x;
        foy[i] = f1y;
        pox[i] = p1x;
        poy[i] = p1y;
      }
      if (own) {
        sr += static_cast<double>(rem);
        for (int c = 0; c < 2; ++c) {
          put_row(fo + c * nn + j * nx, w.f1[c].row(j) + io0, no, nt);
          put_row(po + c * nn + j * nx, w.p1[c].row(j) + io0, no, nt);
        }
      }
    }
    // S7 c_drive: phi drive g' (W'/(e_c/mu) - 1 - |v'|^2 / (2 (e_c/mu) beta^2)) at the new state
    j = r - LAG[7];
    if (j >= lo[7] && j < hi[7]) {
      const T* __restrict vv0 = w.vv1.row(j);
      const T* __restrict vv1 = w.vv1.row(j + 1);
      const T* __restrict Wr = w.W1.row(j) + 1;
      const T* __restrict dg = w.dg1.row(j) + 1;
      T* __restrict q = w.q1.row(j) + 1;
      SIMD for (int64_t i = 0; i < m - 1; ++i) {
        T qq = Wr[i] * inv_ec - T(1);
        if constexpr (DEG) {
          qq = qq - kin * v2_mean(vv0, vv1, i);
        }
        q[i] = dg[i] * qq;
      }
    }
    // S8 n_rate: phi-rate at the new state; dissipation of the step
    j = r - LAG[8];
    if (j >= lo[8] && j < hi[8]) {
      const T* __restrict f = phi + j * nx;
      const T* __restrict f1 = w.phi1.row(j);
      const T* __restrict eh = w.Ph1.row(j);
      const T* __restrict ev = cell(w.Pv1, j);
      const T* __restrict evl = cell(w.Pv1, j - 1);
      const T* __restrict qh = cell(w.q1, j);
      const T* __restrict ql = cell(w.q1, j - 1);
      const T* __restrict hia = chia + a.crow[j] * nx;
      const T* __restrict ar = carea + a.crow[j] * nx;
      const bool direct = !nt && m == nx;  // one tile, plain stores: straight into the State
      T* __restrict o = direct ? ro + j * nx : w.rt1.row(j);
      T d = T(0);
      _Pragma("omp simd reduction(+ : d)") for (int64_t i = 0; i < m; ++i) {
        T lap = ((eh[i + 1] - eh[i]) + (ev[i] - evl[i])) * lap_s;  // eh[0], eh[m] stay zero
        o[i] = (lap - avgT(qh, ql, i)) * hia[i];
        T dp = f1[i] - f[i];
        d += (i >= io0 && i < io1) ? (ar[i] * dp) * dp : T(0);  // own nodes only
      }
      if (!direct) put_row(ro + j * nx, o + io0, no, nt);
      sd += static_cast<double>(d);
    }
  }
#if defined(__SSE2__)
  if (nt) _mm_sfence();  // the streamed rows are visible before the caller or the other threads read them
#endif
  sum_d += sd;
  sum_r += sr;
}

template <typename T, bool DEG, bool QUENCH>
inline void finish(const Args<T>& a, int64_t b, const T* const* src, T* const* dst, double sd, double sr) {
  T d = src[6][b] + a.diss_c * static_cast<T>(sd);
  if constexpr (QUENCH) d = d + static_cast<T>(sr) / a.rem_c[b];
  dst[6][b] = d;
}

template <typename T, bool DEG, bool QUENCH, bool NEO>
void run(const Args<T>& a) {
  const int64_t B = a.B, ny = a.ny, n = a.n_steps;
  const int64_t want = a.threads < 1 ? 1 : a.threads;
  auto io = [&](int64_t s, const T* const*& src, T* const*& dst) {
    dst = (s % 2 == 0) ? a.A : a.Bo;
    src = s == 0 ? a.in : ((s % 2 == 1) ? a.A : a.Bo);
  };
  std::vector<double> part(2 * 2 * want, 0.0);
  StepBarrier* bar = nullptr;
#pragma omp parallel num_threads(want)
  {
    // the work is split by the team the runtime actually gave (it may give fewer threads than asked)
    const int64_t nt = omp_get_num_threads(), t = omp_get_thread_num();
    const std::vector<Tile> tiles = make_tiles<T>(a.nx, a.tile_cols);
    int64_t wmax = 0;
    for (const Tile& tl : tiles) wmax = tl.m > wmax ? tl.m : wmax;
    Work<T> w(wmax);
    if (B % nt == 0) {  // whole members per thread, no synchronisation
      const int64_t per = B / nt;
      for (int64_t b = t * per; b < (t + 1) * per; ++b) {
        for (int64_t s = 0; s < n; ++s) {
          const T* const* src;
          T* const* dst;
          io(s, src, dst);
          double sd = 0.0, sr = 0.0;
          for (const Tile& tl : tiles) band<T, DEG, QUENCH, NEO>(a, w, tl, b, 0, ny, src, dst, sd, sr);
          finish<T, DEG, QUENCH>(a, b, src, dst, sd, sr);
        }
      }
    } else {  // every member in row bands of at least 8 rows, one barrier per step
      const int64_t nb = nt < ny / 8 ? nt : (ny / 8 < 1 ? 1 : ny / 8);
#pragma omp single
      bar = new StepBarrier(static_cast<int>(nt));  // the implicit barrier of single publishes it
      const int64_t r0 = t < nb ? ny * t / nb : 0, r1 = t < nb ? ny * (t + 1) / nb : 0;
      for (int64_t b = 0; b < B; ++b) {
        for (int64_t s = 0; s < n; ++s) {
          const T* const* src;
          T* const* dst;
          io(s, src, dst);
          // partial sums alternate between two halves by global step (member after member), so thread 0
          // reads one half after the barrier while the others already fill the other for the next step
          double* pp = part.data() + ((b * n + s) % 2) * 2 * nt;
          pp[2 * t] = 0.0;
          pp[2 * t + 1] = 0.0;
          if (r1 > r0)
            for (const Tile& tl : tiles) band<T, DEG, QUENCH, NEO>(a, w, tl, b, r0, r1, src, dst, pp[2 * t], pp[2 * t + 1]);
          bar->wait();
          if (t == 0) {
            double sd = 0.0, sr = 0.0;
            for (int64_t k = 0; k < nb; ++k) {
              sd += pp[2 * k];
              sr += pp[2 * k + 1];
            }
            finish<T, DEG, QUENCH>(a, b, src, dst, sd, sr);
          }
        }
      }
    }
  }
  delete bar;
}

template <typename T>
int dispatch(const int64_t* iv, const double* dv, void* const* ptr) {
  Args<T> a;
  a.B = iv[0];
  a.ny = iv[1];
  a.nx = iv[2];
  a.n_steps = iv[3];
  a.threads = iv[4];
  const bool deg = iv[5] != 0, quench = iv[6] != 0, neo = iv[7] != 0;
  a.nr = iv[8];
  a.nt = iv[9] != 0;
  a.tile_cols = iv[10];
  if (a.ny < 2 || a.nx < 2 || a.B < 1 || a.n_steps < 0 || a.nr < 1 || a.nr > a.ny) return 1;
  T* f[] = {&a.dt,     &a.inv_dx, &a.eta,    &a.keep, &a.keep_h, &a.half_dt, &a.dx2,
            &a.lap_s,  &a.void_c, &a.diss_c, &a.neg_dx, &a.jmin, &a.jg, &a.slope0, &a.c_j2, &a.c_j3};
  for (int k = 0; k < 16; ++k) *f[k] = static_cast<T>(dv[k]);
  const Law<T> law = make_law<T>(dv + 11);
  a.inv_jmin = law.inv_jmin;
  a.inv_2jmin = law.inv_2jmin;
  int k = 0;
  a.b2dt = static_cast<const T*>(ptr[k++]);
  a.kin = static_cast<const T*>(ptr[k++]);
  a.inv_ec = static_cast<const T*>(ptr[k++]);
  a.rem_c = static_cast<const T*>(ptr[k++]);
  a.free = static_cast<const T*>(ptr[k++]);
  a.area = static_cast<const T*>(ptr[k++]);
  a.hia = static_cast<const T*>(ptr[k++]);
  a.cmass = static_cast<const T*>(ptr[k++]);
  a.wy = static_cast<const T*>(ptr[k++]);
  a.wx = static_cast<const T*>(ptr[k++]);
  a.crow = static_cast<const int64_t*>(ptr[k++]);
  for (int64_t j = 0; j < a.ny; ++j)
    if (a.crow[j] < 0 || a.crow[j] >= a.nr) return 3;
  for (int m = 0; m < 7; ++m) a.in[m] = static_cast<const T*>(ptr[k++]);
  for (int m = 0; m < 7; ++m) a.A[m] = static_cast<T*>(ptr[k++]);
  for (int m = 0; m < 7; ++m) a.Bo[m] = static_cast<T*>(ptr[k++]);
  if (deg && quench && neo) run<T, true, true, true>(a);
  else if (deg && quench) run<T, true, true, false>(a);
  else if (deg && neo) run<T, true, false, true>(a);
  else if (deg) run<T, true, false, false>(a);
  else if (neo) run<T, false, false, true>(a);
  else run<T, false, false, false>(a);
  return 0;
}


// ---- The elastic force and cell energy of one grid: the static relaxation's hot loop (torchfrac/relax.py) ----
// Level.force = -(hx hy) edge_div(w sig) * free and Level.strain's cell mean <W>_c, formula by formula as
// torchfrac/model.py (_triangle_F, _edge_stress) and torchfrac/grid.py (edge_diff, edge_div) write them, in
// one pass. Each thread takes a band of node rows and computes the cell rows it needs (one halo row
// recomputed), so a node's four cell contributions are always summed in the same order: the result does
// not depend on the thread count.

// corner contributions of one cell row (index i: cell i; X00 node (j, i), X01 (j, i+1), X10 (j+1, i), X11
// (j+1, i+1); x then y component), and its cell means of W
template <typename T>
struct CellRow {
  std::vector<T> c[8];
  explicit CellRow(int64_t n) {
    for (auto& v : c) v.assign(n, T(0));
  }
};

template <typename T, bool NEO>
void cell_row(const Law<T> law, const T* __restrict ux, const T* __restrict uy, const T* __restrict w, int64_t j,
              int64_t nx, T hx, T hy, CellRow<T>* out, T* __restrict Wc) {
  const T ihx = T(1) / hx, ihy = T(1) / hy;
  const T* x0 = ux + j * nx;
  const T* x1 = x0 + nx;
  const T* y0 = uy + j * nx;
  const T* y1 = y0 + nx;
  const T* wr = out ? w + j * (nx - 1) : nullptr;  // the weights only enter the force
  for (int64_t i = 0; i < nx - 1; ++i) {
    const T e0 = (x0[i + 1] - x0[i]) * ihx, e1 = (x1[i + 1] - x1[i]) * ihx;
    const T e2 = (x1[i] - x0[i]) * ihy, e3 = (x1[i + 1] - x0[i + 1]) * ihy;
    const T g0 = (y0[i + 1] - y0[i]) * ihx, g1 = (y1[i + 1] - y1[i]) * ihx;
    const T g2 = (y1[i] - y0[i]) * ihy, g3 = (y1[i + 1] - y0[i + 1]) * ihy;
    T W[4], P11[4], P12[4], P21[4], P22[4];
    material<T, NEO>(law, T(1) + e0, e2, g0, T(1) + g2, W[0], P11[0], P12[0], P21[0], P22[0]);  // SW
    material<T, NEO>(law, T(1) + e0, e3, g0, T(1) + g3, W[1], P11[1], P12[1], P21[1], P22[1]);  // SE
    material<T, NEO>(law, T(1) + e1, e2, g1, T(1) + g2, W[2], P11[2], P12[2], P21[2], P22[2]);  // NW
    material<T, NEO>(law, T(1) + e1, e3, g1, T(1) + g3, W[3], P11[3], P12[3], P21[3], P22[3]);  // NE
    if (Wc) Wc[j * (nx - 1) + i] = (((W[0] + W[1]) + W[2]) + W[3]) / T(4);
    if (!out) continue;
    const T wi = wr[i];
    const T s0 = wi * (T(0.25) * (P11[0] + P11[1])), s1 = wi * (T(0.25) * (P11[2] + P11[3]));
    const T s2 = wi * (T(0.25) * (P12[0] + P12[2])), s3 = wi * (T(0.25) * (P12[1] + P12[3]));
    const T s4 = wi * (T(0.25) * (P21[0] + P21[1])), s5 = wi * (T(0.25) * (P21[2] + P21[3]));
    const T s6 = wi * (T(0.25) * (P22[0] + P22[2])), s7 = wi * (T(0.25) * (P22[1] + P22[3]));
    // edge_div: node (j+a, i+b) gets k[a][b] s / h of each edge kernel; force = -(hx hy) of that
    out->c[0][i] = (-s0 * ihx - s2 * ihy);
    out->c[1][i] = (s0 * ihx - s3 * ihy);
    out->c[2][i] = (-s1 * ihx + s2 * ihy);
    out->c[3][i] = (s1 * ihx + s3 * ihy);
    out->c[4][i] = (-s4 * ihx - s6 * ihy);
    out->c[5][i] = (s4 * ihx - s7 * ihy);
    out->c[6][i] = (-s5 * ihx + s6 * ihy);
    out->c[7][i] = (s5 * ihx + s7 * ihy);
  }
}

template <typename T, bool NEO>
void elastic_member(const Law<T> law, int64_t ny, int64_t nx, T hx, T hy, const T* u, const T* w, const T* fr,
                    T* force, T* Wc, int threads) {
  const T* ux = u;
  const T* uy = u + ny * nx;
  const T area = hx * hy;
  if (!force) {
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int64_t j = 0; j < ny - 1; ++j) cell_row<T, NEO>(law, ux, uy, w, j, nx, hx, hy, nullptr, Wc);
    return;
  }
  const int64_t per = (ny + threads - 1) / threads;
#pragma omp parallel num_threads(threads)
  {
    const int64_t t = omp_get_thread_num();
    const int64_t r0 = t * per, r1 = r0 + per < ny ? r0 + per : ny;
    if (r0 < r1) {
      CellRow<T> ra(nx), rb(nx);
      CellRow<T>* below = nullptr;  // cell row j - 1 (none below node row 0)
      CellRow<T>* buf = &ra;
      if (r0 > 0) {
        cell_row<T, NEO>(law, ux, uy, w, r0 - 1, nx, hx, hy, &ra, nullptr);
        below = &ra;
        buf = &rb;
      }
      for (int64_t j = r0; j < r1; ++j) {
        CellRow<T>* above = nullptr;  // cell row j (none above node row ny - 1)
        if (j < ny - 1) {
          cell_row<T, NEO>(law, ux, uy, w, j, nx, hx, hy, buf, Wc);
          above = buf;
        }
        for (int k = 0; k < 2; ++k) {
          const T* fm = fr + k * ny * nx + j * nx;
          T* o = force + k * ny * nx + j * nx;
          for (int64_t i = 0; i < nx; ++i) {
            T s = T(0);
            if (below) {
              if (i < nx - 1) s = s + below->c[4 * k + 2][i];
              if (i > 0) s = s + below->c[4 * k + 3][i - 1];
            }
            if (above) {
              if (i < nx - 1) s = s + above->c[4 * k][i];
              if (i > 0) s = s + above->c[4 * k + 1][i - 1];
            }
            o[i] = (-area * s) * fm[i];
          }
        }
        if (above) buf = above == &ra ? &rb : &ra;
        below = above;
      }
    }
  }
}

// iv: B, ny, nx, neo, threads, free_per_member; dv: hx, hy, then jmin, jg, slope0, c_j2, c_j3;
// ptr: u [B,2,ny,nx], w [B,ny-1,nx-1], free [2,ny,nx] (or [B,2,ny,nx]), force [B,2,ny,nx] or null,
// Wc [B,ny-1,nx-1] or null (w and free may be null without the force)
template <typename T>
int elastic_dispatch(const int64_t* iv, const double* dv, void* const* ptr) {
  const int64_t B = iv[0], ny = iv[1], nx = iv[2];
  const bool neo = iv[3] != 0, per_member = iv[5] != 0;
  const int threads = iv[4] > 0 ? static_cast<int>(iv[4]) : 1;
  if (ny < 2 || nx < 2 || B < 1) return 1;
  if (ptr[3] && (!ptr[1] || !ptr[2])) return 2;
  const T hx = static_cast<T>(dv[0]), hy = static_cast<T>(dv[1]);
  const Law<T> law = make_law<T>(dv + 2);
  const T* u = static_cast<const T*>(ptr[0]);
  const T* w = static_cast<const T*>(ptr[1]);
  const T* fr = static_cast<const T*>(ptr[2]);
  T* force = static_cast<T*>(ptr[3]);
  T* Wc = static_cast<T*>(ptr[4]);
  const int64_t nn = ny * nx, nc = (ny - 1) * (nx - 1);
  for (int64_t b = 0; b < B; ++b) {
    const T* ub = u + b * 2 * nn;
    const T* wb = force ? w + b * nc : nullptr;  // weights and free mask only enter the force
    const T* fb = !force ? nullptr : per_member ? fr + b * 2 * nn : fr;
    T* ob = force ? force + b * 2 * nn : nullptr;
    T* cb = Wc ? Wc + b * nc : nullptr;
    if (neo) elastic_member<T, true>(law, ny, nx, hx, hy, ub, wb, fb, ob, cb, threads);
    else elastic_member<T, false>(law, ny, nx, hx, hy, ub, wb, fb, ob, cb, threads);
  }
  return 0;
}


// ---- The phase field's gradient flow at fixed u inside a box: the loop of torchfrac/relax.py phi_flow ----
// rate = (-edge_div(edge_diff(P)) - cell_avg_T(g'(P_c) Wb)) / A2, P <- upd ? min(max(P + h rate, keep P), C) : P,
// n_steps times (each step from the previous step's P everywhere).
template <typename T>
void phase_flow_member(int64_t hb, int64_t wb, int64_t n_steps, T dx, T h, T keep, T* P, const T* C, const T* Wb,
                       const T* A2, const T* upd) {
  const int64_t nn = hb * wb, cw = wb - 1, nc = (hb - 1) * cw;
  std::vector<T> mem(nn + 4 * nc);
  T* Q = mem.data();
  T* k00 = Q + nn;
  T* k01 = k00 + nc;
  T* k10 = k01 + nc;
  T* k11 = k10 + nc;
  const T idx = T(1) / dx;
  T* cur = P;
  T* nxt = Q;
  for (int64_t n = 0; n < n_steps; ++n) {
    for (int64_t j = 0; j < hb - 1; ++j) {
      const T* p0 = cur + j * wb;
      const T* p1 = p0 + wb;
      for (int64_t i = 0; i < cw; ++i) {
        const int64_t c = j * cw + i;
        const T pc = T(0.25) * (((p0[i] + p0[i + 1]) + p1[i]) + p1[i + 1]);
        const T q = T(0.25) * (dg_of(pc) * Wb[c]);
        const T e0 = (p0[i + 1] - p0[i]) * idx, e1 = (p1[i + 1] - p1[i]) * idx;
        const T e2 = (p1[i] - p0[i]) * idx, e3 = (p1[i + 1] - p0[i + 1]) * idx;
        k00[c] = (-e0 - e2) * idx + q;
        k01[c] = (e0 - e3) * idx + q;
        k10[c] = (e2 - e1) * idx + q;
        k11[c] = (e1 + e3) * idx + q;
      }
    }
    for (int64_t j = 0; j < hb; ++j) {
      for (int64_t i = 0; i < wb; ++i) {
        const int64_t m = j * wb + i;
        const T pm = cur[m];
        if (upd[m] == T(0)) {
          nxt[m] = pm;
          continue;
        }
        T s = T(0);
        if (j > 0) {
          if (i < cw) s = s + k10[(j - 1) * cw + i];
          if (i > 0) s = s + k11[(j - 1) * cw + i - 1];
        }
        if (j < hb - 1) {
          if (i < cw) s = s + k00[j * cw + i];
          if (i > 0) s = s + k01[j * cw + i - 1];
        }
        T x = pm + h * (-s / A2[m]);
        x = maxi(x, keep * pm);
        nxt[m] = C[m] < x ? C[m] : x;
      }
    }
    T* t = cur;
    cur = nxt;
    nxt = t;
  }
  if (cur != P) std::memcpy(P, cur, sizeof(T) * nn);
}

// iv: B, hb, wb, n_steps, threads; dv: dx, h, keep; ptr: P [B,hb,wb] (in and out), C [B,hb,wb], Wb [B,hb-1,wb-1],
// A2 [hb,wb], upd [B,hb,wb] (0 or 1)
template <typename T>
int phase_flow_dispatch(const int64_t* iv, const double* dv, void* const* ptr) {
  const int64_t B = iv[0], hb = iv[1], wb = iv[2], n_steps = iv[3];
  const int threads = iv[4] > 0 ? static_cast<int>(iv[4]) : 1;
  if (hb < 2 || wb < 2 || B < 1 || n_steps < 0) return 1;
  const T dx = static_cast<T>(dv[0]), h = static_cast<T>(dv[1]), keep = static_cast<T>(dv[2]);
  T* P = static_cast<T*>(ptr[0]);
  const T* C = static_cast<const T*>(ptr[1]);
  const T* Wb = static_cast<const T*>(ptr[2]);
  const T* A2 = static_cast<const T*>(ptr[3]);
  const T* upd = static_cast<const T*>(ptr[4]);
  const int64_t nn = hb * wb, nc = (hb - 1) * (wb - 1);
#pragma omp parallel for num_threads(threads) schedule(static) if (B > 1)
  for (int64_t b = 0; b < B; ++b)
    phase_flow_member<T>(hb, wb, n_steps, dx, h, keep, P + b * nn, C + b * nn, Wb + b * nc, A2, upd + b * nn);
  return 0;
}

}  // namespace

extern "C" {
int torchfrac_fused_abi() { return 4; }
int torchfrac_fused_f32(const int64_t* iv, const double* dv, void* const* ptr) { return dispatch<float>(iv, dv, ptr); }
int torchfrac_fused_f64(const int64_t* iv, const double* dv, void* const* ptr) { return dispatch<double>(iv, dv, ptr); }
int torchfrac_elastic_f32(const int64_t* iv, const double* dv, void* const* ptr) {
  return elastic_dispatch<float>(iv, dv, ptr);
}
int torchfrac_elastic_f64(const int64_t* iv, const double* dv, void* const* ptr) {
  return elastic_dispatch<double>(iv, dv, ptr);
}
int torchfrac_phase_flow_f32(const int64_t* iv, const double* dv, void* const* ptr) {
  return phase_flow_dispatch<float>(iv, dv, ptr);
}
int torchfrac_phase_flow_f64(const int64_t* iv, const double* dv, void* const* ptr) {
  return phase_flow_dispatch<double>(iv, dv, ptr);
}
}
