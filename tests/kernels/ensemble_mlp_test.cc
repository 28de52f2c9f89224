// The ensemble MLP: layout, the §1.1 test vector, fast path against the scalar reference,
// gradients against finite differences, fused K-pass against K single passes, thread counts.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "core/cpu_features.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "kernels/ensemble_mlp.h"
#include "kernels/ref/ensemble_mlp_ref.h"

namespace pbac::kernels {
namespace {

std::vector<float> RandomVector(int64_t n, uint64_t seed, double scale = 1.0) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, 7);
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(scale * rng.Uniform(-1, 1));
  return v;
}

std::string Name(const EnsembleMlpShape& s, int batch, InputMode mode) {
  return "K=" + std::to_string(s.num_members) + " in=" + std::to_string(s.in_dim) +
         " W=" + std::to_string(s.hidden_dim) + " D=" + std::to_string(s.num_layers) +
         " out=" + std::to_string(s.out_dim) +
         (s.activation == Activation::kCrelu ? " crelu" : " relu") + (s.layer_norm ? "+ln" : "") +
         " B=" + std::to_string(batch) + (mode == InputMode::kShared ? " shared" : " per-member");
}

// The input of the byte-identity tests below, whose in_dim is 14: x itself for shared and
// per-member rows; for state-action, states [B x 11] at x and one [B x 3] action block per
// member after them (x holds K·B·14 floats, enough for both).
EnsembleInput InputOf(const float* data, InputMode mode, int B) {
  if (mode != InputMode::kStateAction) return {data, mode, B};
  return StateActionInput(data, 11, data + int64_t{B} * 11, MemberRowLayout::MemberMajor(B, 3),
                          B);
}
constexpr InputMode kAllModes[] = {InputMode::kShared, InputMode::kPerMember,
                                   InputMode::kStateAction};

TEST(EnsembleMlpShape, LayoutIsLayerMajorMemberContiguous) {
  const EnsembleMlpShape s{.num_members = 10, .in_dim = 14, .hidden_dim = 256, .num_layers = 3,
                           .out_dim = 1};
  EXPECT_EQ(s.LayerInDim(0), 14);
  EXPECT_EQ(s.LayerInDim(1), 512);
  EXPECT_EQ(s.LayerInDim(2), 512);
  EXPECT_EQ(s.LayerOutDim(1), 256);
  EXPECT_EQ(s.LayerOutDim(2), 1);
  EXPECT_EQ(s.NumParams(), 10 * (256 * 15 + 256 * 513 + 1 * 513));
  EXPECT_EQ(s.WeightOffset(0, 0), 0);
  EXPECT_EQ(s.WeightOffset(0, 1), 256 * 14);        // member blocks follow each other
  EXPECT_EQ(s.BiasOffset(0, 0), 10 * 256 * 14);     // biases after all members' weights
  EXPECT_EQ(s.WeightOffset(1, 0), 10 * 256 * 15);
  EXPECT_EQ(s.BiasOffset(2, 9), s.NumParams() - 1);
  const EnsembleMlpShape relu{.num_members = 1, .in_dim = 3, .hidden_dim = 4, .num_layers = 1,
                              .out_dim = 2, .activation = Activation::kRelu};
  EXPECT_EQ(relu.NumParams(), 2 * 4);  // a single Linear(3 -> 2)
  EXPECT_DOUBLE_EQ(s.ForwardFlops(256), 2.0 * 256 * 10 * (14 * 256 + 512 * 256 + 512));
}

TEST(EnsembleMlpShape, RejectsNonPositiveDims) {
  EXPECT_THROW(EnsembleMlp({.num_members = 0}), core::Error);
  EXPECT_THROW(EnsembleMlp({.in_dim = 0}), core::Error);
  EXPECT_THROW(EnsembleMlp({.num_layers = 0}), core::Error);
}

