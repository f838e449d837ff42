#include "engine.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <future>
#include <limits>
#include <sstream>

#include "common/input_error.hpp"
#include "common/number_format.hpp"

namespace drumcal::inverse {

namespace {

std::string fmt(double v, int prec = 6) { return format_significant(v, prec); }

/// Linear interpolation of the simulated profile at r (profile sorted by r_over_R). Within
/// kProfileExtrapolation (in r/R) outside the simulated range the nearest end value is used
/// (*extrapolated set): a simulated bed surface slightly below the first target point then costs
/// a finite, continuous misfit instead of a failed evaluation. Further out: NaN.
constexpr double kProfileExtrapolation = 0.1;
/// Where r falls on the sorted profile: sim = (1 - t) p[a] + t p[b] (b = a at an end); false
/// when r is further than kProfileExtrapolation outside the simulated range.
struct ProfileWeights {
  size_t a = 0, b = 0;
  double t = 0;
  bool extrapolated = false;
};
bool profile_weights(const std::vector<ProfileSample>& p, double r, ProfileWeights* w) {
  *w = ProfileWeights{};
  if (p.empty()) return false;
  if (r < p.front().r_over_R - kProfileExtrapolation || r > p.back().r_over_R + kProfileExtrapolation) return false;
  if (r < p.front().r_over_R - 1e-12) {
    w->extrapolated = true;
    return true;
  }
  if (r > p.back().r_over_R + 1e-12) {
    w->extrapolated = true;
    w->a = w->b = p.size() - 1;
    return true;
  }
  if (p.size() == 1) return true;
  auto it = std::lower_bound(p.begin(), p.end(), r,
                             [](const ProfileSample& s, double v) { return s.r_over_R < v; });
  if (it == p.begin()) return true;
  if (it == p.end()) {
    w->a = w->b = p.size() - 1;
    return true;
  }
  w->b = static_cast<size_t>(it - p.begin());
  w->a = w->b - 1;
  w->t = (r - p[w->a].r_over_R) / (p[w->b].r_over_R - p[w->a].r_over_R);
  return true;
}
double interpolate(const std::vector<ProfileSample>& p, double r, bool* extrapolated) {
  ProfileWeights w;
  *extrapolated = false;
  if (!profile_weights(p, r, &w)) return std::numeric_limits<double>::quiet_NaN();
  *extrapolated = w.extrapolated;
  return (1 - w.t) * p[w.a].u_t + w.t * p[w.b].u_t;
}

/// The profile sorted by r_over_R, with the original index of each sample.
std::vector<ProfileSample> sorted_profile(const std::vector<ProfileSample>& p, std::vector<size_t>* order) {
  std::vector<size_t> idx(p.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return p[a].r_over_R < p[b].r_over_R; });
  std::vector<ProfileSample> out;
  for (size_t i : idx) out.push_back(p[i]);
  if (order) *order = idx;
  return out;
}

}  // namespace

struct Engine::CaseEntry {
  std::shared_future<std::shared_ptr<const CaseResult>> result;
  std::vector<double> sub;  ///< scaled values of the unknowns this case depends on
  bool done = false;
  std::shared_ptr<const SolverState> state;
};

