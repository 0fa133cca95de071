// Fused CPU kernel of one OSFD layer step: adaptive (or fixed) leak, LIF charge, spike, soft reset.
// Same math as osfd_torchrl/spiking/lif.py (the reference); one pass over the data instead of ~15
// element-wise kernels, and an analytic backward instead of ~25 autograd nodes.
//
// Layout: c, v, psi are float32 [N, G, M] (made contiguous here): N samples, G leak groups (1 per sample,
// C per channel, H per neuron), M elements per group. init is bool [N]: a step-mode episode starts there,
// so the carried membrane and the cosine count as zero.
#include <torch/extension.h>
#include <cmath>
#include <vector>

namespace {
constexpr float kCosEps = 1e-12f;
constexpr float kPi = 3.14159265358979323846f;

inline float surrogate_grad(float x, int64_t kind, float alpha) {
  if (kind == 0) {  // ATan: (alpha/2) / (1 + (pi/2 * alpha * x)^2)
    float z = 0.5f * kPi * alpha * x;
    return 0.5f * alpha / (1.f + z * z);
  }
  float sg = 1.f / (1.f + std::exp(-alpha * x));  // sigmoid: alpha * sig * (1 - sig)
  return alpha * sg * (1.f - sg);
}

inline at::Tensor opt_contig(const c10::optional<at::Tensor>& t) {
  return t.has_value() && t->defined() ? t->contiguous() : at::Tensor();
}
inline const float* fptr(const at::Tensor& t) { return t.defined() ? t.data_ptr<float>() : nullptr; }
inline const bool* bptr(const at::Tensor& t) { return t.defined() ? t.data_ptr<bool>() : nullptr; }

// The forward loops are compiled for AVX-512, AVX2 and baseline x86-64 and picked at load time
// (GCC function multi-versioning), so one cached build stays valid on any x86-64 node.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define OSFD_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define OSFD_CLONES
#endif
typedef float v16f __attribute__((vector_size(64)));
typedef float v4f __attribute__((vector_size(16)));

// dot(a, b), |a|^2, |b|^2 with 16-wide vector accumulators (lowered to the target's registers).
OSFD_CLONES void sums3(const float* __restrict a, const float* __restrict b, int64_t M, float& dot, float& aa,
                       float& bb) {
  v16f d = {0}, x = {0}, y = {0};
  int64_t i = 0;
  for (; i + 16 <= M; i += 16) {
    v16f av, bv;
    __builtin_memcpy(&av, a + i, 64); __builtin_memcpy(&bv, b + i, 64);
    d += av * bv; x += av * av; y += bv * bv;
  }
  float ds = 0.f, xs = 0.f, ys = 0.f;
  for (int k = 0; k < 16; ++k) { ds += d[k]; xs += x[k]; ys += y[k]; }
  for (; i < M; ++i) { ds += a[i] * b[i]; xs += a[i] * a[i]; ys += b[i] * b[i]; }
  dot += ds; aa += xs; bb += ys;
}

// u = te * v + c (v may be null: u = c); s = u > th; v_next = u - th * s. Branch-free.
OSFD_CLONES void charge_fire(const float* __restrict c, const float* __restrict v, float te, float th,
                             float* __restrict s, float* __restrict vn, int64_t M) {
  if (v) {
    for (int64_t i = 0; i < M; ++i) {
      const float u = te * v[i] + c[i];
      const float spike = static_cast<float>(u > th);
      s[i] = spike; vn[i] = u - th * spike;
    }
  } else {
    for (int64_t i = 0; i < M; ++i) {
      const float u = c[i];
      const float spike = static_cast<float>(u > th);
      s[i] = spike; vn[i] = u - th * spike;
    }
  }
}

struct Leak {
  float tau_fixed, tmin, trange, beta, th;
  bool adaptive;
};

// One layer step on raw [N, G, M] buffers; stats (tau, cos, |c|^2, |psi|^2 per group) only where
// the backward needs them (st may be null).
void layer_forward(const float* cp, const float* vp, const float* pp, const bool* ip, int64_t N, int64_t G,
                   int64_t M, const Leak& L, float* sp, float* vnp, float* st) {
  for (int64_t n = 0; n < N; ++n) {
    const float k = (ip && ip[n]) ? 0.f : 1.f;
    for (int64_t g = 0; g < G; ++g) {
      const int64_t off = (n * G + g) * M;
      const float* cb = cp + off;
      float tau = L.tau_fixed, cosv = 0.f, cc = 0.f, ppn = 0.f;
      if (L.adaptive) {
        if (pp) {
          float dot = 0.f;
          sums3(cb, pp + off, M, dot, cc, ppn);
          cosv = dot / std::sqrt(std::max(cc * ppn, kCosEps));
        }
        tau = L.tmin + L.trange / (1.f + std::exp(-L.beta * cosv * k));
      }
      if (st) {
        float* stg = st + (n * G + g) * 4;
        stg[0] = tau; stg[1] = cosv; stg[2] = cc; stg[3] = ppn;
      }
      charge_fire(cb, vp ? vp + off : nullptr, tau * k, L.th, sp + off, vnp + off, M);
    }
  }
}

// Backward of the charge/fire/reset for one group: du = gs * g'(x) + gv * (1 - th * g'(x)) (or gv when
// the reset is detached), dc = du, dv = du * te; returns sum(du * v) (the gradient of te).
// ATan runs on 4-wide vectors; sigmoid needs exp and stays scalar.
template <bool DETACH>
inline float backward_group(const float* __restrict c, const float* __restrict v, const float* __restrict gs,
                            const float* __restrict gv, float te, float th, int64_t kind, float a,
                            float* __restrict dc, float* __restrict dv, int64_t M) {
  int64_t i = 0;
  float dte = 0.f;
  if (kind == 0) {
    const float h = 0.5f * kPi * a, half_a = 0.5f * a;
    v4f acc = {0, 0, 0, 0};
    for (; i + 4 <= M; i += 4) {
      v4f cv, vv, gsv, gvv;
      __builtin_memcpy(&cv, c + i, 16); __builtin_memcpy(&vv, v + i, 16);
      __builtin_memcpy(&gsv, gs + i, 16); __builtin_memcpy(&gvv, gv + i, 16);
      const v4f z = (te * vv + cv - th) * h;
      const v4f g = half_a / (1.f + z * z);
      const v4f du = DETACH ? gsv * g + gvv : gsv * g + gvv * (1.f - th * g);
      __builtin_memcpy(dc + i, &du, 16);
      if (dv) { const v4f d = du * te; __builtin_memcpy(dv + i, &d, 16); }
      acc += du * vv;
    }
    dte = acc[0] + acc[1] + acc[2] + acc[3];
  }
  for (; i < M; ++i) {
    const float g = surrogate_grad(te * v[i] + c[i] - th, kind, a);
    const float du = DETACH ? gs[i] * g + gv[i] : gs[i] * g + gv[i] * (1.f - th * g);
    dc[i] = du;
    if (dv) dv[i] = du * te;
    dte += du * v[i];
  }
  return dte;
}

// ------------------------------------------------------------------ event-driven synapse
// A spiking layer's input is mostly zeros (and its nonzeros mostly ones), so y = b + x W^T sums the
// weight columns of the active inputs instead of multiplying all of them. nn.Linear keeps W as
// [O, K]; per call, 16 rows at a time are transposed into an L1-sized [K, 16] tile so that one active
// input's contribution to 16 outputs is one contiguous vector. Nothing is cached: the weights are
// read as they are now (optimizers and collectors update them in place, without a version bump).
typedef int v16i __attribute__((vector_size(64)));

// One butterfly stage of a 16x16 transpose held as 16 row vectors: swaps bit K of the row index
// with bit K of the column index; after stages 0..3, r[j][i] holds the old r[i][j].
template <int K>
inline void transpose_stage(v16f* r) {
  static const v16i lo[4] = {{0, 16, 2, 18, 4, 20, 6, 22, 8, 24, 10, 26, 12, 28, 14, 30},
                             {0, 1, 16, 17, 4, 5, 20, 21, 8, 9, 24, 25, 12, 13, 28, 29},
                             {0, 1, 2, 3, 16, 17, 18, 19, 8, 9, 10, 11, 24, 25, 26, 27},
                             {0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23}};
  static const v16i hi[4] = {{1, 17, 3, 19, 5, 21, 7, 23, 9, 25, 11, 27, 13, 29, 15, 31},
                             {2, 3, 18, 19, 6, 7, 22, 23, 10, 11, 26, 27, 14, 15, 30, 31},
                             {4, 5, 6, 7, 20, 21, 22, 23, 12, 13, 14, 15, 28, 29, 30, 31},
                             {8, 9, 10, 11, 12, 13, 14, 15, 24, 25, 26, 27, 28, 29, 30, 31}};
  constexpr int m = 1 << K;
  for (int i = 0; i < 16; ++i) {
    if (i & m) continue;
    const v16f a = r[i], b = r[i | m];
    r[i] = __builtin_shuffle(a, b, lo[K]);
    r[i | m] = __builtin_shuffle(a, b, hi[K]);
  }
}

// tile[j * 16 + r] = W[r * K + j] for the first `rows` (<= 16) rows of W; the other rows are zero.
OSFD_CLONES void transpose_tile(const float* __restrict W, int64_t K, int64_t rows, float* __restrict tile) {
  int64_t j0 = 0;
  if (rows == 16) {
    for (; j0 + 16 <= K; j0 += 16) {
      v16f r[16];
      for (int i = 0; i < 16; ++i) __builtin_memcpy(&r[i], W + i * K + j0, 64);
      transpose_stage<0>(r); transpose_stage<1>(r); transpose_stage<2>(r); transpose_stage<3>(r);
      for (int i = 0; i < 16; ++i) __builtin_memcpy(tile + (j0 + i) * 16, &r[i], 64);
    }
  }
  for (int64_t j = j0; j < K; ++j)
    for (int64_t i = 0; i < 16; ++i) tile[j * 16 + i] = i < rows ? W[i * K + j] : 0.f;
}

// kSetBits.pos[m]: the positions of the set bits of the byte m, ascending (8 KB, zero-padded).
struct SetBits {
  alignas(32) int32_t pos[256][8];
  SetBits() {
    for (int m = 0; m < 256; ++m) {
      int k = 0;
      for (int b = 0; b < 8; ++b)
        if (m >> b & 1) pos[m][k++] = b;
      for (; k < 8; ++k) pos[m][k] = 0;
    }
  }
};
const SetBits kSetBits;

// Bit i of the result is set where byte i of b (0x00 or 0xFF) is set (packs the top bits).
inline uint32_t byte_mask8(uint64_t b) { return (uint32_t)(((b & 0x8080808080808080ULL) * 0x0002040810204081ULL) >> 56); }

// The column indices of the nonzeros of each row of x [N, K]: row n's are idx[start[n] .. start[n + 1]).
// Branch-free, 8 columns at a time: a byte mask of the nonzeros picks their positions from a table,
// all 8 slots are written and the count advances by the mask's popcount (idx needs 8 spare slots).
OSFD_CLONES void compact_rows(const float* __restrict x, int64_t N, int64_t K, int32_t* __restrict idx,
                              int64_t* __restrict start) {
  typedef signed char v16c __attribute__((vector_size(16)));
  typedef int v8i __attribute__((vector_size(32)));
  int64_t k = 0;
  for (int64_t n = 0; n < N; ++n) {
    start[n] = k;
    const float* xn = x + n * K;
    int64_t j0 = 0;
    for (; j0 + 16 <= K; j0 += 16) {
      v16f xv;
      __builtin_memcpy(&xv, xn + j0, 64);
      const v16c nz = __builtin_convertvector(xv != 0.f, v16c);
      uint64_t half[2];
      __builtin_memcpy(half, &nz, 16);
      for (int h = 0; h < 2; ++h) {
        const uint32_t m = byte_mask8(half[h]);
        v8i pos;
        __builtin_memcpy(&pos, kSetBits.pos[m], 32);
        const v8i out = pos + (int)(j0 + 8 * h);
        __builtin_memcpy(idx + k, &out, 32);
        k += __builtin_popcount(m);
      }
    }
    for (; j0 < K; ++j0) {
      idx[k] = (int32_t)j0;
      k += xn[j0] != 0.f;
    }
  }
  start[N] = k;
}

// Whether every nonzero of x[0..n) is 1.
OSFD_CLONES bool all_binary(const float* __restrict x, int64_t n) {
  int64_t graded = 0;
  for (int64_t i = 0; i < n; ++i) graded += (x[i] != 0.f) & (x[i] != 1.f);
  return graded == 0;
}

// y[n, r] = b[r] + sum over row n's nonzeros j of x[n, j] * tile[j][r], for r < rows (<= 16);
// y points at this tile's first column, rows of y are O apart. BINARY (all nonzeros are 1) skips
// the multiply.
template <bool BINARY>
OSFD_CLONES void accumulate_tile(const float* __restrict tile, const int32_t* __restrict idx,
                                 const float* __restrict x, int64_t K, const int64_t* __restrict start,
                                 int64_t N, const float* __restrict bias, int64_t rows, float* __restrict y,
                                 int64_t O) {
  v16f b = {0};
  if (bias) __builtin_memcpy(&b, bias, rows * 4);
  for (int64_t n = 0; n < N; ++n) {
    const float* val = x + n * K;
    v16f a0 = b, a1 = {0}, a2 = {0}, a3 = {0};  // four chains hide the add latency
    int64_t q = start[n];
    const int64_t end = start[n + 1];
    for (; q + 4 <= end; q += 4) {
      v16f w0, w1, w2, w3;
      __builtin_memcpy(&w0, tile + (int64_t)idx[q] * 16, 64);
      __builtin_memcpy(&w1, tile + (int64_t)idx[q + 1] * 16, 64);
      __builtin_memcpy(&w2, tile + (int64_t)idx[q + 2] * 16, 64);
      __builtin_memcpy(&w3, tile + (int64_t)idx[q + 3] * 16, 64);
      if (BINARY) { a0 += w0; a1 += w1; a2 += w2; a3 += w3; }
      else { a0 += val[idx[q]] * w0; a1 += val[idx[q + 1]] * w1; a2 += val[idx[q + 2]] * w2; a3 += val[idx[q + 3]] * w3; }
    }
    for (; q < end; ++q) {
      v16f w;
      __builtin_memcpy(&w, tile + (int64_t)idx[q] * 16, 64);
      if (BINARY) a0 += w; else a0 += val[idx[q]] * w;
    }
    a0 = (a0 + a1) + (a2 + a3);
    __builtin_memcpy(y + n * O, &a0, rows * 4);
  }
}
}  // namespace

