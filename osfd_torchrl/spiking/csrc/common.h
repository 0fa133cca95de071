// Shared pieces of the fused OSFD kernel (one extension, four sources: layer_step.cpp, synapse.cpp,
// stack.cpp, bindings.cpp). The math is that of osfd_torchrl/spiking/lif.py, the reference.
//
// The neuron's constants reach every entry point as one argument list, in the order of
// LIFParameters.kernel_args: tau, adaptive, tau_min, tau_max, beta, threshold, detach_reset, cos_center,
// psi_kind (the index in PSI_READINGS: 0 the current itself, 1 the current without bias, 2 the layer's input).
#pragma once
#include <torch/extension.h>

#include <cmath>
#include <tuple>
#include <vector>

namespace osfd {

constexpr float kCosEps = 1e-12f;
constexpr float kPi = 3.14159265358979323846f;

// The forward loops are compiled for AVX-512, AVX2 and baseline x86-64 and picked at load time
// (GCC function multi-versioning), so one cached build stays valid on any x86-64 node.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define OSFD_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define OSFD_CLONES
#endif
typedef float v16f __attribute__((vector_size(64)));
typedef float v4f __attribute__((vector_size(16)));

using OptTensor = c10::optional<at::Tensor>;
using Tensors = std::vector<at::Tensor>;
using OptTensors = std::vector<OptTensor>;

inline at::Tensor opt_contig(const OptTensor& t) { return t.has_value() && t->defined() ? t->contiguous() : at::Tensor(); }
inline const float* fptr(const at::Tensor& t) { return t.defined() ? t.data_ptr<float>() : nullptr; }
inline const bool* bptr(const at::Tensor& t) { return t.defined() ? t.data_ptr<bool>() : nullptr; }
// Elements per leak group of an [N, G, M] buffer; 0 for an empty batch (no division by zero).
inline int64_t group_size(const at::Tensor& c, int64_t G) {
  const int64_t N = c.size(0);
  return N * G == 0 ? 0 : c.numel() / (N * G);
}

// The neuron's constants (LIFParameters), as the kernels use them.
struct Leak {
  float tau_fixed, tmin, trange, beta, th, c0;
  bool adaptive, detach_reset;
  int64_t psi_kind;
};
inline Leak make_leak(double tau, bool adaptive, double tau_min, double tau_max, double beta, double threshold,
                      bool detach_reset, double cos_center, int64_t psi_kind) {
  return Leak{(float)tau, (float)tau_min, (float)(tau_max - tau_min), (float)beta, (float)threshold,
              (float)cos_center, adaptive, detach_reset, psi_kind};
}

// layer_step.cpp: one layer step on raw [N, G, M] buffers; the cosine compares the feature fp ([N, G, Mf];
// null: the current itself) with the previous one pp; stats (tau, cos, |feature|^2, |psi|^2 per group)
// only where the backward needs them (st may be null).
void layer_forward(const float* cp, const float* vp, const float* pp, const float* fp, int64_t Mf, const bool* ip,
                   int64_t N, int64_t G, int64_t M, const Leak& L, float* sp, float* vnp, float* st);

// layer_step.cpp: {spikes, v_next, stats[N, G, 4]} (stats undefined unless need_stats); feature undefined:
// the current is the feature.
std::tuple<at::Tensor, at::Tensor, at::Tensor> lif_forward(const at::Tensor& c, const OptTensor& v,
                                                           const OptTensor& psi, const OptTensor& feature,
                                                           const OptTensor& init, int64_t groups, double tau,
                                                           bool adaptive, double tau_min, double tau_max, double beta,
                                                           double threshold, bool detach_reset, double cos_center,
                                                           int64_t psi_kind, bool need_stats);

// layer_step.cpp: {d_current, d_v, d_psi} (undefined where not needed; tau passes a gradient to the
// feature for psi_kind 0 only).
std::tuple<at::Tensor, at::Tensor, at::Tensor> lif_backward(
    const OptTensor& grad_s, const OptTensor& grad_v, const at::Tensor& c, const OptTensor& v, const OptTensor& psi,
    const OptTensor& init, const at::Tensor& stats, int64_t groups, double tau, bool adaptive, double tau_min,
    double tau_max, double beta, double threshold, bool detach_reset, double cos_center, int64_t psi_kind,
    int64_t surrogate, double alpha, bool need_dv, bool need_dpsi);

// synapse.cpp: y = linear(x, w, b) for x [N, K]; mode 0 auto (cost model), 1 event-driven, 2 at::linear.
// binary: 1 where every nonzero of x is known to be 1 (spikes), 0 where not, -1: look.
at::Tensor synapse_forward(const at::Tensor& x, const at::Tensor& w, const OptTensor& b, int64_t mode,
                           int64_t binary);

}  // namespace osfd