// §1.1: LN of [1, 2, 3] is [-1.2247357, 0, 1.2247357]; CReLU of that is
// [0, 0, 1.2247357, 1.2247357, 0, 0]. Built as identity Linear -> LN -> CReLU -> identity Linear.
TEST(EnsembleMlp, LayerNormAndCreluTestVector) {
  const EnsembleMlp mlp({.num_members = 1, .in_dim = 3, .hidden_dim = 3, .num_layers = 2,
                         .out_dim = 6});
  const EnsembleMlpShape& s = mlp.shape();
  std::vector<float> params(mlp.num_params(), 0.0f);
  for (int i = 0; i < 3; ++i) params[s.WeightOffset(0, 0) + i * 3 + i] = 1.0f;
  for (int i = 0; i < 6; ++i) params[s.WeightOffset(1, 0) + i * 6 + i] = 1.0f;
  const float x[3] = {1, 2, 3};
  float out[6];
  core::ThreadPool pool(1);
  mlp.Forward(params.data(), SharedInput(x, 1), out, nullptr, pool);
  const float expected[6] = {0, 0, 1.2247357f, 1.2247357f, 0, 0};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(out[i], expected[i], 1e-6) << i;
  double ref_out[6];
  std::vector<double> ref_params(params.begin(), params.end());
  const double xd[3] = {1, 2, 3};
  ref::EnsembleForward<double>(s, ref_params.data(), xd, InputMode::kShared, 1, ref_out);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(ref_out[i], expected[i], 1e-7) << i;
}

TEST(EnsembleMlp, InitIsPytorchDefaultUniform) {
  const EnsembleMlp mlp({.num_members = 3, .in_dim = 16, .hidden_dim = 64, .num_layers = 3,
                         .out_dim = 1});
  std::vector<float> params(mlp.num_params());
  core::RngStream rng(1, core::StreamPurpose::kParameterInit, 0);
  mlp.InitParameters(params.data(), rng);
  const EnsembleMlpShape& s = mlp.shape();
  for (int l = 0; l < 3; ++l) {
    const float bound = 1.0f / std::sqrt(static_cast<float>(s.LayerInDim(l)));
    const int64_t n = int64_t{s.LayerOutDim(l)} * s.LayerInDim(l);
    double max_abs = 0, sum_sq = 0;
    for (int64_t i = 0; i < n; ++i) {
      const float w = params[s.WeightOffset(l, 1) + i];
      max_abs = std::max(max_abs, double{std::abs(w)});
      sum_sq += double{w} * w;
    }
    EXPECT_LE(max_abs, bound);
    if (n > 1000) {
      EXPECT_NEAR(sum_sq / static_cast<double>(n), bound * bound / 3.0, 0.1 * bound * bound / 3.0)
          << l;
    }
  }
  // Members are initialized independently.
  EXPECT_NE(params[s.WeightOffset(1, 0)], params[s.WeightOffset(1, 1)]);
}

struct Case {
  EnsembleMlpShape shape;
  int batch;
  InputMode mode;
  InputGradRange grad_cols;
};