inline Leak make_leak(double tau_fixed, bool adaptive, double tau_min, double tau_max, double beta,
                      double threshold) {
  return Leak{(float)tau_fixed, (float)tau_min, (float)(tau_max - tau_min), (float)beta, (float)threshold, adaptive};
}


// Cost model in ns, fitted on the development machine (AVX-512, one thread, K = 512, O = 4..512,
// batch 8-64). Dense (at::linear): ~5 us per call + 0.4 per input + 0.014 per multiply-add + 0.08 per
// weight streamed (skinny outputs pay the per-input term: a 512 -> 4 read-out at batch 64 takes ~16 us).
// Event-driven: 0.1 per weight transposed + 0.17 per input compacted + 3.6 per (sample, 16-output
// tile) + 0.34 per (active input, tile) added (graded inputs: the multiply costs ~30% more).
// Below 8 samples dense always wins (the transpose costs more than the product). Once the lists of
// active inputs outgrow L1 (> 64 KB: batch 256 at 30%) an add costs ~0.42. With T intra-op threads
// the dense product speeds up ~1 + 0.7 (T - 1) min(1, N / 64) (measured with 2: 1.2x at batch 16,
// 1.7x at 64, 1.9x at 256); the event-driven path runs on one.
constexpr double kDenseCall = 5000, kDenseInput = 0.4, kDenseMac = 0.014, kDenseWeight = 0.08;
constexpr double kTranspose = 0.1, kCompact = 0.17, kSampleTile = 3.6, kEventAdd = 0.34;
constexpr int64_t kEventMinBatch = 8;