Engine::Engine(const ForwardModel& model, Fidelity fidelity, const Targets& targets,
               const FitSpec& spec, const ParameterSpace& space, int threads)
    : model_(model), fidelity_(std::move(fidelity)), space_(space),
      w_angle_(spec.weight_angle), w_profile_(spec.weight_profile),
      w_al_(spec.weight_active_layer), threads_(std::max(1, threads)), warm_starts_(spec.warm_starts),
      exact_(spec.optimizer.derivatives == "exact"),
      start_(std::chrono::steady_clock::now()) {
  const std::string where = input_location(spec.file, 0, "targets.speeds");
  for (double rpm : space_.speeds()) speed_targets_.push_back(&targets.at(rpm, where));
  const auto keys = model_.parameter_keys();
  if (!keys.empty()) {
    for (const auto& p : spec.parameters) {
      if (std::find(keys.begin(), keys.end(), p.key) == keys.end()) {
        std::string list;
        for (const auto& k : keys) list += (list.empty() ? "" : ", ") + k;
        throw InputError(input_location(spec.file, p.line, "parameter.key") + ": '" + p.key +
                         "' is not a parameter of model " + model_.name() + " (allowed: " + list +
                         ")");
      }
    }
  }
  for (size_t s = 0; s < speed_targets_.size(); ++s) {
    const SpeedTarget* st = speed_targets_[s];
    const double rpm = space_.speeds()[s];  // exactly the speed the cases carry
    const std::string tag = "@" + fmt(rpm) + "rpm";
    if (w_angle_ > 0 && std::isfinite(st->angle_deg))
      info_.push_back({"angle" + tag, "angle", rpm, 0, st->angle_deg, st->angle_sigma_deg,
                       w_angle_});
    if (w_profile_ > 0)
      for (const auto& p : st->profile)
        info_.push_back({"profile" + tag + "[r/R=" + fmt(p.r_over_R, 4) + "]", "profile", rpm,
                         p.r_over_R, p.u_t, p.sigma, w_profile_});
    if (w_al_ > 0 && st->active_layer_m) {
      if (!st->active_layer_sigma_m)
        throw InputError(input_location(targets.file, st->line, "active_layer_sigma_m") +
                         ": needed because the fit weights the active layer (" + spec.file +
                         ": weights.active_layer > 0)");
      info_.push_back({"active_layer" + tag, "active_layer", rpm, 0, *st->active_layer_m,
                       *st->active_layer_sigma_m, w_al_});
    }
  }
  if (info_.empty()) {
    // Name what the targets hold at the fitted speeds, so that a speed without an angle (nan)
    // and without a profile is not reported as a matter of weights only.
    std::string held;
    for (size_t s = 0; s < speed_targets_.size(); ++s) {
      const SpeedTarget* st = speed_targets_[s];
      held += (held.empty() ? "" : "; ") + fmt(space_.speeds()[s]) + " rpm: angle " +
              (std::isfinite(st->angle_deg) ? fmt(st->angle_deg) : std::string("nan (none)")) + ", " +
              std::to_string(st->profile.size()) + " profile points" +
              (st->active_layer_m ? ", an active layer" : "");
    }
    throw InputError(input_location(spec.file, 0, "weights") +
                     ": no residuals: the targets have no terms with a positive weight (" + targets.file +
                     " holds " + held + ")");
  }
  if (spec.normalise_groups) {
    // Each group (one kind over all speeds) counts as a whole: w / sqrt(n_group).
    std::map<std::string, int> size;
    for (const auto& ri : info_) ++size[ri.kind];
    for (auto& ri : info_) ri.weight /= std::sqrt(static_cast<double>(size[ri.kind]));
  }
  done_by_speed_.resize(space_.speeds().size());
}

long Engine::points() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<long>(history_.size());
}

std::string Engine::first_fallback_reason() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return first_fallback_reason_;
}

long Engine::failed_points() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return failed_;
}

std::string Engine::observer_error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return observer_error_;
}

std::vector<Engine::EvalPtr> Engine::history() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return history_;
}

Engine::EvalPtr Engine::best() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return best_;
}

double Engine::worst_ok_misfit() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return worst_ok_;
}

double Engine::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

std::shared_ptr<Engine::CaseEntry> Engine::find_warm_start_locked(
    size_t speed, const std::vector<double>& sub) const {
  std::shared_ptr<CaseEntry> best;
  double best_d = std::numeric_limits<double>::infinity();
  for (const auto& e : done_by_speed_[speed]) {
    if (!e->state) continue;
    double d = 0;
    for (size_t i = 0; i < sub.size(); ++i) d += (e->sub[i] - sub[i]) * (e->sub[i] - sub[i]);
    if (d < best_d) {
      best_d = d;
      best = e;
    }
  }
  return best;
}

