/// drumcal ensemble STUDY [--out DIR] [--samples N] [--seed S] [--coordinator-only]
/// Runs a UQ study (Sobol indices, Morris screening or propagation) as an ensemble of forward
/// runs, on one process or under mpirun. See uq/ensemble_mpi.hpp and uq/study_spec.hpp.
#include <CLI/CLI.hpp>

#include <memory>
#include <string>

#include "benchmark_models.hpp"
#include "commands.hpp"
#include "ensemble_mpi.hpp"
#include "forward/drum_model.hpp"

namespace drumcal::app {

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
  cmd->add_option("STUDY", *study, "study specification (TOML)")->required()->check(CLI::ExistingFile);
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
      if (spec.model == uq::ModelKind::kDrum) return make_drum_model(spec.base_scene, spec.overrides);
      return uq::make_analytic_model(spec);
    };
    try {
      uq::run_ensemble(*study, *opt, factory);
    } catch (const uq::SilentExit& e) {
      throw CLI::RuntimeError(e.code);
    }
  });
}

}  // namespace drumcal::app