// y = linear(x, w, b) for x [N, K]. mode 0: event-driven where the cost model says it is cheaper
// (x mostly zeros), 1: always event-driven, 2: always at::linear (what nn.Linear runs).
// binary: 1 where the caller knows every nonzero of x is 1 (spikes), 0 where not, -1: look.
at::Tensor synapse_forward(const at::Tensor& x_in, const at::Tensor& w_in, const c10::optional<at::Tensor>& b_in,
                           int64_t mode, int64_t binary_in) {
  const int64_t N = x_in.size(0), K = x_in.size(1), O = w_in.size(0);
  if (mode == 2 || (mode == 0 && N < kEventMinBatch)) return at::linear(x_in, w_in, b_in);
  const int64_t tiles = (O + 15) / 16;
  const double threads = 1 + 0.7 * (at::get_num_threads() - 1) * std::min(1.0, N / 64.0);
  const double dense_ns = kDenseCall + (kDenseInput * N * K + kDenseMac * N * K * O + kDenseWeight * K * O) / threads;
  const double fixed_ns = kTranspose * K * tiles * 16 + kCompact * N * K + kSampleTile * N * tiles;  // no spike
  if (mode == 0 && fixed_ns >= dense_ns) return at::linear(x_in, w_in, b_in);
  const at::Tensor x = x_in.contiguous();
  const float* xp = x.data_ptr<float>();
  thread_local std::vector<int32_t> idx;  // scratch kept per thread: no allocation, no zeroing per call
  thread_local std::vector<int64_t> start;
  if ((int64_t)idx.size() < N * K + 8) idx.resize(N * K + 8);
  if ((int64_t)start.size() < N + 1) start.resize(N + 1);
  compact_rows(xp, N, K, idx.data(), start.data());
  const bool binary = binary_in < 0 ? all_binary(xp, N * K) : binary_in == 1;
  const double add = (start[N] * (int64_t)sizeof(int32_t) > 65536 ? 0.42 : kEventAdd) * (binary ? 1.0 : 1.3);
  if (mode == 0 && fixed_ns + add * start[N] * tiles >= dense_ns)
    return at::linear(x_in, w_in, b_in);
  const at::Tensor w = w_in.contiguous();
  const at::Tensor b = b_in.has_value() && b_in->defined() ? b_in->contiguous() : at::Tensor();
  auto y = at::empty({N, O}, x.options());
  auto tile = at::empty({K * 16}, x.options());  // 64-byte aligned: every tile load is one cache line
  const float *W = w.data_ptr<float>(), *bp = fptr(b);
  float *yp = y.data_ptr<float>(), *tp = tile.data_ptr<float>();
  for (int64_t o0 = 0; o0 < O; o0 += 16) {
    const int64_t rows = std::min<int64_t>(16, O - o0);
    transpose_tile(W + o0 * K, K, rows, tp);
    const float* bo = bp ? bp + o0 : nullptr;
    if (binary) accumulate_tile<true>(tp, idx.data(), xp, K, start.data(), N, bo, rows, yp + o0, O);
    else accumulate_tile<false>(tp, idx.data(), xp, K, start.data(), N, bo, rows, yp + o0, O);
  }
  return y;
}

