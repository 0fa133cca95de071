// A whole core's step: per time step and layer, c = synapse_l(h) (Linear or Conv2d), then the layer
// step; the read-out (Linear) sees the spike average. Acting (no autograd) and training (one autograd
// node, time_steps = 1, with stack_backward) share this forward.
#include "common.h"

namespace osfd {

// Layer l's synapse geometry in geom[4l .. 4l+3]: (stride h, stride w, padding h, padding w) of a
// Conv2d (dilation 1, one group, zero padding), or stride h = 0 for a Linear, whose input is
// flattened to [N, K] first (the Flatten(1) of a grid backbone's FC layer).
struct Geometry {
  const std::vector<int64_t>& g;
  bool conv(int64_t l) const { return g[4 * l] > 0; }
  std::vector<int64_t> stride(int64_t l) const { return {g[4 * l], g[4 * l + 1]}; }
  std::vector<int64_t> padding(int64_t l) const { return {g[4 * l + 2], g[4 * l + 3]}; }
};

inline at::Tensor flat2(const at::Tensor& t) { return t.dim() == 2 ? t : t.reshape({t.size(0), -1}); }

// c = synapse_l(input): at::conv2d / at::linear as nn.Conv2d / nn.Linear run them; a linear synapse
// that sees spikes runs synapse_forward with `mode`.
static at::Tensor synapse(const Geometry& geom, int64_t l, const at::Tensor& input, const at::Tensor& w,
                          const OptTensor& b, bool spikes, int64_t mode) {
  if (geom.conv(l)) return at::conv2d(input, w, b, geom.stride(l), geom.padding(l));
  return spikes ? synapse_forward(flat2(input), w, b, mode, 1) : at::linear(flat2(input), w, b);
}

// Layer l's feature psi for the adaptive leak (LIFParameters.psi): the current (kind 0), the current less
// its bias (1; as c - b, what the reference computes), the layer's input (2: x for layer 0, else spikes).
static at::Tensor leak_feature(int64_t kind, const at::Tensor& c, const OptTensor& b, const at::Tensor& input) {
  if (kind == 2) return input.contiguous();
  if (kind == 1 && b.has_value() && b->defined()) {
    return c.dim() == 4 ? (c - b->view({1, -1, 1, 1})).contiguous() : (c - *b).contiguous();
  }
  return c;
}

// The first synapse sees the (dense) observation; the others see spikes, and the linear ones run
// synapse_forward with `synapse_mode` (0 auto, 1 event-driven, 2 dense). v and psi hold one entry per
// layer (undefined = fresh). keep (time_steps = 1 only): also return each layer's spikes and backward
// statistics. Returns {out, v_next[L], current[L], feature[L] (the next psi; the current itself for the
// legacy reading), spikes[L], stats[L]} (the last two empty unless keep).
std::tuple<at::Tensor, Tensors, Tensors, Tensors, Tensors, Tensors> stack_forward(
    const at::Tensor& x, const Tensors& weights, const OptTensors& biases, const OptTensor& readout_w,
    const OptTensor& readout_b, OptTensors v, OptTensors psi, const OptTensor& init_in,
    const std::vector<int64_t>& groups, const std::vector<int64_t>& geometry, int64_t time_steps, double tau,
    bool adaptive, double tau_min, double tau_max, double beta, double threshold, bool detach_reset,
    double cos_center, int64_t psi_kind, int64_t synapse_mode, bool keep) {
  const int64_t L = (int64_t)weights.size();
  TORCH_CHECK((int64_t)geometry.size() == 4 * L, "stack_forward: geometry needs 4 entries per layer");
  const Geometry geom{geometry};
  const Leak leak = make_leak(tau, adaptive, tau_min, tau_max, beta, threshold, detach_reset, cos_center, psi_kind);
  TORCH_CHECK(!keep || time_steps == 1, "stack_forward: keep needs time_steps == 1");
  at::Tensor init = opt_contig(init_in);
  const at::Tensor c_in = synapse(geom, 0, x, weights[0], biases[0], false, synapse_mode).contiguous();
  at::Tensor acc;
  Tensors vn(L), cs(L), fs(L), ss(L), st(L);
  for (int64_t t = 0; t < time_steps; ++t) {
    at::Tensor h;
    for (int64_t l = 0; l < L; ++l) {
      const at::Tensor c = l == 0 ? c_in : synapse(geom, l, h, weights[l], biases[l], true, synapse_mode).contiguous();
      const at::Tensor vl = opt_contig(v[l]), pl = leak.adaptive ? opt_contig(psi[l]) : at::Tensor();
      const int64_t N = c.size(0), G = groups[l], M = group_size(c, G);
      const at::Tensor f = leak.adaptive ? leak_feature(leak.psi_kind, c, biases[l], l == 0 ? x : h) : c;
      const bool own = f.data_ptr() != c.data_ptr();
      ss[l] = at::empty_like(c);
      vn[l] = at::empty_like(c);
      if (keep) st[l] = at::empty({N, G, 4}, c.options());
      layer_forward(c.data_ptr<float>(), fptr(vl), fptr(pl), own ? f.data_ptr<float>() : nullptr,
                    own ? group_size(f, G) : M, bptr(init), N, G, M, leak, ss[l].data_ptr<float>(),
                    vn[l].data_ptr<float>(), keep ? st[l].data_ptr<float>() : nullptr);
      cs[l] = c;
      fs[l] = f;
      h = ss[l];
    }
    for (int64_t l = 0; l < L; ++l) { v[l] = vn[l]; psi[l] = fs[l]; }
    init = at::Tensor();
    acc = t == 0 ? h : acc.add_(h);
  }
  if (time_steps > 1) acc.div_((double)time_steps);
  const bool has_readout = readout_w.has_value() && readout_w->defined();
  at::Tensor out =
      has_readout ? synapse_forward(flat2(acc), *readout_w, readout_b, synapse_mode, time_steps == 1) : acc;
  if (!keep) return {out, vn, cs, fs, {}, {}};
  return {out, vn, cs, fs, ss, st};
}

// Backward of stack_forward(..., keep = true). grad_v / grad_c: gradients of the v_next / current outputs
// (undefined where unused). Returns {dx, dW[L], db[L], dW_readout, db_readout, dv[L], dpsi[L]}
// (undefined where not needed).
std::tuple<at::Tensor, Tensors, Tensors, at::Tensor, at::Tensor, Tensors, Tensors> stack_backward(
    const OptTensor& grad_out, const OptTensors& grad_v, const OptTensors& grad_c, const at::Tensor& x,
    const Tensors& weights, const OptTensor& readout_w, const OptTensors& v, const OptTensors& psi,
    const OptTensor& init, const Tensors& cs, const Tensors& ss, const Tensors& st, const std::vector<int64_t>& groups,
    const std::vector<int64_t>& geometry, double tau, bool adaptive, double tau_min, double tau_max, double beta,
    double threshold, bool detach_reset, double cos_center, int64_t psi_kind,
    int64_t surrogate, double alpha, bool need_dx, const std::vector<bool>& need_db, bool need_dbr, bool need_dv,
    bool need_dpsi) {
  const int64_t L = (int64_t)weights.size();
  const Geometry geom{geometry};
  const bool has_readout = readout_w.has_value() && readout_w->defined();
  Tensors dW(L), db(L), dv(L), dpsi(L);
  at::Tensor dWr, dbr, dx, g;  // g: gradient of the current layer's spikes
  const at::Tensor go = opt_contig(grad_out);
  if (go.defined()) {
    if (has_readout) {
      dWr = at::mm(go.t(), flat2(ss[L - 1]));
      if (need_dbr) dbr = go.sum(0);
      g = at::mm(go, *readout_w).view(ss[L - 1].sizes());
    } else {
      g = go;
    }
  }
  for (int64_t l = L - 1; l >= 0; --l) {
    auto [dc, dv_l, dpsi_l] = lif_backward(
        g.defined() ? OptTensor(g) : c10::nullopt, grad_v[l], cs[l], v[l], adaptive ? psi[l] : c10::nullopt, init,
        st[l], groups[l], tau, adaptive, tau_min, tau_max, beta, threshold, detach_reset, cos_center, psi_kind,
        surrogate, alpha, need_dv && v[l].has_value(), need_dpsi && adaptive && psi[l].has_value());
    if (grad_c[l].has_value() && grad_c[l]->defined()) dc.add_(*grad_c[l]);
    dv[l] = dv_l;
    dpsi[l] = dpsi_l;
    const at::Tensor& input = l == 0 ? x : ss[l - 1];
    const bool need_in = l > 0 || need_dx;
    at::Tensor d_in;
    if (geom.conv(l)) {
      auto [gi, gw, gb] = at::convolution_backward(
          dc, input, weights[l], need_db[l] ? c10::OptionalIntArrayRef(weights[l].sizes().slice(0, 1)) : c10::nullopt,
          geom.stride(l), geom.padding(l), {1, 1}, false, {0, 0}, 1, {need_in, true, (bool)need_db[l]});
      d_in = gi;
      dW[l] = gw;
      if (need_db[l]) db[l] = gb;
    } else {
      dW[l] = at::mm(dc.t(), flat2(input));
      if (need_db[l]) db[l] = dc.sum(0);
      if (need_in) d_in = at::mm(dc, weights[l]).view(input.sizes());
    }
    if (l > 0) g = d_in;
    else if (need_dx) dx = d_in;
  }
  return {dx, dW, db, dWr, dbr, dv, dpsi};
}

}  // namespace osfd
