#include "forward/forward_model.hpp"

#include <algorithm>
#include <atomic>
#include <exception>
#include <thread>

namespace drumcal {

std::vector<CaseResult> ForwardModel::evaluate(const std::vector<Case>& cases, const Fidelity& f,
                                               int threads) const {
  std::vector<CaseResult> out(cases.size());
  std::atomic<size_t> next{0};
  auto worker = [&] {
    for (size_t i = next++; i < cases.size(); i = next++) {
      try {
        out[i] = evaluate_case(cases[i], f);
      } catch (const std::exception& e) {  // a failed case is a result, never a crash
        out[i].ok = false;
        out[i].reason = std::string("exception: ") + e.what();
      }
      out[i].rpm = cases[i].rpm;
    }
  };
  const int n = std::max(1, std::min<int>(threads, static_cast<int>(cases.size())));
  if (n == 1) {
    worker();
    return out;
  }
  std::vector<std::thread> pool;
  for (int t = 0; t < n; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  return out;
}

}  // namespace drumcal