// Returns {spikes, v_next, stats[N, G, 4] = (tau, cos, |c|^2, |psi|^2)} (stats empty unless need_stats).
std::vector<at::Tensor> lif_forward(const at::Tensor& c_in, const c10::optional<at::Tensor>& v_in,
                                    const c10::optional<at::Tensor>& psi_in, const c10::optional<at::Tensor>& init_in,
                                    int64_t groups, double tau_fixed, bool adaptive, double tau_min,
                                    double tau_max, double beta, double threshold, bool need_stats) {
  const at::Tensor c = c_in.contiguous(), v = opt_contig(v_in), psi = opt_contig(psi_in), init = opt_contig(init_in);
  const int64_t N = c.size(0), G = groups, M = c.numel() / (N * G);
  auto s = at::empty_like(c), vn = at::empty_like(c);
  auto stats = need_stats ? at::empty({N, G, 4}, c.options()) : at::Tensor();
  layer_forward(c.data_ptr<float>(), fptr(v), fptr(psi), bptr(init), N, G, M,
                make_leak(tau_fixed, adaptive, tau_min, tau_max, beta, threshold), s.data_ptr<float>(),
                vn.data_ptr<float>(), need_stats ? stats.data_ptr<float>() : nullptr);
  return {s, vn, stats};
}

