#pragma once
/// \file choices.hpp
/// The scene's named choices that are not model families, one Registry each (the model families,
/// drag, frictional viscosity and wall, have theirs beside their models). The scene keeps the
/// canonical name as read; the solver resolves each name to its enumerator once, when it is
/// built from the scene, and never compares names in a time step.
#include "common/registry.hpp"

namespace drumcal {

/// models.granular_temperature.model: Eq. 13 transported, or the algebraic local balance.
enum class GranularTemperatureForm { kAlgebraic, kTransport };
/// numerics.convection_scheme: first-order upwind or limited linear upwind.
enum class ConvectionScheme { kUpwind, kLinearUpwind };
/// numerics.mode.
enum class RunMode { kSteady, kTransient };
/// numerics.step: the segregated Picard step or the coupled Newton step (solver/coupled/).
enum class StepKind { kSegregated, kCoupled };
/// numerics.initial_bed.
enum class InitialBed { kUniform, kLithostatic };
/// numerics.steady_method.
enum class SteadyMethod { kAnderson, kNewtonKrylov };
/// wall.theta_flux: granular-energy flux at the wall.
enum class WallThetaFlux { kJohnsonJackson, kZero };
/// models.radial_distribution.model: one model (Eq. 18); the key is kept, checked against it,
/// so that resolved scenes, which list every key, load.
enum class RadialDistribution { kOgawa };
/// wall.gas: one condition; kept and checked like models.radial_distribution.model.
enum class GasWall { kNoSlip };

const Registry<GranularTemperatureForm>& granular_temperature_forms();
const Registry<ConvectionScheme>& convection_schemes();
const Registry<RunMode>& run_modes();
const Registry<StepKind>& step_kinds();
const Registry<InitialBed>& initial_beds();
const Registry<SteadyMethod>& steady_methods();
const Registry<WallThetaFlux>& wall_theta_fluxes();
const Registry<RadialDistribution>& radial_distributions();
const Registry<GasWall>& gas_walls();

}  // namespace drumcal