// The fast path on `input` against the float reference on `ref_rows` (the rows the input
// stands for, in `ref_mode`): outputs, parameter gradients and the grad_cols input gradient.
void ExpectMatchesReference(const EnsembleMlp& mlp, const std::vector<float>& params,
                            const EnsembleInput& input, const std::vector<float>& ref_rows,
                            InputMode ref_mode, InputGradRange grad_cols) {
  const EnsembleMlpShape& s = mlp.shape();
  const int K = s.num_members, B = input.batch_size;
  const auto d_out = RandomVector(int64_t{K} * B * s.out_dim, 3);
  core::ThreadPool pool(2);

  EnsembleWorkspace ws(mlp, B + 3);
  std::vector<float> out(int64_t{K} * B * s.out_dim), ref_out(out.size());
  mlp.Forward(params.data(), input, out.data(), &ws, pool);
  ref::EnsembleForward<float>(s, params.data(), ref_rows.data(), ref_mode, B, ref_out.data());
  for (size_t i = 0; i < out.size(); ++i) {
    ASSERT_NEAR(out[i], ref_out[i], 2e-4 * (1 + std::abs(ref_out[i]))) << "out " << i;
  }

  const int ncols = grad_cols.size();
  const int64_t d_input_size = int64_t{ref_mode == InputMode::kShared ? 1 : K} * B * ncols;
  std::vector<float> grads(mlp.num_params(), 123.0f), ref_grads(mlp.num_params());
  std::vector<float> d_input(d_input_size + 1, 7.0f), ref_d_input(d_input_size + 1);
  mlp.Backward(params.data(), input, ws, d_out.data(), grads.data(), grad_cols, d_input.data(),
               pool);
  ref::EnsembleBackward<float>(s, params.data(), ref_rows.data(), ref_mode, B, d_out.data(),
                               ref_grads.data(), grad_cols, ref_d_input.data());
  double max_ref = 0;
  for (float g : ref_grads) max_ref = std::max(max_ref, double{std::abs(g)});
  for (size_t i = 0; i < grads.size(); ++i) {
    ASSERT_NEAR(grads[i], ref_grads[i], 2e-4 * (1 + std::abs(ref_grads[i])) + 1e-5 * max_ref)
        << "param grad " << i;
  }
  for (int64_t i = 0; i < d_input_size; ++i) {
    ASSERT_NEAR(d_input[i], ref_d_input[i], 2e-4 * (1 + std::abs(ref_d_input[i])))
        << "input grad " << i;
  }
  EXPECT_EQ(d_input[d_input_size], 7.0f) << "wrote past the input gradient";
}

// Fast path (whatever core::ActiveIsa() selects) against the float reference.
void CheckAgainstReference(const Case& c) {
  SCOPED_TRACE(Name(c.shape, c.batch, c.mode));
  const EnsembleMlp mlp(c.shape);
  const EnsembleMlpShape& s = mlp.shape();
  const int K = s.num_members, B = c.batch;
  const auto params = RandomVector(mlp.num_params(), 1, 0.5);
  const auto x = RandomVector(int64_t{c.mode == InputMode::kShared ? 1 : K} * B * s.in_dim, 2, 2.0);
  ExpectMatchesReference(mlp, params, {x.data(), c.mode, B}, x, c.mode, c.grad_cols);
}

TEST(EnsembleMlp, FastPathMatchesReferenceAcrossShapes) {
  std::vector<Case> cases;
  const int in_dims[] = {14, 113, 365};
  const int out_dims[] = {1, 3, 17};
  const int batches[] = {1, 7, 64, 257};
  int variant = 0;
  for (int in : in_dims) {
    for (int out : out_dims) {
      for (int batch : batches) {
        const int v = variant++;
        EnsembleMlpShape s{.num_members = 1 + v % 4 * 3,
                           .in_dim = in,
                           .hidden_dim = (v % 3 == 0) ? 256 : 40 + v % 5,
                           .num_layers = 1 + v % 3,
                           .out_dim = out,
                           .activation = v % 2 ? Activation::kRelu : Activation::kCrelu,
                           .layer_norm = v % 5 != 1};
        const InputMode mode = v % 2 ? InputMode::kPerMember : InputMode::kShared;
        const InputGradRange cols = v % 3 == 2 ? InputGradRange{0, 0}
                                               : InputGradRange{in - std::min(in, 3 + v % 5), in};
        cases.push_back({s, batch, mode, cols});
      }
    }
  }
  // The default critic and actor shapes too.
  cases.push_back({{.num_members = 10, .in_dim = 14, .hidden_dim = 256, .num_layers = 3,
                    .out_dim = 1}, 256, InputMode::kShared, {11, 14}});
  cases.push_back({{.num_members = 10, .in_dim = 14, .hidden_dim = 256, .num_layers = 3,
                    .out_dim = 1}, 256, InputMode::kPerMember, {11, 14}});
  cases.push_back({{.num_members = 1, .in_dim = 11, .hidden_dim = 256, .num_layers = 3,
                    .out_dim = 60}, 256, InputMode::kShared, {0, 0}});
  for (const Case& c : cases) CheckAgainstReference(c);
}