// A whole core's step for linear synapses: per time step and layer, c = linear(h, W_l, b_l), then
// the layer step; the read-out sees the spike average. The first synapse (dense input) runs
// at::linear, as nn.Linear does; the others see spikes and run synapse_forward with `mode`. v and
// psi hold one entry per layer (undefined = fresh). keep (time_steps = 1 only): also return each
// layer's spikes and backward statistics. Returns {out, v_next[L], c[L] (the next psi)
// [, spikes[L], stats[L]]}.
// Acting (no autograd): event = true lets the spiking synapses run event-driven where cheaper.
// Training (one autograd node): event = false (every synapse on at::linear, what nn.Linear runs),
// keep = true for stack_backward.
std::vector<at::Tensor> stack_forward(const at::Tensor& x, const std::vector<at::Tensor>& weights,
                                      const std::vector<c10::optional<at::Tensor>>& biases,
                                      const c10::optional<at::Tensor>& readout_w,
                                      const c10::optional<at::Tensor>& readout_b,
                                      std::vector<c10::optional<at::Tensor>> v, std::vector<c10::optional<at::Tensor>> psi,
                                      const c10::optional<at::Tensor>& init_in, const std::vector<int64_t>& groups,
                                      int64_t time_steps, double tau_fixed, bool adaptive, double tau_min,
                                      double tau_max, double beta, double threshold, bool event, bool keep) {
  const int64_t L = (int64_t)weights.size(), mode = event ? 0 : 2;
  const Leak leak = make_leak(tau_fixed, adaptive, tau_min, tau_max, beta, threshold);
  TORCH_CHECK(!keep || time_steps == 1, "stack_forward: keep needs time_steps == 1");
  at::Tensor init = opt_contig(init_in);
  const at::Tensor c_in = at::linear(x, weights[0], biases[0]).contiguous();
  at::Tensor acc;
  std::vector<at::Tensor> vn(L), cs(L), ss(L), st(L);
  for (int64_t t = 0; t < time_steps; ++t) {
    at::Tensor h;
    for (int64_t l = 0; l < L; ++l) {
      const at::Tensor c = l == 0 ? c_in : synapse_forward(h, weights[l], biases[l], mode, 1).contiguous();
      const at::Tensor vl = opt_contig(v[l]), pl = leak.adaptive ? opt_contig(psi[l]) : at::Tensor();
      const int64_t N = c.size(0), G = groups[l], M = c.numel() / (N * G);
      ss[l] = at::empty_like(c);
      vn[l] = at::empty_like(c);
      if (keep) st[l] = at::empty({N, G, 4}, c.options());
      layer_forward(c.data_ptr<float>(), fptr(vl), fptr(pl), bptr(init), N, G, M, leak, ss[l].data_ptr<float>(),
                    vn[l].data_ptr<float>(), keep ? st[l].data_ptr<float>() : nullptr);
      cs[l] = c;
      h = ss[l];
    }
    for (int64_t l = 0; l < L; ++l) { v[l] = vn[l]; psi[l] = cs[l]; }
    init = at::Tensor();
    acc = t == 0 ? h : acc.add_(h);
  }
  if (time_steps > 1) acc.div_((double)time_steps);
  std::vector<at::Tensor> out;
  out.reserve(1 + 4 * L);
  const bool has_readout = readout_w.has_value() && readout_w->defined();
  out.push_back(has_readout ? synapse_forward(acc, *readout_w, readout_b, mode, time_steps == 1) : acc);
  std::vector<std::vector<at::Tensor>*> groups_out = {&vn, &cs};
  if (keep) groups_out.insert(groups_out.end(), {&ss, &st});
  for (auto* group : groups_out)
    for (int64_t l = 0; l < L; ++l) out.push_back((*group)[l]);
  return out;
}

