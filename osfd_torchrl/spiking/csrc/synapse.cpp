// Event-driven linear synapse. A spiking layer's input is mostly zeros (and its nonzeros mostly ones),
// so y = b + x W^T sums the weight columns of the active inputs instead of multiplying all of them.
// nn.Linear keeps W as [O, K]; per call, 16 rows at a time are transposed into an L1-sized [K, 16]
// tile so that one active input's contribution to 16 outputs is one contiguous vector. Nothing is
// cached: the weights are read as they are now (optimizers and collectors update them in place,
// without a version bump). A cost model picks the dense product or the event sum per call.
#include "common.h"

#include <algorithm>
#include <map>
#include <string>

namespace osfd {
namespace {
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

// The cost model, in ns. Defaults fitted on the development machine (AVX-512, one thread, K = 512,
// O = 4..512, batch 8-64); benchmarks/bench_synapse.py measures both paths on the machine at hand,
// refits these and prints the crossover (apply with osfd_torchrl.spiking.backend.set_synapse_costs).
// Dense (at::linear): call + input * N K + mac * N K O + weight * K O, divided by the intra-op thread
// gain 1 + thread_gain (T - 1) min(1, N / thread_batch). Event-driven (one thread): transpose * K O'
// + compact * N K + sample_tile * N tiles + add * active * tiles (O' = 16 tiles, add_l2 once the active
// lists outgrow l1_bytes, times graded for non-binary input). Dense always below min_batch samples.
struct Costs {
  double dense_call = 5000, dense_input = 0.4, dense_mac = 0.014, dense_weight = 0.08;
  double transpose = 0.1, compact = 0.17, sample_tile = 3.6, add = 0.34, add_l2 = 0.42, graded = 1.3;
  double thread_gain = 0.7, thread_batch = 64, l1_bytes = 65536, min_batch = 8;
};
// The shipped constants, fitted by benchmarks/bench_synapse.py: the defaults above on the AVX-512 Intel
// Xeon the kernel was developed on; these on an AVX2-only AMD EPYC, where one 16-wide add of an active
// input costs ~15x as much and the dense product ~4x (event-driven then pays only below ~5% firing).
// Picked at load time by the vector width the kernel's clones run with.
Costs default_costs() {
  Costs c;
#if defined(__x86_64__) && defined(__GNUC__)
  if (!__builtin_cpu_supports("avx512f")) {
    c.dense_call = 10820; c.dense_input = 0; c.dense_mac = 0.05484; c.dense_weight = 0.2722;
    c.transpose = 0.9019; c.compact = 2.641; c.sample_tile = 0; c.add = 5.163; c.add_l2 = 5.163;
  }
#endif
  return c;
}
Costs g_costs = default_costs();

double* cost_field(Costs& c, const std::string& name) {
  static const std::map<std::string, double Costs::*> fields = {
      {"dense_call", &Costs::dense_call}, {"dense_input", &Costs::dense_input}, {"dense_mac", &Costs::dense_mac},
      {"dense_weight", &Costs::dense_weight}, {"transpose", &Costs::transpose}, {"compact", &Costs::compact},
      {"sample_tile", &Costs::sample_tile}, {"add", &Costs::add}, {"add_l2", &Costs::add_l2},
      {"graded", &Costs::graded}, {"thread_gain", &Costs::thread_gain}, {"thread_batch", &Costs::thread_batch},
      {"l1_bytes", &Costs::l1_bytes}, {"min_batch", &Costs::min_batch}};
  auto it = fields.find(name);
  TORCH_CHECK(it != fields.end(), "unknown synapse cost '", name, "'");
  return &(c.*(it->second));
}

double dense_ns(const Costs& c, int64_t N, int64_t K, int64_t O, int64_t threads) {
  const double gain = 1 + c.thread_gain * (threads - 1) * std::min(1.0, N / c.thread_batch);
  return c.dense_call + (c.dense_input * N * K + c.dense_mac * N * K * O + c.dense_weight * K * O) / gain;
}
double event_fixed_ns(const Costs& c, int64_t N, int64_t K, int64_t O) {  // the cost with no active input
  const int64_t tiles = (O + 15) / 16;
  return c.transpose * K * tiles * 16 + c.compact * N * K + c.sample_tile * N * tiles;
}
double event_add_ns(const Costs& c, int64_t O, int64_t active, bool binary) {
  const double add = active * (int64_t)sizeof(int32_t) > c.l1_bytes ? c.add_l2 : c.add;
  return add * (binary ? 1.0 : c.graded) * active * ((O + 15) / 16);
}
}  // namespace

std::map<std::string, double> synapse_costs() {
  std::map<std::string, double> out;
  for (const char* k : {"dense_call", "dense_input", "dense_mac", "dense_weight", "transpose", "compact",
                        "sample_tile", "add", "add_l2", "graded", "thread_gain", "thread_batch", "l1_bytes",
                        "min_batch"})
    out[k] = *cost_field(g_costs, k);
  return out;
}

void set_synapse_costs(const std::map<std::string, double>& values) {
  Costs next = g_costs;  // all or nothing: an unknown name changes none
  for (const auto& kv : values) *cost_field(next, kv.first) = kv.second;
  g_costs = next;
}

// The model's verdict for one call: {dense ns, event-driven ns, whether auto mode runs event-driven}.
std::tuple<double, double, bool> synapse_plan(int64_t N, int64_t K, int64_t O, int64_t active, bool binary,
                                              int64_t threads) {
  const double d = dense_ns(g_costs, N, K, O, threads);
  const double e = event_fixed_ns(g_costs, N, K, O) + event_add_ns(g_costs, O, active, binary);
  return {d, e, N >= (int64_t)g_costs.min_batch && e < d};
}

at::Tensor synapse_forward(const at::Tensor& x_in, const at::Tensor& w_in, const OptTensor& b_in, int64_t mode,
                           int64_t binary_in) {
  const int64_t N = x_in.size(0), K = x_in.size(1), O = w_in.size(0);
  if (mode == 2 || N == 0 || (mode == 0 && N < (int64_t)g_costs.min_batch)) return at::linear(x_in, w_in, b_in);
  const int64_t threads = at::get_num_threads();
  const double dense = mode == 0 ? dense_ns(g_costs, N, K, O, threads) : 0;
  if (mode == 0 && event_fixed_ns(g_costs, N, K, O) >= dense) return at::linear(x_in, w_in, b_in);
  const at::Tensor x = x_in.contiguous();
  const float* xp = x.data_ptr<float>();
  thread_local std::vector<int32_t> idx;  // scratch kept per thread: no allocation, no zeroing per call
  thread_local std::vector<int64_t> start;
  if ((int64_t)idx.size() < N * K + 8) idx.resize(N * K + 8);
  if ((int64_t)start.size() < N + 1) start.resize(N + 1);
  compact_rows(xp, N, K, idx.data(), start.data());
  const bool binary = binary_in < 0 ? all_binary(xp, N * K) : binary_in == 1;
  if (mode == 0 && event_fixed_ns(g_costs, N, K, O) + event_add_ns(g_costs, O, start[N], binary) >= dense)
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

}  // namespace osfd
