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

// dot(a, b), |a|^2, |b|^2 with vector accumulators (GCC/Clang vector extension, plain SSE2).
typedef float v4f __attribute__((vector_size(16)));
inline void sums3(const float* __restrict a, const float* __restrict b, int64_t M, float& dot, float& aa,
                  float& bb) {
  v4f d0 = {0, 0, 0, 0}, d1 = d0, x0 = d0, x1 = d0, y0 = d0, y1 = d0;
  int64_t i = 0;
  for (; i + 8 <= M; i += 8) {
    v4f a0, a1, b0, b1;
    __builtin_memcpy(&a0, a + i, 16); __builtin_memcpy(&a1, a + i + 4, 16);
    __builtin_memcpy(&b0, b + i, 16); __builtin_memcpy(&b1, b + i + 4, 16);
    d0 += a0 * b0; d1 += a1 * b1; x0 += a0 * a0; x1 += a1 * a1; y0 += b0 * b0; y1 += b1 * b1;
  }
  const v4f d = d0 + d1, x = x0 + x1, y = y0 + y1;
  dot += d[0] + d[1] + d[2] + d[3]; aa += x[0] + x[1] + x[2] + x[3]; bb += y[0] + y[1] + y[2] + y[3];
  for (; i < M; ++i) { dot += a[i] * b[i]; aa += a[i] * a[i]; bb += b[i] * b[i]; }
}

// u = te * v + c (v may be null: u = c); s = u > th; v_next = u - th * s. Branch-free.
inline void charge_fire(const float* __restrict c, const float* __restrict v, float te, float th,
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
}  // namespace

// Returns {spikes, v_next, stats[N, G, 4] = (tau, cos, |c|^2, |psi|^2)}.
std::vector<at::Tensor> lif_forward(const at::Tensor& c_in, const c10::optional<at::Tensor>& v_in,
                                    const c10::optional<at::Tensor>& psi_in, const c10::optional<at::Tensor>& init_in,
                                    int64_t groups, double tau_fixed, bool adaptive, double tau_min,
                                    double tau_max, double beta, double threshold) {
  const at::Tensor c = c_in.contiguous(), v = opt_contig(v_in), psi = opt_contig(psi_in), init = opt_contig(init_in);
  const int64_t N = c.size(0), G = groups, M = c.numel() / (N * G);
  auto s = at::empty_like(c), vn = at::empty_like(c);
  auto stats = at::empty({N, G, 4}, c.options());
  const float *cp = c.data_ptr<float>(), *vp = fptr(v), *pp = fptr(psi);
  const bool* ip = bptr(init);
  float *sp = s.data_ptr<float>(), *vnp = vn.data_ptr<float>(), *st = stats.data_ptr<float>();
  const float th = (float)threshold, tmin = (float)tau_min, trange = (float)(tau_max - tau_min), b = (float)beta;
  for (int64_t n = 0; n < N; ++n) {
    const float k = (ip && ip[n]) ? 0.f : 1.f;
    for (int64_t g = 0; g < G; ++g) {
      const int64_t off = (n * G + g) * M;
      const float* cb = cp + off;
      float tau = (float)tau_fixed, cosv = 0.f, cc = 0.f, ppn = 0.f;
      if (adaptive) {
        if (pp) {
          float dot = 0.f;
          sums3(cb, pp + off, M, dot, cc, ppn);
          cosv = dot / std::sqrt(std::max(cc * ppn, kCosEps));
        }
        tau = tmin + trange / (1.f + std::exp(-b * cosv * k));
      }
      float* stg = st + (n * G + g) * 4;
      stg[0] = tau; stg[1] = cosv; stg[2] = cc; stg[3] = ppn;
      charge_fire(cb, vp ? vp + off : nullptr, tau * k, th, sp + off, vnp + off, M);
    }
  }
  return {s, vn, stats};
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

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("lif_forward", &lif_forward, "fused OSFD layer step (forward)");
  m.def("lif_backward", &lif_backward, "fused OSFD layer step (backward)");
}
