#include "kernels/ref/pbac_loss_ref.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/error.h"

namespace pbac::kernels::ref {

PbacLossTerms PbacLoss(std::span<const double> q, std::span<const double> y,
                       std::span<const uint8_t> mask, int64_t num_critics, int64_t batch,
                       const PbacLossConfig& config, std::span<double> dq) {
  const int64_t K = num_critics;
  const int64_t B = batch;
  const size_t n = static_cast<size_t>(K * B);
  PBAC_CHECK(K >= 2 && B >= 1, "ref::PbacLoss: K = {}, B = {}", K, B);
  PBAC_CHECK(q.size() == n && y.size() == n && mask.size() == n && dq.size() == n,
             "ref::PbacLoss: sizes {} {} {} {}, expected {}", q.size(), y.size(), mask.size(),
             dq.size(), n);
  auto at = [B](int64_t k, int64_t b) { return static_cast<size_t>(k * B + b); };
  auto m = [&](int64_t k, int64_t b) { return mask[at(k, b)] != 0 ? 1.0 : 0.0; };
  const double kd = static_cast<double>(K);
  const double bd = static_cast<double>(B);

  // Step 2: prior mean, unmasked. Step 3: masked ensemble variance.
  std::vector<double> ybar(static_cast<size_t>(B), 0.0);
  std::vector<double> mean_mq(static_cast<size_t>(B), 0.0);
  std::vector<double> var(static_cast<size_t>(B), 0.0);
  std::vector<double> sig2(static_cast<size_t>(B), 0.0);
  std::vector<double> log_sig2(static_cast<size_t>(B), 0.0);
  PbacLossTerms terms;
  for (int64_t b = 0; b < B; ++b) {
    double sy = 0.0;
    double smq = 0.0;
    for (int64_t k = 0; k < K; ++k) {
      sy += y[at(k, b)];
      smq += m(k, b) * q[at(k, b)];
    }
    ybar[b] = sy / kd;
    mean_mq[b] = smq / kd;
    double ss = 0.0;
    for (int64_t k = 0; k < K; ++k) {
      const double d = m(k, b) * q[at(k, b)] - mean_mq[b];
      ss += d * d;
    }
    var[b] = ss / (kd - 1.0);
    sig2[b] = std::max(var[b], config.variance_clamp);
    log_sig2[b] = std::log(sig2[b]);
    if (var[b] < config.variance_clamp) ++terms.num_clamped;
  }

  // Step 4: the three terms, as the spec's table writes them.
  double emp = 0.0;
  for (int64_t k = 0; k < K; ++k) {
    for (int64_t b = 0; b < B; ++b) {
      const double e = q[at(k, b)] - y[at(k, b)];
      emp += m(k, b) * e * e;
    }
  }
  terms.emp = emp / (kd * bd);

  double kl = 0.0;
  for (int64_t b = 0; b < B; ++b) {
    double prior = 0.0;
    for (int64_t k = 0; k < K; ++k) {
      const double r = q[at(k, b)] - ybar[b];
      prior += m(k, b) * r * r;
    }
    kl += -0.5 * log_sig2[b] + (1.0 / (2.0 * config.prior_variance)) * (prior / kd);
  }
  terms.kl_term = kl / bd;

  double sum_log = 0.0;
  for (int64_t b = 0; b < B; ++b) sum_log += log_sig2[b];
  terms.var_offset = -config.gamma * config.gamma * sum_log / bd;
  // The enabled terms only; the reported terms are the values above either way.
  terms.loss = terms.emp;
  if (config.kl_term) terms.loss += terms.kl_term;
  if (config.var_offset) terms.loss += terms.var_offset;

  // Gradient (kernels.md), one term at a time: the M_b dependence of v_b drops out, and
  // d log σ²_b / dq_kb = (1/σ²_b)·(2/(K−1))·(m q − M_b)·m where v_b >= c, else 0.
  for (int64_t k = 0; k < K; ++k) {
    for (int64_t b = 0; b < B; ++b) {
      const double mk = m(k, b);
      const double qv = q[at(k, b)];
      const double dlog = var[b] >= config.variance_clamp
                              ? (1.0 / sig2[b]) * (2.0 / (kd - 1.0)) * (mk * qv - mean_mq[b]) * mk
                              : 0.0;
      const double g_emp = (2.0 / (kd * bd)) * mk * (qv - y[at(k, b)]);
      const double g_kl = -0.5 * dlog / bd +
                          (1.0 / (config.prior_variance * kd * bd)) * mk * (qv - ybar[b]);
      const double g_var = -config.gamma * config.gamma * dlog / bd;
      double g = g_emp;
      if (config.kl_term) g += g_kl;
      if (config.var_offset) g += g_var;
      dq[at(k, b)] = g;
    }
  }
  return terms;
}

void DrawBootstrapMask(const BootstrapMaskSource& source, int64_t num_critics, int64_t batch,
                       std::span<uint8_t> mask) {
  PBAC_CHECK(mask.size() == static_cast<size_t>(num_critics * batch),
             "ref::DrawBootstrapMask: size {}, expected {}", mask.size(), num_critics * batch);
  for (int64_t k = 0; k < num_critics; ++k) {
    for (int64_t b = 0; b < batch; ++b) {
      const auto words = core::RandomBlock(
          source.key, {source.update_index, static_cast<uint64_t>(k), static_cast<uint64_t>(b / 4), 0});
      const double u = core::BitsToUnitDouble(words[static_cast<size_t>(b % 4)]);
      mask[static_cast<size_t>(k * batch + b)] = u >= source.rate ? 1 : 0;
    }
  }
}

}  // namespace pbac::kernels::ref