void Engine::residuals_for(PointEvaluation& pe) const {
  pe.residuals.clear();
  pe.residuals.reserve(info_.size());
  size_t k = 0;
  for (size_t s = 0; s < pe.cases.size(); ++s) {
    auto& c = pe.cases[s];
    const CaseResult& r = *c.result;
    const std::vector<ProfileSample> prof = sorted_profile(r.profile, nullptr);
    for (; k < info_.size() && info_[k].rpm == r.rpm; ++k) {
      const auto& ri = info_[k];
      double sim = 0;
      if (ri.kind == "angle") sim = r.angle_of_repose_deg;
      else if (ri.kind == "active_layer") sim = r.active_layer_thickness_m;
      else {
        bool ex = false;
        sim = interpolate(prof, ri.r_over_R, &ex);
        if (ex) ++c.extrapolated_profile_points;
      }
      if (!std::isfinite(sim)) {
        pe.ok = false;
        if (ri.kind == "profile" && !prof.empty())
          pe.reason = fmt(r.rpm) + " rpm: no simulated profile value at r/R = " +
                      fmt(ri.r_over_R, 4) + " (simulated profile covers [" +
                      fmt(prof.front().r_over_R, 4) + ", " + fmt(prof.back().r_over_R, 4) +
                      "], extrapolated at most 0.1)";
        else
          pe.reason = fmt(r.rpm) + " rpm: simulated " + ri.kind + " is not finite";
        pe.residuals.clear();
        return;
      }
      pe.residuals.push_back(ri.weight * (sim - ri.target) / ri.sigma);
    }
  }
}

// Over 120 lines: the point and case caches, the concurrent solve of the new cases and the residuals share the batch state.
std::vector<Engine::EvalPtr> Engine::evaluate(const std::vector<std::vector<double>>& us,
                                              const std::string& stage, int threads) {
  if (threads <= 0) threads = threads_;
  const size_t ns = space_.speeds().size();
  std::vector<EvalPtr> out(us.size());
  // Points new to this call: their case entries (speed order) and the first index asking.
  struct Pending {
    size_t first;
    std::vector<std::shared_ptr<CaseEntry>> entries;
    std::vector<bool> warm;
  };
  std::map<std::vector<double>, Pending> pending;
  std::vector<Case> to_run;
  std::vector<std::promise<std::shared_ptr<const CaseResult>>> promises;
  std::vector<std::shared_ptr<CaseEntry>> run_entries;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (size_t i = 0; i < us.size(); ++i) {
      if (us[i].size() != space_.size())
        throw std::invalid_argument("Engine::evaluate: point of wrong dimension");
      auto pc = point_cache_.find(us[i]);
      if (pc != point_cache_.end()) {
        out[i] = pc->second;
        ++point_hits_;
        continue;
      }
      if (pending.count(us[i])) {
        ++point_hits_;
        continue;
      }
      Pending p;
      p.first = i;
      for (size_t s = 0; s < ns; ++s) {
        const double rpm = space_.speeds()[s];
        auto key = std::make_pair(rpm, space_.point_for_speed(us[i], rpm));
        auto it = case_cache_.find(key);
        if (it != case_cache_.end()) {
          ++case_hits_;
          p.entries.push_back(it->second);
          p.warm.push_back(false);
          continue;
        }
        auto e = std::make_shared<CaseEntry>();
        for (size_t j : space_.indices_for_speed(s)) e->sub.push_back(us[i][j]);
        Case c;
        c.rpm = rpm;
        c.parameters = key.second;
        if (exact_)
          for (const auto& kv : c.parameters) c.derivative_keys.push_back(kv.first);
        if (warm_starts_)
          if (auto ws = find_warm_start_locked(s, e->sub)) c.warm_start = ws->state;
        p.warm.push_back(c.warm_start != nullptr);
        promises.emplace_back();
        e->result = promises.back().get_future().share();
        case_cache_.emplace(std::move(key), e);
        to_run.push_back(std::move(c));
        run_entries.push_back(e);
        p.entries.push_back(e);
      }
      pending.emplace(us[i], std::move(p));
    }
  }

  // Solve the new cases concurrently (ForwardModel::evaluate turns exceptions into ok = false).
  if (!to_run.empty()) {
    std::vector<CaseResult> results;
    try {
      results = model_.evaluate(to_run, fidelity_, threads);
    } catch (const std::exception& e) {  // e.g. thread creation failure: never leave waiters
      results.assign(to_run.size(), CaseResult{});
      for (size_t k = 0; k < to_run.size(); ++k) {
        results[k].rpm = to_run[k].rpm;
        results[k].reason = std::string("evaluation batch failed: ") + e.what();
      }
    }
    case_solves_ += static_cast<long>(to_run.size());
    std::lock_guard<std::mutex> lock(mutex_);
    for (size_t k = 0; k < to_run.size(); ++k) {
      auto& e = run_entries[k];
      e->state = results[k].state;
      e->done = true;
      for (size_t s = 0; s < ns; ++s)
        if (space_.speeds()[s] == to_run[k].rpm) done_by_speed_[s].push_back(e);
      promises[k].set_value(std::make_shared<const CaseResult>(std::move(results[k])));
    }
  }

  // Assemble the new points (waiting for cases other threads have in flight).
  for (auto& [u, p] : pending) {
    auto pe = std::make_shared<PointEvaluation>();
    pe->stage = stage;
    pe->u = u;
    pe->x = space_.to_physical(u);
    pe->ok = true;
    for (size_t s = 0; s < ns; ++s) {
      CaseOutcome c;
      c.result = p.entries[s]->result.get();
      c.warm_started = p.warm[s];
      const CaseResult& r = *c.result;
      if (!r.ok && pe->ok) {
        pe->ok = false;
        pe->reason = fmt(r.rpm) + " rpm: " + (r.reason.empty() ? "failed (no reason given)" : r.reason);
      }
      pe->cases.push_back(std::move(c));
    }
    if (pe->ok) residuals_for(*pe);
    if (pe->ok) {
      double m = 0;
      for (double r : pe->residuals) m += r * r;
      pe->misfit = 0.5 * m;
      if (!std::isfinite(pe->misfit)) {
        pe->ok = false;
        pe->reason = "misfit is not finite";
      }
    }
    if (!pe->ok) {
      pe->residuals.clear();
      pe->misfit = std::numeric_limits<double>::infinity();
    }
    EvalPtr done;
    long n_points = 0, n_failed = 0;
    double best_m = std::numeric_limits<double>::infinity();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = point_cache_.find(u);
      if (it != point_cache_.end()) {
        done = it->second;  // another thread finished the same point meanwhile
      } else {
        pe->index = static_cast<long>(history_.size());
        pe->time_s = elapsed_s();
        done = pe;
        point_cache_.emplace(u, done);
        history_.push_back(done);
        if (observer_) {
          try {
            observer_(*done);
          } catch (const std::exception& e) {
            observer_ = nullptr;  // e.g. the disk filled up: the fit matters more than its log
            observer_error_ = e.what();
          }
        }
        if (done->ok) {
          if (!best_ || done->misfit < best_->misfit) best_ = done;
          worst_ok_ = std::max(worst_ok_, done->misfit);
        } else {
          ++failed_;
        }
      }
      n_points = static_cast<long>(history_.size());
      n_failed = failed_;
      if (best_) best_m = best_->misfit;
    }
    for (size_t i = 0; i < us.size(); ++i)
      if (!out[i] && us[i] == u) out[i] = done;
    if (progress_) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "best misfit %.5g, failed %ld, solves %ld", best_m, n_failed,
                    case_solves_.load());
      progress_->update(static_cast<double>(n_points), buf);
    }
  }
  return out;
}