// A state-action input stands for the per-member rows [state b, action (k, b)]: the fast path
// on the two matrices against the reference on those rows, built here. Every layout (actions
// shared by all members, a block per member, a multi-head actor's rows, blocks shared by pairs
// of members), state and action parts small and large (the products' own loops and oneDNN, the
// action part accumulated onto the state part), and a single network's split backward (K = 1,
// B = 256, with its parameter gradient split over output columns).
TEST(EnsembleMlp, StateActionInputMatchesReferenceOnTheRowsItStandsFor) {
  enum Layout { kSharedActions, kMemberMajor, kRowMajor, kPairs };
  struct StateActionCase {
    int K, S, A, W, B;
    Layout layout;
  };
  for (const StateActionCase c :
       {StateActionCase{10, 11, 3, 64, 100, kSharedActions}, {10, 11, 3, 64, 100, kMemberMajor},
        {10, 11, 3, 64, 100, kRowMajor}, {10, 11, 3, 64, 100, kPairs},
        {4, 3, 1, 32, 37, kRowMajor}, {3, 45, 17, 48, 20, kRowMajor},
        {1, 11, 3, 64, 256, kSharedActions}, {2, 376, 17, 256, 64, kMemberMajor}}) {
    const EnsembleMlp mlp({.num_members = c.K, .in_dim = c.S + c.A, .hidden_dim = c.W,
                           .num_layers = 3, .out_dim = 1});
    const EnsembleMlpShape& s = mlp.shape();
    const int K = c.K, B = c.B, in = s.in_dim;
    SCOPED_TRACE(Name(s, B, InputMode::kStateAction) + " layout " + std::to_string(c.layout));
    const MemberRowLayout layout =
        c.layout == kSharedActions ? MemberRowLayout::Shared(c.A)
        : c.layout == kMemberMajor ? MemberRowLayout::MemberMajor(B, c.A)
        : c.layout == kRowMajor    ? MemberRowLayout::RowMajor(K, c.A)
                                   : MemberRowLayout::Grouped(B, c.A, 2);
    const int blocks = c.layout == kSharedActions ? 1 : c.layout == kPairs ? (K + 1) / 2 : K;
    // (As in every reference check here, no pre-activation of these draws lies within float
    // rounding of a CReLU kink, where float and double would route a row's gradient apart.)
    const auto params = RandomVector(mlp.num_params(), 91, 0.5);
    const auto states = RandomVector(int64_t{B} * c.S, 92, 2.0);
    const auto actions = RandomVector(int64_t{blocks} * B * c.A, 93);
    // The rows it stands for: one [B x in] block for shared actions, else one per member.
    const bool shared = c.layout == kSharedActions;
    const InputMode ref_mode = shared ? InputMode::kShared : InputMode::kPerMember;
    std::vector<float> rows(int64_t{shared ? 1 : K} * B * in);
    for (int k = 0; k < (shared ? 1 : K); ++k) {
      for (int b = 0; b < B; ++b) {
        float* row = rows.data() + (int64_t{k} * B + b) * in;
        std::copy_n(states.data() + int64_t{b} * c.S, c.S, row);
        std::copy_n(actions.data() + layout.Offset(k, b), c.A, row + c.S);
      }
    }
    ExpectMatchesReference(mlp, params,
                           StateActionInput(states.data(), c.S, actions.data(), layout, B), rows,
                           ref_mode, {c.S, in});
  }
}

TEST(EnsembleMlp, RejectsAStateActionInputThatDoesNotFit) {
  const EnsembleMlp mlp({.num_members = 2, .in_dim = 4, .hidden_dim = 8, .num_layers = 2,
                         .out_dim = 1});
  std::vector<float> params(mlp.num_params()), x(4 * 8), out(16);
  core::ThreadPool pool(1);
  for (const EnsembleInput bad :
       {StateActionInput(x.data(), 4, x.data(), MemberRowLayout::Shared(0), 4),   // no actions
        StateActionInput(x.data(), 3, nullptr, MemberRowLayout::Shared(1), 4),    // null
        StateActionInput(x.data(), 2, x.data(), MemberRowLayout::Shared(1), 4)}) {  // stride < 2
    EXPECT_THROW(mlp.Forward(params.data(), bad, out.data(), nullptr, pool), core::Error);
  }
}