// Returns {d_current, d_v, d_psi} (undefined tensors where not needed).
std::vector<at::Tensor> lif_backward(const c10::optional<at::Tensor>& grad_s, const c10::optional<at::Tensor>& grad_v,
                                     const at::Tensor& c, const c10::optional<at::Tensor>& v_in,
                                     const c10::optional<at::Tensor>& psi_in, const c10::optional<at::Tensor>& init_in,
                                     const at::Tensor& stats, int64_t groups, bool adaptive, double tau_min,
                                     double tau_max, double beta, double threshold, int64_t kind, double alpha,
                                     bool detach_reset, bool need_dv, bool need_dpsi) {
  const at::Tensor v = opt_contig(v_in), psi = opt_contig(psi_in), init = opt_contig(init_in);
  const at::Tensor gs_t = opt_contig(grad_s), gv_t = opt_contig(grad_v);
  const int64_t N = c.size(0), G = groups, M = c.numel() / (N * G);
  auto dc = at::empty_like(c);
  at::Tensor dv = need_dv ? at::empty_like(c) : at::Tensor();
  at::Tensor dpsi = need_dpsi ? at::zeros_like(c) : at::Tensor();
  const float *gsp = fptr(gs_t), *gvp = fptr(gv_t), *cp = c.data_ptr<float>(), *vp = fptr(v), *pp = fptr(psi),
              *st = stats.data_ptr<float>();
  const bool* ip = bptr(init);
  float *dcp = dc.data_ptr<float>(), *dvp = need_dv ? dv.data_ptr<float>() : nullptr,
        *dpp = need_dpsi ? dpsi.data_ptr<float>() : nullptr;
  const std::vector<float> zeros((vp && gsp && gvp) ? 0 : M, 0.f);  // stands in for an absent v or grad
  const float th = (float)threshold, trange = (float)(tau_max - tau_min), b = (float)beta, a = (float)alpha;
  for (int64_t n = 0; n < N; ++n) {
    const float k = (ip && ip[n]) ? 0.f : 1.f;
    for (int64_t g = 0; g < G; ++g) {
      const int64_t off = (n * G + g) * M;
      const float* stg = st + (n * G + g) * 4;
      const float tau = stg[0], cosv = stg[1], cc = stg[2], ppn = stg[3], te = tau * k;
      const float* cb = cp + off;
      float* dcb = dcp + off;
      const float* vb = vp ? vp + off : zeros.data();
      const float* gsb = gsp ? gsp + off : zeros.data();
      const float* gvb = gvp ? gvp + off : zeros.data();
      float* dvb = dvp ? dvp + off : nullptr;
      const float dte = detach_reset ? backward_group<true>(cb, vb, gsb, gvb, te, th, kind, a, dcb, dvb, M)
                                     : backward_group<false>(cb, vb, gsb, gvb, te, th, kind, a, dcb, dvb, M);
      if (adaptive && pp && vp) {
        const float sig = 1.f / (1.f + std::exp(-b * cosv * k));
        const float dcos = dte * k * trange * b * sig * (1.f - sig) * k;
        const float prod = cc * ppn;
        const bool clamped = !(prod > kCosEps);
        const float ir = 1.f / std::sqrt(clamped ? kCosEps : prod);
        // d cos / d c = psi * ir - cos * c / |c|^2 (the second term vanishes where the norm is clamped)
        const float* __restrict pb = pp + off;
        const float a1 = dcos * ir, bc = clamped ? 0.f : dcos * cosv / cc, bp = clamped ? 0.f : dcos * cosv / ppn;
        for (int64_t i = 0; i < M; ++i) dcb[i] += a1 * pb[i] - bc * cb[i];
        if (dpp) {
          float* __restrict dpb = dpp + off;
          for (int64_t i = 0; i < M; ++i) dpb[i] = a1 * cb[i] - bp * pb[i];
        }
      }
    }
  }
  return {dc, dv, dpsi};
}


