/// drumcal ensemble STUDY [--out DIR] [--samples N] [--seed S] [--coordinator-only]
/// Runs a UQ study (Sobol indices, Morris screening or propagation) as an ensemble of forward
/// runs, on one process or under mpirun. See uq/ensemble_mpi.hpp and uq/study_spec.hpp.
#include <CLI/CLI.hpp>

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "benchmark_models.hpp"
#include "commands.hpp"
#include "ensemble_mpi.hpp"
#include "parameter_key.hpp"
#include "forward/drum_model.hpp"
#include "common/input_error.hpp"
#include "scene/scene_io.hpp"
#include "scene/schema.hpp"

namespace drumcal::app {

namespace {

/// Drum studies: the uncertain parameters are float scene keys, a bounded distribution's support
/// lies inside the key's allowed range, and the fidelity's overrides are valid on the base scene,
/// all checked before a member runs (an unbounded normal or lognormal is not checked: members that
/// draw a value outside the range fail and are journaled as failed).
void validate_drum_study(const uq::StudySpec& spec) {
  // Every speed is a valid operation.rpm (each case sets it), checked before a member runs.
  const KeyInfo* rpm_key = find_key("operation.rpm");
  for (size_t i = 0; i < spec.speeds_rpm.size(); ++i)
    if (!rpm_key->in_range(spec.speeds_rpm[i]))
      throw InputError(input_location(spec.file, spec.speeds_rpm_line,
                                      "outputs.speeds_rpm[" + std::to_string(i) + "]") +
                       ": " + format_double(spec.speeds_rpm[i]) + " rpm is outside the allowed range of "
                       "'operation.rpm' " + rpm_key->range_text());
  // An override the cases would replace is an error, not a silent no-op: operation.rpm is set
  // by each case's speed, an uncertain parameter by the member's value.
  auto check_override = [&](const std::string& key, const std::string& where) {
    if (key == "operation.rpm")
      throw InputError(input_location(spec.file, 0, where) + ": 'operation.rpm' would be ignored: each "
                       "case runs at its speed of outputs.speeds_rpm");
    for (const auto& p : spec.parameters)
      if (p.key == key)
        throw InputError(input_location(spec.file, 0, where) + ": '" + key + "' would be ignored: it is "
                         "an uncertain parameter (line " + std::to_string(p.line) + "), whose value replaces it");
  };
  for (const auto& [k, v] : spec.overrides) check_override(k, "model.overrides");
  for (const auto& [k, v] : spec.fidelity.overrides) check_override(k, "fidelity.overrides");
  for (const auto& p : spec.parameters) {
    const std::string where = input_location(spec.file, p.line, "parameter.key");
    const KeyInfo& k = float_parameter_key(p.key, where, "be uncertain parameters");
    const uq::Distribution& d = p.distribution;
    if (!d.bounded()) continue;
    const double lo = d.kind == uq::DistributionKind::kUniform ? d.p1 : d.p3;
    const double hi = d.kind == uq::DistributionKind::kUniform ? d.p2 : d.p4;
    if (!k.in_range(lo) || !k.in_range(hi))
      throw InputError(input_location(spec.file, p.line, "parameter.lo") + ": the support [" +
                       format_double(lo) + ", " + format_double(hi) + "] of " + d.describe() +
                       " leaves the allowed range of '" + p.key + "' " + k.range_text());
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
      uq::StudySpec spec = uq::load_study(*study);
      if (opt->samples > 0) spec.samples = opt->samples;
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
    // A study whose every member failed has no result: exit 3 like a failed run (rank 0, which
    // wrote study.json; the output folder is resolved as run_ensemble does).
    const char* rank = std::getenv("OMPI_COMM_WORLD_RANK");
    if (rank && std::string(rank) != "0") return;
    const uq::StudySpec spec = uq::load_study(*study);
    const std::string dir = !opt->out_dir.empty() ? opt->out_dir
                            : !spec.out_dir.empty() ? spec.out_dir
                                                    : (std::filesystem::path("out") /
                                                       std::filesystem::path(*study).stem()).string();
    std::ifstream in(std::filesystem::path(dir) / "study.json");
    nlohmann::json j;
    try {
      in >> j;
    } catch (const std::exception&) {
      return;
    }
    const long done = j["members"].value("done", 0L), failed = j["members"].value("failed", 0L);
    if (done > 0 && failed == done) {
      std::string reason;
      const nlohmann::json* f = j.contains("failures") ? &j["failures"] : nullptr;
      if (f && f->contains("reasons") && (*f)["reasons"].is_array() && !(*f)["reasons"].empty())
        reason = "most common: " + (*f)["reasons"][0].value("reason", std::string());
      std::cerr << "drumcal: error: every member of the study failed (" << failed << " of " << done
                << "); see " << (std::filesystem::path(dir) / "members.csv").string()
                << (reason.empty() ? "" : " (" + reason + ")") << "\n";
      throw CLI::RuntimeError(3);
    }
  });
}

}  // namespace drumcal::app
