// The fused sampling path: the denoiser's weights regrouped for fused_denoiser.h, the per-call
// constants (context features once per cloud and per text, time tables once per call), and the
// chunks of rows spread over the LibTorch threads.
#include <ATen/Parallel.h>

#include <atomic>
#include <cmath>
#include <new>
#include <thread>

#include "affordbench/core/error.h"
#include "fused_denoiser.h"
#include "fused_from_torch.h"
#include "fused_threads.h"
#include "network.h"

namespace affordbench::engine {
namespace {

const net::Mlp2& InfluenceNet(const net::DenoiserImpl& d, int j) {
  return j % 2 == 0 ? d.cloud_influence[j / 2] : d.text_influence[j / 2];
}

fused::DenoiserWeights ExtractWeights(const net::DenoiserImpl& d) {
  fused::DenoiserWeights w;
  w.d = d.context_dims;
  for (int k = 0; k < 3; ++k) {
    w.down1[k] = FromTorch(d.down[k]->l1->weight, d.down[k]->l1->bias);
    w.down2[k] = FromTorch(d.down[k]->l2->weight, d.down[k]->l2->bias);
    const torch::Tensor up1 = d.up[k]->l1->weight;  // [hidden, d_k + skip width]
    const int64_t dk = w.d[k];
    w.up_x[k] = FromTorch(up1.slice(1, 0, dk), torch::Tensor());
    w.up_skip[k] = FromTorch(up1.slice(1, dk, up1.size(1)), d.up[k]->l1->bias);
    w.up2[k] = FromTorch(d.up[k]->l2->weight, d.up[k]->l2->bias);
  }
  std::vector<torch::Tensor> g_parts;
  for (int j = 0; j < 6; ++j) {
    const net::Mlp2& net = InfluenceNet(d, j);
    const int64_t dk = w.d[j / 2];
    g_parts.push_back(net->l1->weight.slice(1, dk, dk + 7));  // first Linear on [ctx, g, tau]
    w.influence2[j] = FromTorch(net->l2->weight, net->l2->bias);
  }
  w.influence_g = FromTorch(torch::cat(g_parts, 0), torch::Tensor());
  return w;
}

// Context features c_k / t_k of every row of x through net0 then net_k.
std::array<torch::Tensor, 3> ContextOf(torch::nn::Sequential& net0,
                                       std::array<torch::nn::Sequential, 3>& nets,
                                       const torch::Tensor& x) {
  const torch::Tensor x0 = net0->forward(x);
  return {nets[0]->forward(x0), nets[1]->forward(x0), nets[2]->forward(x0)};
}

// Everything of a call that does not depend on the text.
struct CallContext {
  int branches = 1;
  std::array<torch::Tensor, 3> cloud;  // [branches, d_k]: c, then the null condition
  std::array<torch::Tensor, 3> text;   // [texts (+1 null), d_k]
  std::array<torch::Tensor, 3> time;   // [steps, d_k]
  torch::Tensor influence_time;        // [steps, W]
};

CallContext MakeCallContext(net::DenoiserImpl& d, const torch::Tensor& c,
                            const torch::Tensor& texts, const std::vector<int>& ts, int T,
                            bool guided) {
  CallContext cc;
  cc.branches = guided ? 2 : 1;
  torch::Tensor cb = c.reshape({1, -1}), tb = texts;
  if (guided) {  // the null condition: both inputs zeroed (as in training)
    cb = torch::cat({cb, torch::zeros_like(cb)});
    tb = torch::cat({tb, torch::zeros({1, texts.size(1)})});
  }
  cc.cloud = ContextOf(d.cloud_net0, d.cloud_net, cb);
  cc.text = ContextOf(d.text_net0, d.text_net, tb);
  torch::Tensor tau = torch::empty({static_cast<int64_t>(ts.size()), 1});
  for (size_t i = 0; i < ts.size(); ++i) tau[i][0] = ts[i] / static_cast<double>(T);
  cc.time = d.TimeFeatures(tau);
  std::vector<torch::Tensor> parts;
  for (int j = 0; j < 6; ++j) {
    const int64_t dk = d.context_dims[j / 2];
    const torch::Tensor w1 = InfluenceNet(d, j)->l1->weight;
    parts.push_back(cc.time[j / 2].matmul(w1.slice(1, dk + 7, 2 * dk + 7).t()));
  }
  cc.influence_time = torch::cat(parts, 1);
  return cc;
}

fused::Conditioning MakeConditioning(net::DenoiserImpl& d, const CallContext& cc, int64_t text,
                                     double guidance) {
  fused::Conditioning out;
  out.branches = cc.branches;
  out.guidance = static_cast<float>(guidance);
  const int64_t null_text = cc.text[0].size(0) - 1;
  std::array<torch::Tensor, 3> cloud, txt;
  for (int k = 0; k < 3; ++k) {
    cloud[k] = cc.cloud[k];
    txt[k] = cc.branches == 2 ? torch::stack({cc.text[k][text], cc.text[k][null_text]})
                              : cc.text[k][text].unsqueeze(0);
    out.cloud[k] = Floats(cloud[k]);
    out.text[k] = Floats(txt[k]);
    out.time[k] = Floats(cc.time[k]);
  }
  std::vector<torch::Tensor> constant;
  for (int j = 0; j < 6; ++j) {
    const net::Mlp2& net = InfluenceNet(d, j);
    const int64_t dk = d.context_dims[j / 2];
    const torch::Tensor& feats = j % 2 == 0 ? cloud[j / 2] : txt[j / 2];
    constant.push_back(feats.matmul(net->l1->weight.slice(1, 0, dk).t()) + net->l1->bias);
  }
  out.influence_constant = Floats(torch::cat(constant, 1));  // [branches, W]
  out.steps = static_cast<int>(cc.time[0].size(0));
  out.influence_time = Floats(cc.influence_time);
  return out;
}

fused::SolverSpec MakeSolver(const net::Schedule& s, Sampler sampler, const std::vector<int>& ts) {
  fused::SolverSpec spec;
  spec.solver = sampler == Sampler::kFast ? fused::Solver::kDpmSolver2M : fused::Solver::kDdim;
  for (int t : ts) spec.alpha_bar.push_back(s.alpha_bar[t]);
  // Both end at t = 0 (alpha_bar 1): the last step returns the (first-order) data prediction
  // of the last evaluation, with no noise left. (Stopping the fast sampler at its last time
  // point t = 1 instead left sigma = 0.01 of noise: 1 mm on translations.)
  spec.alpha_bar.push_back(1.0);
  return spec;
}

}  // namespace

std::vector<torch::Tensor> SamplePosesFused(const ModelImpl& model, const torch::Tensor& c,
                                            const torch::Tensor& texts, int n, Sampler sampler,
                                            int steps, double guidance,
                                            const std::vector<uint64_t>& seeds) {
  if (sampler == Sampler::kDdpm) {
    throw InputError("", "--sampler", "the fused path runs only the deterministic samplers");
  }
  torch::NoGradGuard no_grad;
  net::Network network = model.network;  // shallow handle copy (non-const access)
  net::DenoiserImpl& d = *network->denoiser;
  const int64_t m = texts.size(0);
  const std::vector<int> ts = SamplerTimesteps(model.schedule, sampler, steps);
  const fused::DenoiserWeights weights = ExtractWeights(d);
  const CallContext cc = MakeCallContext(d, c, texts, ts, model.schedule.T, guidance != 0.0);
  const fused::SolverSpec solver = MakeSolver(model.schedule, sampler, ts);
  std::vector<fused::Conditioning> cond;
  std::vector<torch::Tensor> out;
  for (int64_t j = 0; j < m; ++j) {
    cond.push_back(MakeConditioning(d, cc, j, guidance));
    at::Generator gen = at::detail::createCPUGenerator(seeds.at(j));
    out.push_back(torch::randn({n, 7}, gen).contiguous());  // as the LibTorch samplers
  }
  // Tasks = (text, chunk of kChunkRows rows), taken in turn by whichever thread is free. Plain
  // threads that block when done rather than an OpenMP region: on a shared machine OpenMP's
  // spinning workers made 2 threads slower than 1 (engine/README.md, "Performance").
  const int64_t chunks = (n + fused::kChunkRows - 1) / fused::kChunkRows;
  const int64_t tasks = m * chunks;
  ParallelTasks(tasks, [&](int64_t task) {
    const int64_t j = task / chunks, first = (task % chunks) * fused::kChunkRows;
    const int rows = static_cast<int>(std::min<int64_t>(fused::kChunkRows, n - first));
    fused::SampleChunk(weights, cond[j], solver, out[j].data_ptr<float>() + first * 7, rows);
  });
  return out;
}

torch::Tensor FusedEpsilon(const ModelImpl& model, const torch::Tensor& c,
                           const torch::Tensor& text, const torch::Tensor& g_in, int t,
                           double guidance) {
  torch::NoGradGuard no_grad;
  net::Network network = model.network;
  net::DenoiserImpl& d = *network->denoiser;
  const fused::DenoiserWeights weights = ExtractWeights(d);
  const CallContext cc =
      MakeCallContext(d, c, text.reshape({1, -1}), {t}, model.schedule.T, guidance != 0.0);
  const fused::Conditioning cond = MakeConditioning(d, cc, 0, guidance);
  const torch::Tensor g = g_in.to(torch::kFloat).contiguous();
  const int64_t R = g.size(0);
  torch::Tensor out = torch::empty({cond.branches, R, 7});
  for (int64_t first = 0; first < R; first += fused::kChunkRows) {
    const int rows = static_cast<int>(std::min<int64_t>(fused::kChunkRows, R - first));
    std::vector<float> eps(static_cast<size_t>(cond.branches) * rows * 7);
    fused::EpsilonChunk(weights, cond, 0, g.data_ptr<float>() + first * 7, rows, eps.data());
    for (int b = 0; b < cond.branches; ++b) {
      std::copy(eps.begin() + static_cast<size_t>(b) * rows * 7,
                eps.begin() + static_cast<size_t>(b + 1) * rows * 7,
                out[b].data_ptr<float>() + first * 7);
    }
  }
  return out;
}

}  // namespace affordbench::engine