Engine::EvalPtr Engine::evaluate(const std::vector<double>& u, const std::string& stage,
                                 int threads) {
  return evaluate(std::vector<std::vector<double>>{u}, stage, threads).front();
}

bool Engine::exact_jacobian(const PointEvaluation& pe, Eigen::MatrixXd* J, std::string* why) const {
  const size_t n = space_.size();
  *J = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(info_.size()), static_cast<Eigen::Index>(n));
  size_t k = 0;
  for (size_t s = 0; s < pe.cases.size(); ++s) {
    const CaseResult& r = *pe.cases[s].result;
    const OutputDerivatives& d = r.derivatives;
    if (!d.ok) {
      *why = fmt(r.rpm) + " rpm: " + (d.reason.empty() ? "the model gave no derivatives" : d.reason);
      return false;
    }
    // Column of each unknown of this speed in the case's derivatives.
    std::vector<std::pair<size_t, size_t>> cols;  // (unknown j, key index in d.keys)
    for (size_t j : space_.indices_for_speed(s)) {
      const auto it = std::find(d.keys.begin(), d.keys.end(), space_[j].key);
      if (it == d.keys.end()) {
        *why = fmt(r.rpm) + " rpm: no derivative for " + space_[j].key;
        return false;
      }
      cols.emplace_back(j, static_cast<size_t>(it - d.keys.begin()));
    }
    std::vector<size_t> order;
    const std::vector<ProfileSample> prof = sorted_profile(r.profile, &order);
    for (; k < info_.size() && info_[k].rpm == r.rpm; ++k) {
      const ResidualInfo& ri = info_[k];
      for (const auto& [j, q] : cols) {
        double dsim = 0;
        if (ri.kind == "angle") {
          dsim = d.angle_of_repose_deg[q];
        } else if (ri.kind == "active_layer") {
          dsim = d.active_layer_thickness_m[q];
        } else {
          ProfileWeights w;
          if (!profile_weights(prof, ri.r_over_R, &w)) {
            *why = fmt(r.rpm) + " rpm: no simulated profile at r/R = " + fmt(ri.r_over_R, 4);
            return false;
          }
          dsim = (1 - w.t) * d.profile[order[w.a]][q] + w.t * d.profile[order[w.b]][q];
        }
        if (!std::isfinite(dsim)) {
          *why = fmt(r.rpm) + " rpm: d " + ri.name + " / d " + space_[j].key + " is not available (" +
                 (q < d.key_status.size() ? d.key_status[q] : std::string("no status")) + ")";
          return false;
        }
        (*J)(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(j)) +=
            ri.weight / ri.sigma * dsim * space_[j].dx_du(pe.u[j]);
      }
    }
  }
  return true;
}

