/// drumcal ensemble STUDY [--out DIR] [--samples N] [--seed S] [--coordinator-only]
/// Runs a UQ study (Sobol indices, Morris screening or propagation) as an ensemble of forward
/// runs, on one process or under mpirun. See uq/ensemble_mpi.hpp and uq/study_spec.hpp.
#include <CLI/CLI.hpp>

#include <cstdlib>
#include <memory>
#include <string>

#include "benchmark_models.hpp"
#include "commands.hpp"
#include "ensemble_mpi.hpp"
#include "forward/drum_model.hpp"
#include "scene/input_error.hpp"
#include "scene/scene_io.hpp"
#include "scene/schema.hpp"

namespace drumcal::app {

namespace {

/// Drum studies: the uncertain parameters are float scene keys, a bounded distribution's support
/// lies inside the key's allowed range, and the fidelity's overrides are valid on the base scene,
/// all checked before a member runs (an unbounded normal or lognormal is not checked: members that
/// draw a value outside the range fail and are journaled as failed).
void validate_drum_study(const uq::StudySpec& spec) {
  for (const auto& p : spec.parameters) {
    const std::string where = input_location(spec.file, p.line, "parameter.key");
    const KeyInfo* k = find_key(p.key);
    if (!k)
      throw InputError(where + ": '" + p.key + "' is not a scene key (did you mean '" +
                       nearest_key(p.key) + "'? 'drumcal keys' lists all)");
    if (k->type != KeyType::kFloat)
      throw InputError(where + ": '" + p.key + "' is a " + k->type_name() +
                       " key; only float scene keys can be uncertain parameters");
    const uq::Distribution& d = p.distribution;
    if (!d.bounded()) continue;
    const double lo = d.kind == uq::DistributionKind::kUniform ? d.p1 : d.p3;
    const double hi = d.kind == uq::DistributionKind::kUniform ? d.p2 : d.p4;
    if (!k->in_range(lo) || !k->in_range(hi))
      throw InputError(input_location(spec.file, p.line, "parameter.lo") + ": the support [" +
                       format_double(lo) + ", " + format_double(hi) + "] of " + d.describe() +
                       " leaves the allowed range of '" + p.key + "' " + k->range_text());
  }
  validate_drum_fidelity(spec.base_scene, spec.overrides, spec.fidelity, spec.file);
}

}  // namespace

void register_ensemble(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "ensemble",
      "Run a UQ study (Sobol indices, Morris screening or uncertainty propagation) as an ensemble\n"
      "of forward runs: 'drumcal ensemble STUDY' on one process, or 'mpirun -np N drumcal ensemble\n"
      "STUDY' on N ranks. Every finished member is journaled in DIR/journal.jsonl; rerunning the\n"
      "same command after a kill resumes where it stopped. Writes DIR/study.json, DIR/members.csv\n"
      "and PNG plots. Examples: experiments/studies/*.toml.");
  auto opt = std::make_shared<uq::EnsembleOptions>();
  auto study = std::make_shared<std::string>();
  auto seed = std::make_shared<long long>(-1);
  auto coordinator_only = std::make_shared<bool>(false);
  cmd->add_option("STUDY", *study, "study specification (TOML)")->required();  // load_study: exit 2
  cmd->add_option("--out", opt->out_dir,
                  "output folder (default: [output].dir of the study, else out/<study-stem>)");
  cmd->add_option("--samples", opt->samples,
                  "override method.samples (sobol: Saltelli rows N; morris: trajectories; "
                  "propagation: members)")
      ->check(CLI::Range(2L, 1L << 30));
  cmd->add_option("--seed", *seed, "override method.seed")->check(CLI::Range(0LL, 1LL << 62));
  cmd->add_flag("--coordinator-only", *coordinator_only,
                "with several ranks, rank 0 only hands out members and journals (default: it also "
                "evaluates members on a second thread)");
  cmd->add_flag("--quiet", opt->quiet, "no progress line and no summary");
  cmd->callback([opt, study, seed, coordinator_only] {
    if (*seed >= 0) opt->seed = static_cast<std::uint64_t>(*seed);
    opt->rank0_evaluates = !*coordinator_only;
    const uq::ModelFactory factory = [](const uq::StudySpec& spec) -> std::unique_ptr<ForwardModel> {
      if (spec.model == uq::ModelKind::kDrum) {
        auto model = make_drum_model(spec.base_scene, spec.overrides);
        validate_drum_study(spec);
        return model;
      }
      return uq::make_analytic_model(spec);
    };
    // The study's input checks once before MPI starts (as run_ensemble's own first step does on
    // every rank): bad input is reported at once, without the MPI start-up. Under mpirun only
    // rank 0 (Open MPI's OMPI_COMM_WORLD_RANK) prints it; the others exit with the same status.
    try {
      const uq::StudySpec spec = uq::load_study(*study);
      const auto model = factory(spec);
      (void)uq::resolve_inputs(spec, model->parameter_keys());
    } catch (const InputError&) {
      const char* rank = std::getenv("OMPI_COMM_WORLD_RANK");
      if (rank && std::string(rank) != "0") throw CLI::RuntimeError(2);
      throw;
    }
    try {
      uq::run_ensemble(*study, *opt, factory);
    } catch (const uq::SilentExit& e) {
      throw CLI::RuntimeError(e.code);
    }
  });
}

}  // namespace drumcal::app
