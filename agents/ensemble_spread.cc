#include "agents/ensemble_spread.h"

#include <cmath>
#include <vector>

#include "agents/critic_ensemble.h"
#include "agents/multi_head_actor.h"
#include "core/error.h"

namespace pbac::agents {

namespace {

// (1/rows) Σ_r sqrt(unbiased variance of the `members` values v[m · member_stride + r ·
// row_stride]); NaN for fewer than two members.
double MeanStd(const float* v, int members, int rows, int64_t member_stride, int64_t row_stride) {
  if (members < 2 || rows < 1) return std::numeric_limits<double>::quiet_NaN();
  double total = 0.0;
  for (int r = 0; r < rows; ++r) {
    double mean = 0.0;
    for (int m = 0; m < members; ++m) mean += v[m * member_stride + r * row_stride];
    mean /= members;
    double squares = 0.0;
    for (int m = 0; m < members; ++m) {
      const double d = v[m * member_stride + r * row_stride] - mean;
      squares += d * d;
    }
    total += std::sqrt(squares / (members - 1));
  }
  return total / rows;
}

}  // namespace

EnsembleSpread MeasureSpread(core::ThreadPool& pool, Agent& agent,
                             core::MatrixView<const float> obs,
                             core::MatrixView<const float> actions) {
  const int rows = static_cast<int>(obs.rows);
  PBAC_CHECK(rows >= 1 && rows <= agent.batch_size() && actions.rows == obs.rows,
             "MeasureSpread: {} observation and {} action rows, batch size {}", obs.rows,
             actions.rows, agent.batch_size());
  EnsembleSpread spread;

  CriticEnsemble& critics = agent.critics();
  const int k = critics.num_critics(), outputs = critics.mlp().shape().out_dim;
  std::vector<float> q(static_cast<size_t>(k) * rows * outputs);
  critics.ForwardForLoss(pool, obs, actions, q.data());
  // q is [K x B x O]: member stride B·O, row stride O, output 0.
  spread.critic_std = MeanStd(q.data(), k, rows, int64_t{rows} * outputs, outputs);

  MultiHeadActor& actor = agent.actor();
  const int heads = actor.num_members() * actor.num_heads(), act_dim = actor.act_dim();
  if (heads >= 2) {
    std::vector<float> a(static_cast<size_t>(heads) * rows * act_dim);
    actor.Forward(pool, obs);
    actor.HeadMeans(a.data());
    // a is [M x B x H x A]. Head (m, h) of row b, dim j sits at ((m·B + b)·H + h)·A + j; with
    // H = 1 or M = 1 one stride covers every head: the members' (B·A) or the heads' (A).
    double total = 0.0;
    for (int j = 0; j < act_dim; ++j) {
      if (actor.num_members() == 1) {
        total += MeanStd(a.data() + j, heads, rows, act_dim, int64_t{heads} * act_dim);
      } else {
        PBAC_CHECK(actor.num_heads() == 1, "MeasureSpread: {} members of {} heads each",
                   actor.num_members(), actor.num_heads());
        total += MeanStd(a.data() + j, heads, rows, int64_t{rows} * act_dim, act_dim);
      }
    }
    spread.head_std = total / act_dim;
  }
  return spread;
}

}  // namespace pbac::agents