Engine::Jacobian Engine::jacobian(const std::vector<double>& u, double h, const std::string& stage,
                                  int threads) {
  if (!exact_) return central_jacobian(u, h, stage, threads);
  const EvalPtr c = evaluate(u, stage, threads);
  Jacobian jac;
  if (!c->ok) {
    jac.reason = "centre point failed: " + c->reason;
    return jac;
  }
  std::string why;
  if (exact_jacobian(*c, &jac.J, &why)) {
    ++exact_jacobians_;
    jac.ok = true;
    jac.method = "exact";
    jac.r = Eigen::Map<const Eigen::VectorXd>(c->residuals.data(), static_cast<Eigen::Index>(c->residuals.size()));
    return jac;
  }
  ++fallback_jacobians_;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (first_fallback_reason_.empty()) first_fallback_reason_ = why;
  }
  jac = central_jacobian(u, h, stage + " (central: exact derivatives not available)", threads);
  jac.fallback_reason = why;
  return jac;
}

Engine::Jacobian Engine::central_jacobian(const std::vector<double>& u, double h, const std::string& stage,
                                          int threads) {
  const size_t n = u.size();
  std::vector<std::vector<double>> pts;
  pts.push_back(u);
  std::vector<double> up(n), dn(n);
  for (size_t j = 0; j < n; ++j) {
    up[j] = std::min(u[j] + h, 1.0);
    dn[j] = std::max(u[j] - h, 0.0);
    auto p = u;
    p[j] = up[j];
    pts.push_back(p);
    p[j] = dn[j];
    pts.push_back(p);
  }
  const auto ev = evaluate(pts, stage, threads);
  Jacobian jac;
  jac.method = "central differences";
  const auto& c = ev[0];
  if (!c->ok) {
    jac.reason = "centre point failed: " + c->reason;
    return jac;
  }
  const Eigen::Index m = static_cast<Eigen::Index>(c->residuals.size());
  jac.r = Eigen::Map<const Eigen::VectorXd>(c->residuals.data(), m);
  jac.J = Eigen::MatrixXd::Zero(m, static_cast<Eigen::Index>(n));
  for (size_t j = 0; j < n; ++j) {
    const auto& a = ev[1 + 2 * j];
    const auto& b = ev[2 + 2 * j];
    const double ua = up[j], ub = dn[j];
    const double* ra = nullptr;
    const double* rb = nullptr;
    double xa = ua, xb = ub;
    if (a->ok && ua > u[j]) ra = a->residuals.data();
    if (b->ok && ub < u[j]) rb = b->residuals.data();
    // One side missing (at a bound or failed): use the centre instead (first order).
    if (!ra) {
      ra = c->residuals.data();
      xa = u[j];
    }
    if (!rb) {
      rb = c->residuals.data();
      xb = u[j];
    }
    if (xa - xb <= 0) {
      ++jac.failed_columns;
      jac.failed_column_index.push_back(static_cast<int>(j));
      jac.failed_column_reason.push_back(!a->ok ? a->reason : b->reason);
      continue;
    }
    if (xa == u[j] || xb == u[j]) ++jac.one_sided_columns;
    for (Eigen::Index i = 0; i < m; ++i) jac.J(i, static_cast<Eigen::Index>(j)) = (ra[i] - rb[i]) / (xa - xb);
  }
  jac.ok = true;
  return jac;
}

}  // namespace drumcal::inverse