// d(Σ d_out ⊙ f)/dθ and /dx against central differences, all in double (reference).
TEST(EnsembleMlpReference, GradientsMatchFiniteDifferences) {
  for (Activation act : {Activation::kCrelu, Activation::kRelu}) {
    for (InputMode mode : {InputMode::kShared, InputMode::kPerMember}) {
      const EnsembleMlpShape s{.num_members = 2, .in_dim = 5, .hidden_dim = 6, .num_layers = 3,
                               .out_dim = 2, .activation = act, .layer_norm = true};
      const int B = 3, K = 2;
      auto to_double = [](const std::vector<float>& v) {
        return std::vector<double>(v.begin(), v.end());
      };
      std::vector<double> params = to_double(RandomVector(s.NumParams(), 11, 0.7));
      std::vector<double> x =
          to_double(RandomVector(int64_t{mode == InputMode::kShared ? 1 : K} * B * 5, 12, 1.5));
      const std::vector<double> d_out = to_double(RandomVector(K * B * 2, 13));
      auto objective = [&](const std::vector<double>& p, const std::vector<double>& in) {
        std::vector<double> out(K * B * 2);
        ref::EnsembleForward<double>(s, p.data(), in.data(), mode, B, out.data());
        double sum = 0;
        for (size_t i = 0; i < out.size(); ++i) sum += d_out[i] * out[i];
        return sum;
      };
      const InputGradRange cols{1, 5};
      std::vector<double> grads(s.NumParams());
      std::vector<double> d_input(int64_t{mode == InputMode::kShared ? 1 : K} * B * 4);
      ref::EnsembleBackward<double>(s, params.data(), x.data(), mode, B, d_out.data(),
                                    grads.data(), cols, d_input.data());
      const double h = 1e-6;
      for (int64_t i = 0; i < s.NumParams(); ++i) {
        auto p = params;
        p[i] += h;
        const double up = objective(p, x);
        p[i] -= 2 * h;
        const double down = objective(p, x);
        ASSERT_NEAR(grads[i], (up - down) / (2 * h), 1e-6 * (1 + std::abs(grads[i]))) << i;
      }
      const int rows = (mode == InputMode::kShared ? 1 : K) * B;
      for (int r = 0; r < rows; ++r) {
        for (int c = 0; c < 4; ++c) {
          auto in = x;
          in[r * 5 + 1 + c] += h;
          const double up = objective(params, in);
          in[r * 5 + 1 + c] -= 2 * h;
          const double down = objective(params, in);
          ASSERT_NEAR(d_input[r * 4 + c], (up - down) / (2 * h), 1e-6) << r << "," << c;
        }
      }
    }
  }
}

