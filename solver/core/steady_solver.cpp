#include "core/steady_solver.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>

#include <kinsol/kinsol.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_spgmr.h>

#include "common/progress.hpp"
#include "scene/choices.hpp"

namespace drumcal {

namespace {

/// Packing of the map's state into one scaled vector, so that KINSOL's max-norm test
/// (numerics.steady_tol) reads as: alpha_s / alpha_max, velocities / (omega R), p / (rho_s g D),
/// Theta / (omega R)^2, face fluxes / (omega R A_f).
class StateMap {
 public:
  explicit StateMap(const TwoFluidSolver& s) : mesh_(s.mesh()) {
    const Scene& sc = s.scene();
    n_ = mesh_.num_cells();
    nf_ = mesh_.num_faces();
    amax_ = sc.particles.alpha_max;
    su_ = std::max(std::abs(s.wall_speed()), 1e-2);
    sp_ = sc.particles.density_kgm3 * amax_ * kGravity * 2.0 * mesh_.radius();
    sth_ = su_ * su_;
    // Solids-fraction weights, fixed for the solve (taken from the starting field): velocities,
    // Theta and fluxes of near-empty freeboard cells carry no mass and decide nothing, and their
    // flicker must not dominate the norm Anderson minimises or the stopping test.
    const double floor = 1e-3;
    w_.resize(n_);
    for (int c = 0; c < n_; ++c)
      w_[c] = std::clamp(s.field().alpha_s[c] / (0.5 * amax_), floor, 1.0);
    face_len_.resize(nf_);
    for (int fi = 0; fi < nf_; ++fi) {
      const Face& fc = mesh_.face(fi);
      const double wf = fc.neighbour < 0 ? w_[fc.owner] : std::min(w_[fc.owner], w_[fc.neighbour]);
      face_len_[fi] = std::max(fc.length, 1e-30) / wf;  // flux scale su * A_f / w_f
    }
  }
  long size() const { return 7L * n_ + 2L * nf_; }

  void pack(const TwoFluidSolver& s, double* x) const {
    const FlowField& f = s.field();
    for (int c = 0; c < n_; ++c) {
      x[c] = f.alpha_s[c] / amax_;
      const double w = w_[c];
      x[n_ + c] = w * f.us_x[c] / su_;
      x[2 * n_ + c] = w * f.us_y[c] / su_;
      x[3 * n_ + c] = w * f.ug_x[c] / su_;
      x[4 * n_ + c] = w * f.ug_y[c] / su_;
      x[5 * n_ + c] = f.p[c] / sp_;
      x[6 * n_ + c] = w * f.theta[c] / sth_;
    }
    const auto& ps = s.solids_flux();
    const auto& pg = s.gas_flux();
    for (int fi = 0; fi < nf_; ++fi) {
      x[7 * n_ + fi] = ps[fi] / (su_ * face_len_[fi]);
      x[7 * n_ + nf_ + fi] = pg[fi] / (su_ * face_len_[fi]);
    }
  }

  /// Sets the solver's state from x, alpha_s projected into [0, alpha_max (1 - 1e-6)] with the
  /// solids volume kept (see the header).
  void unpack(const double* x, TwoFluidSolver& s, double theta_min) const {
    FlowField& f = s.field();
    const double hi = amax_ * (1.0 - 1e-6);
    double v_in = 0.0, v_out = 0.0, room_up = 0.0, room_down = 0.0;
    for (int c = 0; c < n_; ++c) {
      const double a = x[c] * amax_;
      const double ap = std::clamp(a, 0.0, hi);
      const double V = mesh_.area(c);
      v_in += a * V;
      v_out += ap * V;
      f.alpha_s[c] = ap;
      room_up += (hi - ap) * ap * V;
      room_down += ap * ap * V;
    }
    const double dv = v_in - v_out;  // volume the projection removed (> 0) or added (< 0)
    if (dv > 0 && room_up > 0) {
      for (int c = 0; c < n_; ++c) f.alpha_s[c] += dv * (hi - f.alpha_s[c]) * f.alpha_s[c] / room_up;
    } else if (dv < 0 && room_down > 0) {
      for (int c = 0; c < n_; ++c) f.alpha_s[c] += dv * f.alpha_s[c] * f.alpha_s[c] / room_down;
    }
    for (int c = 0; c < n_; ++c) {
      const double w = w_[c];
      f.us_x[c] = x[n_ + c] * su_ / w;
      f.us_y[c] = x[2 * n_ + c] * su_ / w;
      f.ug_x[c] = x[3 * n_ + c] * su_ / w;
      f.ug_y[c] = x[4 * n_ + c] * su_ / w;
      f.p[c] = x[5 * n_ + c] * sp_;
      f.theta[c] = std::max(x[6 * n_ + c] * sth_ / w, theta_min);
    }
    std::vector<double> ps(nf_), pg(nf_);
    for (int fi = 0; fi < nf_; ++fi) {
      ps[fi] = x[7 * n_ + fi] * su_ * face_len_[fi];
      pg[fi] = x[7 * n_ + nf_ + fi] * su_ * face_len_[fi];
    }
    s.set_fluxes(ps, pg);
  }

