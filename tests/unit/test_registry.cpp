// The one registry of named choices (common/registry.hpp) and its use by every selectable family
// of the scene: names, aliases stored as the canonical name, and the error listing the names.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "boundary/wall_model.hpp"
#include "closures/drag.hpp"
#include "closures/frictional_viscosity.hpp"
#include "common/input_error.hpp"
#include "common/registry.hpp"
#include "scene/choices.hpp"
#include "scene/scene_io.hpp"
#include "scene/schema.hpp"

namespace drumcal {
namespace {

const std::string kBase = std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/base.toml";

enum class Colour { kRed, kGreen };

TEST(Registry, FindsNamesAndAliasesAndListsTheNamesInTheirOrder) {
  const Registry<Colour> r("colour", {{"red", Colour::kRed, {"rouge"}}, {"green", Colour::kGreen}});
  EXPECT_EQ(r.get("red"), Colour::kRed);
  EXPECT_EQ(r.get("rouge"), Colour::kRed);
  EXPECT_EQ(r.canonical("rouge"), "red");
  EXPECT_EQ(r.get("green"), Colour::kGreen);
  EXPECT_EQ(r.find("blue"), nullptr);
  EXPECT_EQ(r.names(), (std::vector<std::string>{"red", "green"}));
  ASSERT_EQ(r.aliases().size(), 1u);
  EXPECT_EQ(r.aliases()[0].first, "rouge");
  EXPECT_EQ(r.aliases()[0].second, "red");
}

TEST(Registry, UnknownNameListsTheCanonicalNames) {
  const Registry<Colour> r("colour", {{"red", Colour::kRed, {"rouge"}}, {"green", Colour::kGreen}});
  try {
    r.get("blue");
    FAIL() << "no error for an unknown name";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "unknown colour 'blue' (allowed: red, green)");
  }
}

TEST(Registry, ANameListedTwiceIsRefused) {
  using R = Registry<Colour>;
  EXPECT_THROW(R("colour", {{"red", Colour::kRed}, {"red", Colour::kGreen}}), std::logic_error);
  EXPECT_THROW(R("colour", {{"red", Colour::kRed}, {"green", Colour::kGreen, {"red"}}}), std::logic_error);
}

TEST(Registry, ModelFactoriesMakeTheNamedModelAndNameTheValidOnes) {
  EXPECT_EQ(make_drag_model("wen-yu")->name(), "wen_yu");
  EXPECT_EQ(make_wall_model("no-slip", WallParameters{0.63, 2500.0, {}, {}})->name(), "no_slip");
  EXPECT_TRUE(make_wall_model("no_slip", WallParameters{0.63, 2500.0, {}, {}})->imposes_no_slip());
  EXPECT_FALSE(make_wall_model("johnson_jackson", WallParameters{0.63, 2500.0, {}, {}})->imposes_no_slip());
  EXPECT_EQ(make_frictional_viscosity("mu(I)", FrictionalParameters{0.63, {}, {}})->name(), "mu_i");
  try {
    make_drag_model("syamlal");
    FAIL() << "no error for an unknown drag model";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "unknown drag model 'syamlal' (allowed: ergun, gidaspow, wen_yu)");
  }
}

TEST(Registry, EveryEnumKeyOfTheSceneTakesItsNamesFromARegistry) {
  struct Family {
    const char* key;
    std::vector<std::string> names;
  };
  for (const Family& f : {Family{"models.drag.model", drag_models().names()},
                          Family{"models.friction.model", frictional_viscosities().names()},
                          Family{"wall.solids", wall_models().names()},
                          Family{"models.granular_temperature.model", granular_temperature_forms().names()},
                          Family{"models.radial_distribution.model", radial_distributions().names()},
                          Family{"wall.theta_flux", wall_theta_fluxes().names()},
                          Family{"wall.gas", gas_walls().names()},
                          Family{"numerics.mode", run_modes().names()},
                          Family{"numerics.step", step_kinds().names()},
                          Family{"numerics.initial_bed", initial_beds().names()},
                          Family{"numerics.steady_method", steady_methods().names()},
                          Family{"numerics.convection_scheme", convection_schemes().names()}}) {
    const KeyInfo* k = find_key(f.key);
    ASSERT_NE(k, nullptr) << f.key;
    EXPECT_EQ(k->type, KeyType::kEnum) << f.key;
    EXPECT_EQ(k->choices, f.names) << f.key;
  }
  int enum_keys = 0;
  for (const KeyInfo& k : scene_keys()) enum_keys += k.type == KeyType::kEnum ? 1 : 0;
  EXPECT_EQ(enum_keys, 12) << "an enum key without a registry in this list";
}

TEST(Registry, AnAliasInASceneIsStoredAsItsCanonicalName) {
  const Scene s = load_scene(kBase, {"models.friction.model=mu(I)", "wall.solids=no-slip",
                                     "models.drag.model=wen-yu"});
  EXPECT_EQ(s.models.friction.model, "mu_i");
  EXPECT_EQ(s.wall.solids, "no_slip");
  EXPECT_EQ(s.models.drag.model, "wen_yu");
}

TEST(Registry, AOneChoiceKeyIsCheckedAgainstItsOneValue) {
  EXPECT_EQ(load_scene(kBase, {"models.radial_distribution.model=ogawa"}).models.radial_distribution.model,
            "ogawa");
  try {
    load_scene(kBase, {"models.radial_distribution.model=carnahan_starling"});
    FAIL() << "no error for a radial distribution other than ogawa";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'models.radial_distribution.model'"), std::string::npos) << m;
    EXPECT_NE(m.find("unknown name 'carnahan_starling' (allowed: ogawa)"), std::string::npos) << m;
  }
  try {
    load_scene(kBase, {"wall.gas=free_slip"});
    FAIL() << "no error for a gas wall condition other than no_slip";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'wall.gas'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("(allowed: no_slip)"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace drumcal