// One K-member pass equals K single-member passes with the members' parameters, exactly.
TEST(EnsembleMlp, FusedPassEqualsLoopOfSingleMemberPasses) {
  const EnsembleMlpShape s{.num_members = 5, .in_dim = 17, .hidden_dim = 64, .num_layers = 3,
                           .out_dim = 1};
  const EnsembleMlp ensemble(s);
  EnsembleMlpShape single_shape = s;
  single_shape.num_members = 1;
  const EnsembleMlp single(single_shape);
  const int B = 33;
  const auto params = RandomVector(ensemble.num_params(), 21, 0.5);
  const auto x = RandomVector(B * 17, 22);
  const auto d_out = RandomVector(5 * B, 23);
  core::ThreadPool pool(2);
  EnsembleWorkspace ws(ensemble, B);
  std::vector<float> out(5 * B), grads(ensemble.num_params()), d_x(B * 3);
  ensemble.Forward(params.data(), SharedInput(x.data(), B), out.data(), &ws, pool);
  ensemble.Backward(params.data(), SharedInput(x.data(), B), ws, d_out.data(), grads.data(),
                    {14, 17}, d_x.data(), pool);

  std::vector<float> d_x_sum(B * 3, 0.0f);
  for (int k = 0; k < 5; ++k) {
    std::vector<float> p(single.num_params());
    for (int l = 0; l < 3; ++l) {
      const int64_t nw = int64_t{s.LayerOutDim(l)} * s.LayerInDim(l);
      std::memcpy(&p[single_shape.WeightOffset(l, 0)], &params[s.WeightOffset(l, k)], nw * 4);
      std::memcpy(&p[single_shape.BiasOffset(l, 0)], &params[s.BiasOffset(l, k)],
                  s.LayerOutDim(l) * 4);
    }
    EnsembleWorkspace ws1(single, B);
    std::vector<float> out1(B), g1(single.num_params()), dx1(B * 3);
    single.Forward(p.data(), SharedInput(x.data(), B), out1.data(), &ws1, pool);
    single.Backward(p.data(), SharedInput(x.data(), B), ws1, &d_out[k * B], g1.data(), {14, 17},
                    dx1.data(), pool);
    EXPECT_EQ(0, std::memcmp(out1.data(), &out[k * B], B * 4)) << "member " << k;
    for (int l = 0; l < 3; ++l) {
      const int64_t nw = int64_t{s.LayerOutDim(l)} * s.LayerInDim(l);
      EXPECT_EQ(0, std::memcmp(&g1[single_shape.WeightOffset(l, 0)], &grads[s.WeightOffset(l, k)],
                               nw * 4));
      EXPECT_EQ(0, std::memcmp(&g1[single_shape.BiasOffset(l, 0)], &grads[s.BiasOffset(l, k)],
                               s.LayerOutDim(l) * 4));
    }
    for (int i = 0; i < B * 3; ++i) d_x_sum[i] += dx1[i];
  }
  // The shared input gradient is the sum over members (in float here; the scalar reference sums
  // in double, hence the tolerance).
  for (int i = 0; i < B * 3; ++i) EXPECT_NEAR(d_x_sum[i], d_x[i], 1e-6 * (1 + std::abs(d_x[i])));
}

TEST(EnsembleMlp, ZeroOutputGradientGivesZeroGradients) {
  const EnsembleMlp mlp({.num_members = 4, .in_dim = 14, .hidden_dim = 32, .num_layers = 3,
                         .out_dim = 1});
  const int B = 16;
  const auto params = RandomVector(mlp.num_params(), 31);
  const auto x = RandomVector(B * 14, 32);
  std::vector<float> out(4 * B), d_out(4 * B, 0.0f), grads(mlp.num_params(), 1.0f), dx(B * 3, 1);
  core::ThreadPool pool(1);
  EnsembleWorkspace ws(mlp, B);
  mlp.Forward(params.data(), SharedInput(x.data(), B), out.data(), &ws, pool);
  // Member 2's rows masked out entirely: its gradient blocks are exactly zero.
  for (int k = 0; k < 4; ++k) {
    for (int b = 0; b < B; ++b) d_out[k * B + b] = k == 2 ? 0.0f : 1.0f;
  }
  mlp.Backward(params.data(), SharedInput(x.data(), B), ws, d_out.data(), grads.data(), {11, 14},
               dx.data(), pool);
  const EnsembleMlpShape& s = mlp.shape();
  for (int l = 0; l < 3; ++l) {
    const int64_t nw = int64_t{s.LayerOutDim(l)} * s.LayerInDim(l);
    for (int64_t i = 0; i < nw; ++i) ASSERT_EQ(grads[s.WeightOffset(l, 2) + i], 0.0f);
    for (int o = 0; o < s.LayerOutDim(l); ++o) ASSERT_EQ(grads[s.BiasOffset(l, 2) + o], 0.0f);
    bool any_nonzero = false;
    for (int64_t i = 0; i < nw; ++i) any_nonzero |= grads[s.WeightOffset(l, 1) + i] != 0.0f;
    EXPECT_TRUE(any_nonzero) << "layer " << l;
  }
}

