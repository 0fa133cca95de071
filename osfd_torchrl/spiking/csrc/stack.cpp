// A whole core's step for linear synapses: per time step and layer, c = linear(h, W_l, b_l), then the
// layer step; the read-out sees the spike average. Acting (no autograd) and training (one autograd
// node, time_steps = 1, with stack_backward) share this forward.
#include "common.h"

namespace osfd {

// The first synapse (dense input) runs at::linear, as nn.Linear does; the others see spikes and run
// synapse_forward with `synapse_mode` (0 auto, 1 event-driven, 2 dense). v and psi hold one entry per
// layer (undefined = fresh). keep (time_steps = 1 only): also return each layer's spikes and backward
// statistics. Returns {out, v_next[L], current[L] (the next psi), spikes[L], stats[L]} (the last two
// empty unless keep).
std::tuple<at::Tensor, Tensors, Tensors, Tensors, Tensors> stack_forward(
    const at::Tensor& x, const Tensors& weights, const OptTensors& biases, const OptTensor& readout_w,
    const OptTensor& readout_b, OptTensors v, OptTensors psi, const OptTensor& init_in,
    const std::vector<int64_t>& groups, int64_t time_steps, double tau, bool adaptive, double tau_min,
    double tau_max, double beta, double threshold, bool detach_reset, int64_t synapse_mode, bool keep) {
  const int64_t L = (int64_t)weights.size();
  const Leak leak = make_leak(tau, adaptive, tau_min, tau_max, beta, threshold, detach_reset);
  TORCH_CHECK(!keep || time_steps == 1, "stack_forward: keep needs time_steps == 1");
  at::Tensor init = opt_contig(init_in);
  const at::Tensor c_in = at::linear(x, weights[0], biases[0]).contiguous();
  at::Tensor acc;
  Tensors vn(L), cs(L), ss(L), st(L);
  for (int64_t t = 0; t < time_steps; ++t) {
    at::Tensor h;
    for (int64_t l = 0; l < L; ++l) {
      const at::Tensor c = l == 0 ? c_in : synapse_forward(h, weights[l], biases[l], synapse_mode, 1).contiguous();
      const at::Tensor vl = opt_contig(v[l]), pl = leak.adaptive ? opt_contig(psi[l]) : at::Tensor();
      const int64_t N = c.size(0), G = groups[l], M = group_size(c, G);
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
  const bool has_readout = readout_w.has_value() && readout_w->defined();
  at::Tensor out = has_readout ? synapse_forward(acc, *readout_w, readout_b, synapse_mode, time_steps == 1) : acc;
  if (!keep) return {out, vn, cs, {}, {}};
  return {out, vn, cs, ss, st};
}

// Backward of stack_forward(..., keep = true). grad_v / grad_c: gradients of the v_next / current outputs
// (undefined where unused). Returns {dx, dW[L], db[L], dW_readout, db_readout, dv[L], dpsi[L]}
// (undefined where not needed).
std::tuple<at::Tensor, Tensors, Tensors, at::Tensor, at::Tensor, Tensors, Tensors> stack_backward(
    const OptTensor& grad_out, const OptTensors& grad_v, const OptTensors& grad_c, const at::Tensor& x,
    const Tensors& weights, const OptTensor& readout_w, const OptTensors& v, const OptTensors& psi,
    const OptTensor& init, const Tensors& cs, const Tensors& ss, const Tensors& st, const std::vector<int64_t>& groups,
    double tau, bool adaptive, double tau_min, double tau_max, double beta, double threshold, bool detach_reset,
    int64_t surrogate, double alpha, bool need_dx, const std::vector<bool>& need_db, bool need_dbr, bool need_dv,
    bool need_dpsi) {
  const int64_t L = (int64_t)weights.size();
  const bool has_readout = readout_w.has_value() && readout_w->defined();
  Tensors dW(L), db(L), dv(L), dpsi(L);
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
    auto [dc, dv_l, dpsi_l] = lif_backward(
        g.defined() ? OptTensor(g) : c10::nullopt, grad_v[l], cs[l], v[l], adaptive ? psi[l] : c10::nullopt, init,
        st[l], groups[l], tau, adaptive, tau_min, tau_max, beta, threshold, detach_reset, surrogate, alpha,
        need_dv && v[l].has_value(), need_dpsi && adaptive && psi[l].has_value());
    if (grad_c[l].has_value() && grad_c[l]->defined()) dc.add_(*grad_c[l]);
    dv[l] = dv_l;
    dpsi[l] = dpsi_l;
    const at::Tensor& input = l == 0 ? x : ss[l - 1];
    dW[l] = at::mm(dc.t(), input);
    if (need_db[l]) db[l] = dc.sum(0);
    if (l > 0) g = at::mm(dc, weights[l]);
    else if (need_dx) dx = at::mm(dc, weights[0]);
  }
  return {dx, dW, db, dWr, dbr, dv, dpsi};
}

}  // namespace osfd