// Backward of stack_forward(..., keep = true). grad_v / grad_c: gradients of the v_next / c outputs (undefined
// where unused). Returns {dx, dW[L], db[L], dW_readout, db_readout, dv[L], dpsi[L]} (undefined
// where not needed).
std::vector<at::Tensor> stack_backward(const c10::optional<at::Tensor>& grad_out,
                                       const std::vector<c10::optional<at::Tensor>>& grad_v,
                                       const std::vector<c10::optional<at::Tensor>>& grad_c, const at::Tensor& x,
                                       const std::vector<at::Tensor>& weights, const c10::optional<at::Tensor>& readout_w,
                                       const std::vector<c10::optional<at::Tensor>>& v,
                                       const std::vector<c10::optional<at::Tensor>>& psi,
                                       const c10::optional<at::Tensor>& init, const std::vector<at::Tensor>& cs,
                                       const std::vector<at::Tensor>& ss, const std::vector<at::Tensor>& st,
                                       const std::vector<int64_t>& groups, bool adaptive, double tau_min,
                                       double tau_max, double beta, double threshold, int64_t kind, double alpha,
                                       bool detach_reset, bool need_dx, const std::vector<bool>& need_db,
                                       bool need_dbr, bool need_dv, bool need_dpsi) {
  const int64_t L = (int64_t)weights.size();
  const bool has_readout = readout_w.has_value() && readout_w->defined();
  std::vector<at::Tensor> dW(L), db(L), dv(L), dpsi(L);
  at::Tensor dWr, dbr, dx, g;  // g: gradient of the current layer's spikes
  const at::Tensor go = opt_contig(grad_out);
  if (go.defined()) {
    if (has_readout) {
      dWr = at::mm(go.t(), ss[L - 1]);
      if (need_dbr) dbr = go.sum(0);
      g = at::mm(go, *readout_w);
    } else {
      g = go;
    }
  }
  for (int64_t l = L - 1; l >= 0; --l) {
    auto grads = lif_backward(g.defined() ? c10::optional<at::Tensor>(g) : c10::nullopt, grad_v[l], cs[l], v[l],
                              adaptive ? psi[l] : c10::nullopt, init, st[l], groups[l], adaptive, tau_min, tau_max,
                              beta, threshold, kind, alpha, detach_reset, need_dv && v[l].has_value(),
                              need_dpsi && adaptive && psi[l].has_value());
    at::Tensor dc = grads[0];
    if (grad_c[l].has_value() && grad_c[l]->defined()) dc.add_(*grad_c[l]);
    dv[l] = grads[1];
    dpsi[l] = grads[2];
    const at::Tensor& input = l == 0 ? x : ss[l - 1];
    dW[l] = at::mm(dc.t(), input);
    if (need_db[l]) db[l] = dc.sum(0);
    if (l > 0) g = at::mm(dc, weights[l]);
    else if (need_dx) dx = at::mm(dc, weights[0]);
  }
  std::vector<at::Tensor> out;
  out.reserve(3 + 4 * L);
  out.push_back(dx);
  for (auto* group : {&dW, &db}) for (int64_t l = 0; l < L; ++l) out.push_back((*group)[l]);
  out.push_back(dWr);
  out.push_back(dbr);
  for (auto* group : {&dv, &dpsi}) for (int64_t l = 0; l < L; ++l) out.push_back((*group)[l]);
  return out;
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("lif_forward", &lif_forward, "fused OSFD layer step (forward)");
  m.def("stack_forward", &stack_forward, "a whole core's step (linear synapses): acting, or training with keep");
  m.def("lif_backward", &lif_backward, "fused OSFD layer step (backward)");
  m.def("stack_backward", &stack_backward, "backward of stack_forward(..., keep = true)");
  m.def("synapse_forward", &synapse_forward, "linear synapse, event-driven on sparse input (0 auto, 1 event, 2 dense)");
}