// K = 10 and 3: one task per member (K = 3 with B = 600: a member's forward in row blocks of
// 256). K = 1 with B = 256: the network is split into row tiles, its parameter gradient into
// output columns.
TEST(EnsembleMlp, ByteIdenticalForOneTwoAndFourThreads) {
  for (int K : {10, 1, 3}) {
    const EnsembleMlp mlp({.num_members = K, .in_dim = 14, .hidden_dim = 128, .num_layers = 3,
                           .out_dim = 2});
    const int B = K == 10 ? 100 : K == 3 ? 600 : 256;
    const auto params = RandomVector(mlp.num_params(), 41, 0.5);
    const auto x = RandomVector(int64_t{K} * B * 14, 42);
    const auto d_out = RandomVector(int64_t{K} * B * 2, 43);
    const int64_t n_out = int64_t{K} * B * 2, n_dx = int64_t{K} * B * 3;
    auto run = [&](int threads, InputMode mode) {
      core::ThreadPool pool(threads);
      EnsembleWorkspace ws(mlp, B);
      std::vector<float> result(n_out + mlp.num_params() + n_dx);
      const EnsembleInput in = InputOf(x.data(), mode, B);
      mlp.Forward(params.data(), in, result.data(), &ws, pool);
      mlp.Backward(params.data(), in, ws, d_out.data(), result.data() + n_out, {11, 14},
                   result.data() + n_out + mlp.num_params(), pool);
      return result;
    };
    for (InputMode mode : kAllModes) {
      const auto one = run(1, mode);
      EXPECT_EQ(0, std::memcmp(one.data(), run(2, mode).data(), one.size() * 4)) << "K=" << K;
      EXPECT_EQ(0, std::memcmp(one.data(), run(4, mode).data(), one.size() * 4)) << "K=" << K;
    }
  }
}

// Results must not depend on where the caller's buffers start (a loop that peels to the
// destination's alignment would put elements in other lanes; the kernels never do).
// K = 6: one task per member; K = 1 with B = 256: the single network's split backward.
TEST(EnsembleMlp, ByteIdenticalForAnyBufferAlignment) {
  for (auto [K, B, out_dim] : {std::tuple{6, 50, 1}, {6, 50, 7}, {1, 256, 7}}) {
    const EnsembleMlp mlp({.num_members = K, .in_dim = 14, .hidden_dim = 100, .num_layers = 3,
                           .out_dim = out_dim});
    const auto params0 = RandomVector(mlp.num_params(), 51, 0.5);
    const auto x0 = RandomVector(K * B * 14, 52);
    const auto d_out0 = RandomVector(K * B * out_dim, 53);
    const int64_t result_size = K * B * out_dim + mlp.num_params() + K * B * 3;
    auto run = [&](int shift, InputMode mode) {
      std::vector<float> p(params0.size() + 8), x(x0.size() + 8), d(d_out0.size() + 8);
      std::vector<float> result(result_size + 8);
      std::copy(params0.begin(), params0.end(), p.begin() + shift);
      std::copy(x0.begin(), x0.end(), x.begin() + shift);
      std::copy(d_out0.begin(), d_out0.end(), d.begin() + shift);
      core::ThreadPool pool(1 + shift % 2);
      EnsembleWorkspace ws(mlp, B);
      float* r = result.data() + shift;
      const EnsembleInput in = InputOf(x.data() + shift, mode, B);
      mlp.Forward(p.data() + shift, in, r, &ws, pool);
      mlp.Backward(p.data() + shift, in, ws, d.data() + shift, r + K * B * out_dim, {11, 14},
                   r + K * B * out_dim + mlp.num_params(), pool);
      return std::vector<float>(r, r + result_size);
    };
    for (InputMode mode : kAllModes) {
      const auto aligned = run(0, mode);
      for (int shift = 1; shift < 8; ++shift) {
        const auto shifted = run(shift, mode);
        EXPECT_EQ(0, std::memcmp(aligned.data(), shifted.data(), result_size * 4))
            << "shift " << shift << " K " << K << " out_dim " << out_dim;
      }
    }
  }
}

