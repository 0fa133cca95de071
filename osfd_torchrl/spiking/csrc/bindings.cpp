// The extension's Python entry points (osfd_torchrl/spiking/backend.py loads it; layer.py and stack.py call it).
#include "common.h"

#include <map>
#include <string>

namespace osfd {
std::tuple<at::Tensor, Tensors, Tensors, Tensors, Tensors, Tensors> stack_forward(
    const at::Tensor&, const Tensors&, const OptTensors&, const OptTensor&, const OptTensor&, OptTensors, OptTensors,
    const OptTensor&, const std::vector<int64_t>&, const std::vector<int64_t>&, int64_t, double, bool, double, double,
    double, double, bool, double, int64_t, int64_t, bool);
std::tuple<at::Tensor, Tensors, Tensors, at::Tensor, at::Tensor, Tensors, Tensors> stack_backward(
    const OptTensor&, const OptTensors&, const OptTensors&, const at::Tensor&, const Tensors&, const OptTensor&,
    const OptTensors&, const OptTensors&, const OptTensor&, const Tensors&, const Tensors&, const Tensors&,
    const std::vector<int64_t>&, const std::vector<int64_t>&, double, bool, double, double, double, double, bool,
    double, int64_t, int64_t, double, bool, const std::vector<bool>&, bool, bool, bool);
std::map<std::string, double> synapse_costs();
void set_synapse_costs(const std::map<std::string, double>&);
std::tuple<double, double, bool> synapse_plan(int64_t, int64_t, int64_t, int64_t, bool, int64_t);
}  // namespace osfd

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("lif_forward", &osfd::lif_forward, "one layer step: (spikes, v_next, stats)");
  m.def("lif_backward", &osfd::lif_backward, "backward of lif_forward: (d_current, d_v, d_psi)");
  m.def("synapse_forward", &osfd::synapse_forward, "linear synapse (mode 0 auto, 1 event-driven, 2 dense)");
  m.def("stack_forward", &osfd::stack_forward, "a core's step (linear/conv synapses): (out, v_next, current, feature, spikes, stats)");
  m.def("stack_backward", &osfd::stack_backward, "backward of stack_forward(keep): (dx, dW, db, dWr, dbr, dv, dpsi)");
  m.def("synapse_costs", &osfd::synapse_costs, "the event-driven synapse's cost model (ns)");
  m.def("set_synapse_costs", &osfd::set_synapse_costs, "replace cost-model constants by name");
  m.def("synapse_plan", &osfd::synapse_plan, "(dense ns, event ns, auto runs event-driven) for one call");
}