  /// Which block an index of the vector belongs to (for the report).
  const char* block_name(long i) const {
    static const char* names[] = {"alpha_s", "u_s,x", "u_s,y", "u_g,x", "u_g,y", "p", "Theta"};
    if (i < 7L * n_) return names[i / n_];
    return i < 7L * n_ + nf_ ? "solids face flux" : "gas face flux";
  }
  long cells() const { return n_; }
  int cell_of(long i) const { return i < 7L * n_ ? static_cast<int>(i % n_) : -1; }

 private:
  const DrumMesh& mesh_;
  int n_ = 0, nf_ = 0;
  double amax_ = 0.6, su_ = 1.0, sp_ = 1.0, sth_ = 1.0;
  std::vector<double> face_len_;  ///< flux scale per face [m2/s] / su
  std::vector<double> w_;         ///< solids-fraction weight per cell
};

struct MapContext {
  TwoFluidSolver* solver = nullptr;
  const StateMap* map = nullptr;
  double dt = 1e-3;
  double theta_min = 1e-8;
  bool newton = false;  ///< the function KINSOL sees is x - G(x) (Newton) or G(x) (fixed point)
  SteadyReport* report = nullptr;
  ProgressLine* progress = nullptr;
  int max_evaluations = 0;
  std::vector<double> x_in, best_g;  ///< scratch; G(x) of the best iterate so far
  double best_residual = std::numeric_limits<double>::infinity();
  double best_at_window_start = std::numeric_limits<double>::infinity();
  long window_start = 0;
  bool converged = false;  ///< max |G(x) - x| <= tol reached at some evaluation
  double tol = 1e-4;
  std::string failure;
};

/// One step of the map, retried in 2, 4, ..., 16 sub-steps if the full step is rejected (the
/// map then stays the same function of x wherever the full step succeeds).
bool advance_map(TwoFluidSolver& s, double dt, std::string& why) {
  for (int sub = 1; sub <= 16; sub *= 2) {
    bool ok = true;
    const FlowField f0 = s.field();
    const auto ps0 = s.solids_flux(), pg0 = s.gas_flux();
    for (int k = 0; k < sub && ok; ++k) {
      const double t0 = s.time();
      const StepReport r = s.advance(dt / sub);
      if (!r.ok || s.time() == t0) {
        ok = false;
        why = !r.ok ? r.reason
                    : "the step's outer iterations diverge (relative change " + std::to_string(r.change) + " of " +
                          r.worst_quantity + " in cell " + std::to_string(r.worst_cell) + ")";
      }
    }
    if (ok) return true;
    s.field() = f0;
    s.set_fluxes(ps0, pg0);
  }
  return false;
}

constexpr int kStallWindow = 150;

int map_function(N_Vector xv, N_Vector fv, void* user) {
  auto* ctx = static_cast<MapContext*>(user);
  const double* x = N_VGetArrayPointer(xv);
  double* out = N_VGetArrayPointer(fv);
  const long m = ctx->map->size();
  TwoFluidSolver& s = *ctx->solver;
  if (ctx->report->map_evaluations >= ctx->max_evaluations) {
    ctx->failure = "numerics.max_steady_iterations map evaluations reached";
    return -1;
  }
  ctx->map->unpack(x, s, ctx->theta_min);
  ctx->map->pack(s, ctx->x_in.data());  // the projected x the map really starts from
  std::string why;
  ++ctx->report->map_evaluations;
  if (!advance_map(s, ctx->dt, why)) {
    ctx->failure = "a pseudo-time step failed at every sub-step: " + why;
    return ctx->newton ? 1 : -1;  // Newton: recoverable (the line search shortens the step)
  }
  ctx->map->pack(s, out);
  double r = 0.0;
  long worst = 0;
  for (long i = 0; i < m; ++i) {
    const double d = std::abs(out[i] - ctx->x_in[i]);
    if (d > r) {
      r = d;
      worst = i;
    }
  }
  ctx->report->residual_history.push_back(r);
  if (r <= ctx->tol) {
    // Converged on the map's own residual. KINSOL's fixed-point test measures the accelerated
    // update (which Anderson can shrink while G(x) - x stagnates: a false convergence seen at
    // 10 mm with residual 2e-3 against a tolerance of 1e-4), so the test is made here and KINSOL
    // is stopped with a non-recoverable return, reported as success below.
    ctx->converged = true;
    ctx->best_residual = r;
    ctx->best_g.assign(out, out + m);
    return -1;
  }
  if (r < ctx->best_residual) {
    ctx->best_residual = r;
    ctx->best_g.assign(out, out + m);
  }
  // Stall detection: no halving of the best residual within kStallWindow map evaluations means no steady
  // state within reach (oscillating surface, slumping) or a map too noisy for the method.
  if (ctx->report->map_evaluations - ctx->window_start >= kStallWindow) {
    if (ctx->best_residual > 0.5 * ctx->best_at_window_start) {
      char buf[240];
      std::snprintf(buf, sizeof buf,
                    "stalled: the best residual %.3g did not halve within %d map evaluations (largest change: %s, "
                    "cell %d)",
                    ctx->best_residual, kStallWindow, ctx->map->block_name(worst), ctx->map->cell_of(worst));
      ctx->failure = buf;
      return -1;
    }
    ctx->best_at_window_start = ctx->best_residual;
    ctx->window_start = ctx->report->map_evaluations;
  }
  if (ctx->newton)
    for (long i = 0; i < m; ++i) out[i] = ctx->x_in[i] - out[i];
  if (ctx->progress) {
    char buf[120];
    std::snprintf(buf, sizeof buf, "residual %.3g (best %.3g)", r, ctx->best_residual);
    ctx->progress->update(static_cast<double>(ctx->report->map_evaluations), buf);
  }
  static const bool debug = std::getenv("DRUMCAL_DEBUG_STEADY") != nullptr;
  if (debug) {
    std::fprintf(stderr, "steady eval %ld residual %.4e worst %s cell %d | blocks", ctx->report->map_evaluations, r,
                 ctx->map->block_name(worst), ctx->map->cell_of(worst));
    const long n = ctx->map->cells(), nf = (m - 7 * n) / 2;
    const long starts[] = {0, n, 2 * n, 3 * n, 4 * n, 5 * n, 6 * n, 7 * n, 7 * n + nf, m};
    for (int b = 0; b < 9; ++b) {
      double mb = 0;
      for (long i = starts[b]; i < starts[b + 1]; ++i) mb = std::max(mb, std::abs(out[i] - ctx->x_in[i]));
      std::fprintf(stderr, " %.2e", mb);
    }
    // the five cells with the largest weighted solids-velocity change, with their alpha_s
    std::vector<std::pair<double, int>> du;
    for (long c = 0; c < n; ++c)
      du.push_back({std::max(std::abs(out[n + c] - ctx->x_in[n + c]), std::abs(out[2 * n + c] - ctx->x_in[2 * n + c])),
                    static_cast<int>(c)});
    std::partial_sort(du.begin(), du.begin() + 5, du.end(), std::greater<>());
    std::fprintf(stderr, " | du_s");
    for (int k = 0; k < 5; ++k)
      std::fprintf(stderr, " c%d(ring %d, a %.2f) %.2e", du[k].second, s.mesh().ring_of(du[k].second),
                   s.field().alpha_s[du[k].second], du[k].first);
    std::fprintf(stderr, "\n");
  }
  return 0;
}

}  // namespace

SteadyReport solve_steady(TwoFluidSolver& solver, bool warm, bool progress) {
  const Scene& sc = solver.scene();
  const auto& num = sc.numerics;
  SteadyReport rep;
  rep.method = num.steady_method;
  const double dt = num.steady_pseudo_dt_s > 0 ? num.steady_pseudo_dt_s : num.dt_s;
  const double period = std::abs(sc.operation.rpm) > 0 ? 60.0 / std::abs(sc.operation.rpm) : 1.0;
  ProgressLine line("drumcal steady", num.max_steady_iterations, "maps", 2.0);
  line.set_enabled(progress);

  // Cold start: plain pseudo-time steps (the transient run itself) until the bed has lifted,
  // before the acceleration extrapolates from the iterates.
  if (!warm) {
    // (at the transient step numerics.dt_s: the spin-up needs no smooth map)
    const long nspin = std::lround(num.steady_spinup_revolutions * period / num.dt_s);
    std::string why;
    for (long k = 0; k < nspin; ++k) {
      if (!advance_map(solver, num.dt_s, why)) {
        rep.reason = "spin-up step " + std::to_string(k) + " failed: " + why;
        return rep;
      }
      ++rep.map_evaluations;
      line.update(static_cast<double>(rep.map_evaluations), "spin-up");
    }
    rep.spinup_steps = nspin;
  }

  StateMap map(solver);
  const double beta_transient = num.stress_stabilisation;
  solver.set_stress_stabilisation(num.steady_stress_stabilisation);
  const long m = map.size();
  // SUNDIALS 6.4: SUNContext_Create(NULL, ...) (no MPI communicator, no SUNErrCode).
  SUNContext raw_ctx = nullptr;
  if (SUNContext_Create(nullptr, &raw_ctx) != 0) {
    rep.reason = "SUNContext_Create failed";
    return rep;
  }
  N_Vector x = N_VNew_Serial(m, raw_ctx), scale = N_VNew_Serial(m, raw_ctx);
  map.pack(solver, N_VGetArrayPointer(x));
  N_VConst(1.0, scale);

  MapContext ctx;
  ctx.solver = &solver;
  ctx.map = &map;
  ctx.dt = dt;
  ctx.theta_min = num.regularisation.theta_min_m2s2;
  ctx.newton = steady_methods().get(num.steady_method) == SteadyMethod::kNewtonKrylov;
  ctx.report = &rep;
  ctx.progress = &line;
  ctx.max_evaluations = num.max_steady_iterations + static_cast<int>(rep.spinup_steps);
  ctx.x_in.resize(m);
  ctx.tol = num.steady_tol;
  ctx.window_start = rep.map_evaluations;

  void* kmem = KINCreate(raw_ctx);
  SUNLinearSolver ls = nullptr;
  int flag = 0;
  if (!ctx.newton) {
    KINSetMAA(kmem, num.steady_anderson_depth);  // before KINInit: sizes the Anderson workspace
    if (num.steady_anderson_damping < 1.0) KINSetDampingAA(kmem, num.steady_anderson_damping);
  }
  flag = KINInit(kmem, map_function, x);
  KINSetUserData(kmem, &ctx);
  // Newton: KINSOL's function norm is max |x - G(x)|, the map's own residual. Fixed point: KINSOL
  // tests the accelerated update instead, which Anderson can shrink below steady_tol while
  // G(x) - x is still above it (full packed drum, 10 mm: update < 1e-6 at residual 6.9e-6); its
  // tolerance is set far below so that map_function's test on G(x) - x decides.
  KINSetFuncNormTol(kmem, ctx.newton ? num.steady_tol : 1e-3 * num.steady_tol);
  KINSetScaledStepTol(kmem, 1e-3 * num.steady_tol);
  KINSetNumMaxIters(kmem, num.max_steady_iterations);
  KINSetErrHandlerFn(kmem, [](int, const char*, const char*, char*, void*) {}, nullptr);  // reported below
  if (ctx.newton) {
    // GMRES without a preconditioner: F = x - G(x) is already the step-preconditioned residual.
    ls = SUNLinSol_SPGMR(x, SUN_PREC_NONE, 30, raw_ctx);
    KINSetLinearSolver(kmem, ls, nullptr);
    KINSetMaxSetupCalls(kmem, 1);
    flag = KINSol(kmem, x, KIN_LINESEARCH, scale, scale);
  } else {
    flag = KINSol(kmem, x, KIN_FP, scale, scale);
  }
  long nni = 0;
  KINGetNumNonlinSolvIters(kmem, &nni);
  rep.iterations = nni;
  rep.converged = ctx.converged;
  rep.residual = ctx.best_residual;
  if (rep.converged)
    rep.reason = "max |G(x) - x| <= numerics.steady_tol";
  else if (!ctx.failure.empty())
    rep.reason = ctx.failure;
  else if (flag >= 0)
    rep.reason = std::string("KINSOL stopped (") + KINGetReturnFlagName(flag) +
                 ") on its own step test with the map's residual still above numerics.steady_tol";
  else
    rep.reason = std::string("KINSOL ") + KINGetReturnFlagName(flag);
  if (!ctx.best_g.empty()) map.unpack(ctx.best_g.data(), solver, ctx.theta_min);
  solver.set_stress_stabilisation(beta_transient);
  line.finish(rep.converged ? "converged" : "not converged");
  void* km = kmem;
  KINFree(&km);
  if (ls) SUNLinSolFree(ls);
  N_VDestroy(x);
  N_VDestroy(scale);
  SUNContext_Free(&raw_ctx);
  return rep;
}

}  // namespace drumcal