// Without a workspace (inference) the hidden rows live in the kernels' per-thread scratch: the
// outputs equal the cached forward's, also when one thread's scratch served a larger shape first.
TEST(EnsembleMlp, ForwardWithoutWorkspaceEqualsCachedForward) {
  // The ReLU case after the CReLU ones: a wider hidden layer within a narrower scratch row.
  for (auto [K, B, width, act] :
       {std::tuple{1, 256, 256, Activation::kCrelu}, {3, 40, 64, Activation::kCrelu},
        {1, 7, 20, Activation::kCrelu}, {3, 64, 400, Activation::kRelu}}) {
    const EnsembleMlp mlp({.num_members = K, .in_dim = 9, .hidden_dim = width, .num_layers = 3,
                           .out_dim = 4, .activation = act});
    const auto params = RandomVector(mlp.num_params(), 71, 0.5);
    const auto x = RandomVector(int64_t{B} * 9, 72);
    core::ThreadPool pool(2);
    EnsembleWorkspace ws(mlp, B);
    std::vector<float> cached(int64_t{K} * B * 4), uncached(cached.size());
    mlp.Forward(params.data(), SharedInput(x.data(), B), cached.data(), &ws, pool);
    mlp.Forward(params.data(), SharedInput(x.data(), B), uncached.data(), nullptr, pool);
    EXPECT_EQ(cached, uncached) << "K=" << K << " B=" << B;
  }
}

// The actor update needs only dQ/da: skipping the parameter gradients leaves the input gradient
// unchanged, for one-task members and for row-tiled single networks.
TEST(EnsembleMlp, InputGradientWithoutParameterGradients) {
  for (int K : {4, 1}) {
    const EnsembleMlp mlp({.num_members = K, .in_dim = 14, .hidden_dim = 32, .num_layers = 3,
                           .out_dim = 1});
    const int B = 256;
    const auto params = RandomVector(mlp.num_params(), 61, 0.5);
    const auto x = RandomVector(int64_t{K} * B * 14, 62);
    const auto d_out = RandomVector(int64_t{K} * B, 63);
    core::ThreadPool pool(2);
    EnsembleWorkspace ws(mlp, B);
    std::vector<float> out(int64_t{K} * B), grads(mlp.num_params());
    std::vector<float> dx_full(int64_t{K} * B * 3), dx_only(dx_full.size());
    const EnsembleInput in = PerMemberInput(x.data(), B);
    mlp.Forward(params.data(), in, out.data(), &ws, pool);
    mlp.Backward(params.data(), in, ws, d_out.data(), grads.data(), {11, 14}, dx_full.data(), pool);
    mlp.Backward(params.data(), in, ws, d_out.data(), nullptr, {11, 14}, dx_only.data(), pool);
    EXPECT_EQ(dx_full, dx_only) << "K=" << K;
  }
}

TEST(EnsembleMlp, RejectsMisuse) {
  const EnsembleMlp mlp({.num_members = 2, .in_dim = 4, .hidden_dim = 8, .num_layers = 2,
                         .out_dim = 1});
  std::vector<float> params(mlp.num_params()), x(4 * 8), out(16), grads(mlp.num_params());
  core::ThreadPool pool(1);
  EnsembleWorkspace ws(mlp, 4);
  EXPECT_THROW(mlp.Forward(params.data(), SharedInput(x.data(), 8), out.data(), &ws, pool),
               core::Error);  // batch above max_batch
  mlp.Forward(params.data(), SharedInput(x.data(), 4), out.data(), &ws, pool);
  EXPECT_THROW(mlp.Backward(params.data(), SharedInput(x.data(), 3), ws, out.data(), grads.data(),
                            {}, nullptr, pool),
               core::Error);  // batch differs from the cached forward
  EXPECT_THROW(mlp.Backward(params.data(), SharedInput(x.data(), 4), ws, out.data(), grads.data(),
                            {2, 5}, out.data(), pool),
               core::Error);  // columns beyond in_dim
}

}  // namespace
}  // namespace pbac::kernels
