// One OSFD layer step, forward and backward: adaptive (or fixed) leak, LIF charge, spike, soft reset.
// One pass over the data instead of ~15 element-wise kernels, and an analytic backward instead of
// ~25 autograd nodes.
//
// Layout: c, v, psi are float32 [N, G, M] (made contiguous here): N samples, G leak groups (1 per sample,
// C per channel, H per neuron), M elements per group. init is bool [N]: a step-mode episode starts there,
// so the carried membrane and the cosine count as zero.
#include "common.h"

namespace osfd {
namespace {

inline float surrogate_grad(float x, int64_t kind, float alpha) {
  if (kind == 0) {  // ATan: (alpha/2) / (1 + (pi/2 * alpha * x)^2)
    float z = 0.5f * kPi * alpha * x;
    return 0.5f * alpha / (1.f + z * z);
  }
  float sg = 1.f / (1.f + std::exp(-alpha * x));  // sigmoid: alpha * sig * (1 - sig)
  return alpha * sg * (1.f - sg);
}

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

void layer_forward(const float* cp, const float* vp, const float* pp, const float* fp, int64_t Mf, const bool* ip,
                   int64_t N, int64_t G, int64_t M, const Leak& L, float* sp, float* vnp, float* st) {
  if (!fp) { fp = cp; Mf = M; }  // the legacy reading: the feature is the current itself
  for (int64_t n = 0; n < N; ++n) {
    const float k = (ip && ip[n]) ? 0.f : 1.f;
    for (int64_t g = 0; g < G; ++g) {
      const int64_t off = (n * G + g) * M, foff = (n * G + g) * Mf;
      const float* cb = cp + off;
      float tau = L.tau_fixed, cosv = 0.f, cc = 0.f, ppn = 0.f;
      if (L.adaptive) {
        if (pp) {
          float dot = 0.f;
          sums3(fp + foff, pp + foff, Mf, dot, cc, ppn);
          cosv = dot / std::sqrt(std::max(cc * ppn, kCosEps));
        }
        tau = L.tmin + L.trange / (1.f + std::exp(-L.beta * (cosv * k - L.c0)));
      }
      if (st) {
        float* stg = st + (n * G + g) * 4;
        stg[0] = tau; stg[1] = cosv; stg[2] = cc; stg[3] = ppn;
      }
      charge_fire(cb, vp ? vp + off : nullptr, tau * k, L.th, sp + off, vnp + off, M);
    }
  }
}

std::tuple<at::Tensor, at::Tensor, at::Tensor> lif_forward(const at::Tensor& c_in, const OptTensor& v_in,
                                                           const OptTensor& psi_in, const OptTensor& feature_in,
                                                           const OptTensor& init_in, int64_t groups, double tau,
                                                           bool adaptive, double tau_min, double tau_max, double beta,
                                                           double threshold, bool detach_reset, double cos_center,
                                                           int64_t psi_kind, bool need_stats) {
  const at::Tensor c = c_in.contiguous(), v = opt_contig(v_in), psi = opt_contig(psi_in), init = opt_contig(init_in);
  const at::Tensor f = opt_contig(feature_in);
  const int64_t N = c.size(0), G = groups, M = group_size(c, G), Mf = f.defined() ? group_size(f, G) : M;
  auto s = at::empty_like(c), vn = at::empty_like(c);
  auto stats = need_stats ? at::empty({N, G, 4}, c.options()) : at::Tensor();
  layer_forward(c.data_ptr<float>(), fptr(v), fptr(psi), fptr(f), Mf, bptr(init), N, G, M,
                make_leak(tau, adaptive, tau_min, tau_max, beta, threshold, detach_reset, cos_center, psi_kind),
                s.data_ptr<float>(), vn.data_ptr<float>(), need_stats ? stats.data_ptr<float>() : nullptr);
  return {s, vn, stats};
}

std::tuple<at::Tensor, at::Tensor, at::Tensor> lif_backward(
    const OptTensor& grad_s, const OptTensor& grad_v, const at::Tensor& c_in, const OptTensor& v_in,
    const OptTensor& psi_in, const OptTensor& init_in, const at::Tensor& stats, int64_t groups, double /*tau*/,
    bool adaptive, double tau_min, double tau_max, double beta, double threshold, bool detach_reset,
    double cos_center, int64_t psi_kind, int64_t surrogate, double alpha, bool need_dv, bool need_dpsi) {
  // tau is part of the one leak-argument list; the backward reads the per-group tau from stats
  const at::Tensor c = c_in.contiguous(), v = opt_contig(v_in), psi = opt_contig(psi_in), init = opt_contig(init_in);
  const at::Tensor gs_t = opt_contig(grad_s), gv_t = opt_contig(grad_v);
  const int64_t N = c.size(0), G = groups, M = group_size(c, G);
  auto dc = at::empty_like(c);
  at::Tensor dv = need_dv ? at::empty_like(c) : at::Tensor();
  need_dpsi = need_dpsi && psi_kind == 0;  // the other readings' features reach tau detached
  at::Tensor dpsi = need_dpsi ? at::zeros_like(c) : at::Tensor();
  const float *gsp = fptr(gs_t), *gvp = fptr(gv_t), *cp = c.data_ptr<float>(), *vp = fptr(v), *pp = fptr(psi),
              *st = stats.data_ptr<float>();
  const bool* ip = bptr(init);
  float *dcp = dc.data_ptr<float>(), *dvp = need_dv ? dv.data_ptr<float>() : nullptr,
        *dpp = need_dpsi ? dpsi.data_ptr<float>() : nullptr;
  const std::vector<float> zeros((vp && gsp && gvp) ? 0 : M, 0.f);  // stands in for an absent v or grad
  const float th = (float)threshold, trange = (float)(tau_max - tau_min), b = (float)beta, a = (float)alpha;
  const float c0 = (float)cos_center;
  // only the legacy reading (psi = the current, kind 0) passes a gradient through tau
  const bool cos_grad = adaptive && psi_kind == 0;
  for (int64_t n = 0; n < N; ++n) {
    const float k = (ip && ip[n]) ? 0.f : 1.f;
    for (int64_t g = 0; g < G; ++g) {
      const int64_t off = (n * G + g) * M;
      const float* stg = st + (n * G + g) * 4;
      const float tau_g = stg[0], cosv = stg[1], cc = stg[2], ppn = stg[3], te = tau_g * k;
      const float* cb = cp + off;
      float* dcb = dcp + off;
      const float* vb = vp ? vp + off : zeros.data();
      const float* gsb = gsp ? gsp + off : zeros.data();
      const float* gvb = gvp ? gvp + off : zeros.data();
      float* dvb = dvp ? dvp + off : nullptr;
      const float dte = detach_reset ? backward_group<true>(cb, vb, gsb, gvb, te, th, surrogate, a, dcb, dvb, M)
                                     : backward_group<false>(cb, vb, gsb, gvb, te, th, surrogate, a, dcb, dvb, M);
      if (cos_grad && pp && vp) {
        const float sig = 1.f / (1.f + std::exp(-b * (cosv * k - c0)));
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

}  // namespace osfd
