#include "estimation/markov.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include "common/error.h"

namespace hrc::estimation {

ConditionalMarkov::ConditionalMarkov(int num_skts, int num_classes, double smoothing)
    : num_skts_(num_skts), num_classes_(num_classes), smoothing_(smoothing) {
  check_sizes();
  const size_t k = static_cast<size_t>(num_skts_);
  counts_.assign((k + 1) * k * static_cast<size_t>(num_classes_) * k, 0.0);
}

ConditionalMarkov::ConditionalMarkov(int num_skts, int num_classes,
                                     std::vector<double> counts, double smoothing)
    : num_skts_(num_skts),
      num_classes_(num_classes),
      smoothing_(smoothing),
      counts_(std::move(counts)) {
  check_sizes();
  const size_t k = static_cast<size_t>(num_skts_);
  const size_t expected = (k + 1) * k * static_cast<size_t>(num_classes_) * k;
  if (counts_.size() != expected) {
    throw ModelError("ConditionalMarkov: counts has " + std::to_string(counts_.size()) +
                     " entries, expected (K+1)*K*C*K = " + std::to_string(expected) +
                     " for K = " + std::to_string(num_skts_) +
                     ", C = " + std::to_string(num_classes_));
  }
  for (size_t i = 0; i < counts_.size(); ++i) {
    if (!std::isfinite(counts_[i]) || counts_[i] < 0.0) {
      throw ModelError("ConditionalMarkov: counts entry " + std::to_string(i) + " is " +
                       std::to_string(counts_[i]) + "; counts must be finite and >= 0");
    }
  }
  for (int p = 0; p <= num_skts_; ++p) {
    for (int c = 0; c < num_skts_; ++c) {
      for (int cls = 0; cls < num_classes_; ++cls) {
        if (counts_[index(p, c, cls, c)] != 0.0) {
          throw ModelError("ConditionalMarkov: counts[" + std::to_string(p) + ", " +
                           std::to_string(c) + ", " + std::to_string(cls) + ", " +
                           std::to_string(c) +
                           "] is a self-transition; the chain never stays in an SKT, "
                           "merge repeated accesses when counting");
        }
      }
    }
  }
}

void ConditionalMarkov::check_sizes() const {
  if (num_skts_ < 2) {
    throw ModelError("ConditionalMarkov: num_skts is " + std::to_string(num_skts_) +
                     "; a task process needs at least 2 SKTs");
  }
  if (num_classes_ < 1) {
    throw ModelError("ConditionalMarkov: num_classes is " + std::to_string(num_classes_) +
                     "; pass at least 1 work-time class");
  }
  if (!std::isfinite(smoothing_) || smoothing_ < 0.0) {
    throw ModelError("ConditionalMarkov: smoothing is " + std::to_string(smoothing_) +
                     "; pass a finite pseudo-count >= 0");
  }
}

size_t ConditionalMarkov::index(int prev_slot, int cur, int cls, int next) const {
  const size_t k = static_cast<size_t>(num_skts_);
  const size_t c = static_cast<size_t>(num_classes_);
  return ((static_cast<size_t>(prev_slot) * k + static_cast<size_t>(cur)) * c +
          static_cast<size_t>(cls)) *
             k +
         static_cast<size_t>(next);
}

int ConditionalMarkov::prev_slot(int prev, const char* what) const {
  if (prev == -1 || prev == num_skts_) return num_skts_;
  if (prev < 0 || prev > num_skts_) {
    throw InputError(std::string("ConditionalMarkov::") + what + ": previous SKT " +
                     std::to_string(prev) + " is outside [0, " + std::to_string(num_skts_) +
                     "); pass -1 for none");
  }
  return prev;
}

void ConditionalMarkov::check_cur(int cur, const char* what) const {
  if (cur < 0 || cur >= num_skts_) {
    throw InputError(std::string("ConditionalMarkov::") + what + ": SKT " +
                     std::to_string(cur) + " is outside [0, " + std::to_string(num_skts_) +
                     ")");
  }
}

void ConditionalMarkov::check_cls(int cls, const char* what) const {
  if (cls < 0 || cls >= num_classes_) {
    throw InputError(std::string("ConditionalMarkov::") + what + ": work-time class " +
                     std::to_string(cls) + " is outside [0, " +
                     std::to_string(num_classes_) + ")");
  }
}

void ConditionalMarkov::add(int prev, int cur, int cls, int next) {
  const int p = prev_slot(prev, "add");
  check_cur(cur, "add");
  check_cls(cls, "add");
  check_cur(next, "add");
  if (next == cur || p == cur) {
    throw InputError("ConditionalMarkov::add: transition (" + std::to_string(prev) + ", " +
                     std::to_string(cur) + ") -> " + std::to_string(next) +
                     " repeats an SKT; consecutive accesses of one SKT are one access");
  }
  counts_[index(p, cur, cls, next)] += 1.0;
}

// paper 000 §III.C: human error (work time under the threshold) means no transition.
void ConditionalMarkov::fit(const std::vector<std::vector<std::pair<int, int>>>& sequences) {
  std::vector<std::vector<std::pair<int, int>>> chains;
  chains.reserve(sequences.size());
  for (size_t s = 0; s < sequences.size(); ++s) {
    std::vector<std::pair<int, int>> chain;
    for (size_t a = 0; a < sequences[s].size(); ++a) {
      const auto [skt, cls] = sequences[s][a];
      if (skt < 0 || skt >= num_skts_ || cls < 0 || cls >= num_classes_) {
        throw InputError("ConditionalMarkov::fit: sequence " + std::to_string(s) +
                         " access " + std::to_string(a) + " is (SKT " +
                         std::to_string(skt) + ", class " + std::to_string(cls) +
                         "); SKTs are in [0, " + std::to_string(num_skts_) +
                         ") and classes in [0, " + std::to_string(num_classes_) + ")");
      }
      if (cls == 0) continue;
      if (!chain.empty() && chain.back().first == skt) {
        chain.back().second = std::max(chain.back().second, cls);
      } else {
        chain.emplace_back(skt, cls);
      }
    }
    chains.push_back(std::move(chain));
  }
  std::fill(counts_.begin(), counts_.end(), 0.0);
  for (const auto& chain : chains) {
    for (size_t i = 0; i + 1 < chain.size(); ++i) {
      const int prev = i == 0 ? -1 : chain[i - 1].first;
      add(prev, chain[i].first, chain[i].second, chain[i + 1].first);
    }
  }
}

double ConditionalMarkov::count(int prev, int cur, int cls, int next) const {
  const int p = prev_slot(prev, "count");
  check_cur(cur, "count");
  check_cls(cls, "count");
  check_cur(next, "count");
  return counts_[index(p, cur, cls, next)];
}

// paper 000 §III.C: the transition probability is conditioned on the work situation
// (current and previous SKT, work-time class); unseen contexts back off to coarser ones.
Eigen::VectorXd ConditionalMarkov::next_distribution(int cur, int prev, int cls) const {
  const int p = prev_slot(prev, "next_distribution");
  check_cur(cur, "next_distribution");
  check_cls(cls, "next_distribution");
  const int k = num_skts_;
  Eigen::VectorXd n = Eigen::VectorXd::Zero(k);
  auto accumulate = [&](int slot, int c) {
    for (int j = 0; j < k; ++j) n[j] += counts_[index(slot, cur, c, j)];
  };
  accumulate(p, cls);
  if (n.sum() == 0.0) {
    for (int slot = 0; slot <= k; ++slot) accumulate(slot, cls);
  }
  if (n.sum() == 0.0) {
    for (int slot = 0; slot <= k; ++slot) {
      for (int c = 0; c < num_classes_; ++c) accumulate(slot, c);
    }
  }
  Eigen::VectorXd out(k);
  const double total = n.sum();
  if (total == 0.0) {
    out.setConstant(1.0 / (k - 1));
  } else {
    const double denom = total + smoothing_ * (k - 1);
    for (int j = 0; j < k; ++j) out[j] = (n[j] + smoothing_) / denom;
  }
  out[cur] = 0.0;
  return out;
}

std::string ConditionalMarkov::to_string() const {
  std::ostringstream s;
  s << "ConditionalMarkov(num_skts=" << num_skts_ << ", num_classes=" << num_classes_
    << ", smoothing=" << smoothing_
    << ", transitions=" << std::accumulate(counts_.begin(), counts_.end(), 0.0) << ")";
  return s.str();
}

}  // namespace hrc::estimation
