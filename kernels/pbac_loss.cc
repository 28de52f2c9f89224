#include "kernels/pbac_loss.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include "core/error.h"

namespace pbac::kernels {
namespace {

// Columns per tile: every per-column accumulator is a stack array of this length.
constexpr int64_t kMaxTileWidth = 64;
// The drawn mask of one tile (K × width bytes) lives on the stack.
constexpr int64_t kMaskTileBytes = 4096;
// At most this many chunks, so the per-chunk partials live on the stack too.
constexpr int64_t kMaxChunks = 64;
// Chunk sizes are multiples of this (a multiple of 4: one RandomBlock gives 4 columns).
constexpr int64_t kChunkQuantum = 64;

static_assert(kMaskTileBytes / kPbacLossMaxCritics >= 4, "a tile must hold one mask block");

int64_t TileWidth(int64_t num_critics) {
  const int64_t width = std::min(kMaxTileWidth, kMaskTileBytes / num_critics);
  return width / 4 * 4;
}

// Depends on B only: this is what makes the reduction order independent of the thread count.
int64_t ChunkSize(int64_t batch) {
  const int64_t quanta = (batch + kChunkQuantum - 1) / kChunkQuantum;
  const int64_t quanta_per_chunk = (quanta + kMaxChunks - 1) / kMaxChunks;
  return std::max<int64_t>(1, quanta_per_chunk) * kChunkQuantum;
}

struct Partial {
  double emp = 0.0;      // Σ m (q − y)²
  double prior = 0.0;    // Σ m (q − ȳ)²
  double log_var = 0.0;  // Σ_b ℓ_b
  int64_t clamped = 0;
};

struct Problem {
  const float* q = nullptr;
  const float* y = nullptr;
  float* dq = nullptr;
  int64_t num_critics = 0;  // K
  int64_t batch = 0;        // B
  // Explicit mask, or nullptr when drawn.
  const uint8_t* mask = nullptr;
  // Drawn mask.
  const BootstrapMaskSource* source = nullptr;
  uint8_t* mask_out = nullptr;
  // Coefficients (double).
  double inv_k = 0.0;
  double inv_k_minus_1 = 0.0;
  double clamp = 0.0;
  // The switches are folded into these: a disabled term's share is exactly 0.
  double emp_grad = 0.0;      // 2/(KB)
  double prior_grad = 0.0;    // 1/(σ0² K B) with kl_term, else 0
  double log_var_grad = 0.0;  // ([var_offset] γ² + [kl_term] ½)(1/B)·2/(K−1), divided
                              // by σ²_b per column (σ²_b >= c > 0, so 0 stays 0)
};

void FillMaskBlockRow(const BootstrapMaskSource& source, int64_t k, int64_t begin, int64_t width,
                      uint8_t* out) {
  for (int64_t j = 0; j < width; j += 4) {
    const int64_t b = begin + j;  // a multiple of 4
    const std::array<uint64_t, 4> words = core::RandomBlock(
        source.key, {source.update_index, static_cast<uint64_t>(k), static_cast<uint64_t>(b / 4),
                     0});
    const int64_t n = std::min<int64_t>(4, width - j);
    for (int64_t i = 0; i < n; ++i) {
      out[j + i] = core::BitsToUnitDouble(words[i]) >= source.rate ? 1 : 0;
    }
  }
}

// Columns [begin, begin + width), width <= kMaxTileWidth, begin a multiple of 4.
void ProcessTile(const Problem& p, int64_t begin, int64_t width, Partial& partial) {
  const int64_t K = p.num_critics;
  const int64_t B = p.batch;

  alignas(64) uint8_t mask_tile[kMaskTileBytes];
  const uint8_t* mask_base;
  int64_t mask_stride;
  if (p.mask != nullptr) {
    mask_base = p.mask + begin;
    mask_stride = B;
  } else {
    for (int64_t k = 0; k < K; ++k) {
      FillMaskBlockRow(*p.source, k, begin, width, mask_tile + k * width);
      if (p.mask_out != nullptr) {
        std::memcpy(p.mask_out + k * B + begin, mask_tile + k * width, width);
      }
    }
    mask_base = mask_tile;
    mask_stride = width;
  }

  alignas(64) double sum_y[kMaxTileWidth];
  alignas(64) double sum_mq[kMaxTileWidth];
  alignas(64) double ss[kMaxTileWidth];
  alignas(64) double grad_lv[kMaxTileWidth];
  alignas(64) double acc_emp[kMaxTileWidth];
  alignas(64) double acc_prior[kMaxTileWidth];
  for (int64_t j = 0; j < width; ++j) {
    sum_y[j] = 0.0;
    sum_mq[j] = 0.0;
    ss[j] = 0.0;
    acc_emp[j] = 0.0;
    acc_prior[j] = 0.0;
  }

  // Pass 1: Σ_k y and Σ_k m q per column.
  for (int64_t k = 0; k < K; ++k) {
    const float* qk = p.q + k * B + begin;
    const float* yk = p.y + k * B + begin;
    const uint8_t* mk = mask_base + k * mask_stride;
    for (int64_t j = 0; j < width; ++j) {
      const double m = mk[j] != 0 ? 1.0 : 0.0;
      sum_y[j] += static_cast<double>(yk[j]);
      sum_mq[j] += m * static_cast<double>(qk[j]);
    }
  }
  // Means in place: sum_y -> ȳ, sum_mq -> M.
  for (int64_t j = 0; j < width; ++j) {
    sum_y[j] *= p.inv_k;
    sum_mq[j] *= p.inv_k;
  }
  const double* ybar = sum_y;
  const double* mean_mq = sum_mq;

  // Pass 2: Σ_k (m q − M)².
  for (int64_t k = 0; k < K; ++k) {
    const float* qk = p.q + k * B + begin;
    const uint8_t* mk = mask_base + k * mask_stride;
    for (int64_t j = 0; j < width; ++j) {
      const double m = mk[j] != 0 ? 1.0 : 0.0;
      const double d = m * static_cast<double>(qk[j]) - mean_mq[j];
      ss[j] += d * d;
    }
  }

  // Per column: clamp, log-variance, and the variance term's gradient coefficient.
  for (int64_t j = 0; j < width; ++j) {
    const double v = ss[j] * p.inv_k_minus_1;
    if (v < p.clamp) {
      ++partial.clamped;
      partial.log_var += std::log(p.clamp);
      grad_lv[j] = 0.0;
    } else {
      partial.log_var += std::log(v);
      grad_lv[j] = p.log_var_grad / v;
    }
  }

  // Pass 3: the two masked squared errors and dL/dq.
  for (int64_t k = 0; k < K; ++k) {
    const float* qk = p.q + k * B + begin;
    const float* yk = p.y + k * B + begin;
    const uint8_t* mk = mask_base + k * mask_stride;
    float* dqk = p.dq + k * B + begin;
    for (int64_t j = 0; j < width; ++j) {
      const double m = mk[j] != 0 ? 1.0 : 0.0;
      const double qv = static_cast<double>(qk[j]);
      const double e = qv - static_cast<double>(yk[j]);
      const double r = qv - ybar[j];
      acc_emp[j] += m * (e * e);
      acc_prior[j] += m * (r * r);
      const double g =
          p.emp_grad * e + p.prior_grad * r - grad_lv[j] * (m * qv - mean_mq[j]);
      dqk[j] = static_cast<float>(m * g);
    }
  }
  for (int64_t j = 0; j < width; ++j) {
    partial.emp += acc_emp[j];
    partial.prior += acc_prior[j];
  }
}

void ProcessChunk(const Problem& p, int64_t begin, int64_t end, Partial& partial) {
  const int64_t tile = TileWidth(p.num_critics);
  for (int64_t t = begin; t < end; t += tile) {
    ProcessTile(p, t, std::min(tile, end - t), partial);
  }
}

Problem MakeProblem(core::MatrixView<const float> q, core::MatrixView<const float> y,
                    const PbacLossConfig& config, core::MatrixView<float> dq) {
  const int64_t K = q.rows;
  const int64_t B = q.cols;
  PBAC_CHECK(K >= 2 && K <= kPbacLossMaxCritics, "PbacLoss: K = {}; expected 2..{}", K,
             kPbacLossMaxCritics);
  PBAC_CHECK(B >= 1, "PbacLoss: B = {}; expected >= 1", B);
  PBAC_CHECK(y.rows == K && y.cols == B, "PbacLoss: y is {}x{}, q is {}x{}", y.rows, y.cols, K, B);
  PBAC_CHECK(dq.rows == K && dq.cols == B, "PbacLoss: dq is {}x{}, q is {}x{}", dq.rows, dq.cols,
             K, B);
  PBAC_CHECK(config.prior_variance > 0.0 && config.variance_clamp > 0.0,
             "PbacLoss: prior_variance {} and variance_clamp {} must be > 0",
             config.prior_variance, config.variance_clamp);
  const double kd = static_cast<double>(K);
  const double bd = static_cast<double>(B);
  Problem p;
  p.q = q.data;
  p.y = y.data;
  p.dq = dq.data;
  p.num_critics = K;
  p.batch = B;
  p.inv_k = 1.0 / kd;
  p.inv_k_minus_1 = 1.0 / (kd - 1.0);
  p.clamp = config.variance_clamp;
  p.emp_grad = 2.0 / (kd * bd);
  p.prior_grad = config.kl_term ? 1.0 / (config.prior_variance * kd * bd) : 0.0;
  const double log_var_weight =
      (config.var_offset ? config.gamma * config.gamma : 0.0) + (config.kl_term ? 0.5 : 0.0);
  p.log_var_grad = log_var_weight / bd * (2.0 / (kd - 1.0));
  return p;
}

PbacLossTerms Run(const Problem& p, const PbacLossConfig& config, core::ThreadPool* pool) {
  const int64_t chunk = ChunkSize(p.batch);
  const int64_t num_chunks = core::ThreadPool::ChunkCount(p.batch, chunk);
  PBAC_CHECK(num_chunks <= kMaxChunks, "PbacLoss: {} chunks", num_chunks);
  std::array<Partial, kMaxChunks> partials{};
  auto body = [&](int64_t begin, int64_t end) {
    ProcessChunk(p, begin, end, partials[static_cast<size_t>(begin / chunk)]);
  };
  if (pool != nullptr) {
    pool->ParallelFor(p.batch, chunk, body);
  } else {
    for (int64_t c = 0; c < num_chunks; ++c) body(c * chunk, std::min(p.batch, (c + 1) * chunk));
  }
  Partial total;
  for (int64_t c = 0; c < num_chunks; ++c) {
    const Partial& part = partials[static_cast<size_t>(c)];
    total.emp += part.emp;
    total.prior += part.prior;
    total.log_var += part.log_var;
    total.clamped += part.clamped;
  }
  const double kd = static_cast<double>(p.num_critics);
  const double bd = static_cast<double>(p.batch);
  const double mean_log_var = total.log_var / bd;
  PbacLossTerms terms;
  terms.emp = total.emp / (kd * bd);
  terms.kl_term = -0.5 * mean_log_var + total.prior / (2.0 * config.prior_variance * kd * bd);
  terms.var_offset = -(config.gamma * config.gamma) * mean_log_var;
  terms.loss = terms.emp;
  if (config.kl_term) terms.loss += terms.kl_term;
  if (config.var_offset) terms.loss += terms.var_offset;
  terms.num_clamped = total.clamped;
  return terms;
}

PbacLossTerms ExplicitMask(core::MatrixView<const float> q, core::MatrixView<const float> y,
                           core::MatrixView<const uint8_t> mask, const PbacLossConfig& config,
                           core::MatrixView<float> dq, core::ThreadPool* pool) {
  Problem p = MakeProblem(q, y, config, dq);
  PBAC_CHECK(mask.data != nullptr && mask.rows == q.rows && mask.cols == q.cols,
             "PbacLoss: mask is {}x{}, q is {}x{}", mask.rows, mask.cols, q.rows, q.cols);
  p.mask = mask.data;
  return Run(p, config, pool);
}

PbacLossTerms DrawnMask(core::MatrixView<const float> q, core::MatrixView<const float> y,
                        const BootstrapMaskSource& source, const PbacLossConfig& config,
                        core::MatrixView<float> dq, core::MatrixView<uint8_t> mask_out,
                        core::ThreadPool* pool) {
  Problem p = MakeProblem(q, y, config, dq);
  p.source = &source;
  if (mask_out.data != nullptr) {
    PBAC_CHECK(mask_out.rows == q.rows && mask_out.cols == q.cols,
               "PbacLoss: mask_out is {}x{}, q is {}x{}", mask_out.rows, mask_out.cols, q.rows,
               q.cols);
    p.mask_out = mask_out.data;
  }
  return Run(p, config, pool);
}

}  // namespace

PbacLossTerms PbacLoss(core::MatrixView<const float> q, core::MatrixView<const float> y,
                       core::MatrixView<const uint8_t> mask, const PbacLossConfig& config,
                       core::MatrixView<float> dq) {
  return ExplicitMask(q, y, mask, config, dq, nullptr);
}

PbacLossTerms PbacLoss(core::MatrixView<const float> q, core::MatrixView<const float> y,
                       core::MatrixView<const uint8_t> mask, const PbacLossConfig& config,
                       core::MatrixView<float> dq, core::ThreadPool& pool) {
  return ExplicitMask(q, y, mask, config, dq, &pool);
}

PbacLossTerms PbacLossDrawnMask(core::MatrixView<const float> q, core::MatrixView<const float> y,
                                const BootstrapMaskSource& mask, const PbacLossConfig& config,
                                core::MatrixView<float> dq, core::MatrixView<uint8_t> mask_out) {
  return DrawnMask(q, y, mask, config, dq, mask_out, nullptr);
}

PbacLossTerms PbacLossDrawnMask(core::MatrixView<const float> q, core::MatrixView<const float> y,
                                const BootstrapMaskSource& mask, const PbacLossConfig& config,
                                core::MatrixView<float> dq, core::MatrixView<uint8_t> mask_out,
                                core::ThreadPool& pool) {
  return DrawnMask(q, y, mask, config, dq, mask_out, &pool);
}

void DrawBootstrapMask(const BootstrapMaskSource& source, core::MatrixView<uint8_t> mask) {
  PBAC_CHECK(mask.data != nullptr || mask.size() == 0, "DrawBootstrapMask: null mask");
  for (int64_t k = 0; k < mask.rows; ++k) {
    FillMaskBlockRow(source, k, 0, mask.cols, mask.row(k));
  }
}

}  // namespace pbac::kernels
