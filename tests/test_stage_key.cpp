#include "src/pipeline/stage_key.h"

#include <cmath>
#include <cstddef>
#include <functional>
#include <optional>
#include <set>
#include <string>
#include <type_traits>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/pipeline/stage_fields.h"

namespace colonray {

// Two versions of one parameter struct, the second with one more member: the key code
// below is the same for both, and only the field list knows the new member.
struct ParamsBefore {
  int size_vox = 5;
  double sigma_mm = 1.0;
};
constexpr auto describe_fields(std::type_identity<ParamsBefore>) {
  using P = ParamsBefore;
  return std::tuple{Field{"size_vox", &P::size_vox}, Field{"sigma_mm", &P::sigma_mm}};
}
struct ParamsAfter {
  int size_vox = 5;
  double sigma_mm = 1.0;
  bool clamp = false;
};
constexpr auto describe_fields(std::type_identity<ParamsAfter>) {
  using P = ParamsAfter;
  return std::tuple{Field{"size_vox", &P::size_vox}, Field{"sigma_mm", &P::sigma_mm}, Field{"clamp", &P::clamp}};
}
// The new member added to the struct and not to its list.
struct ParamsForgotten {
  int size_vox = 5;
  double sigma_mm = 1.0;
  bool clamp = false;
};
constexpr auto describe_fields(std::type_identity<ParamsForgotten>) {
  using P = ParamsForgotten;
  return std::tuple{Field{"size_vox", &P::size_vox}, Field{"sigma_mm", &P::sigma_mm}};
}

namespace {

template <typename T>
std::string key_of(const T& params) {
  return StageKey("stage").params(params).str();
}

TEST(StageKey, AFieldAddedToTheStructAndItsListChangesTheKeyWithoutTouchingTheKeyCode) {
  static_assert(aggregate_field_count<ParamsBefore> == 2 && aggregate_field_count<ParamsAfter> == 3);
  static_assert(describes_every_field<ParamsBefore> && describes_every_field<ParamsAfter>);
  // A member missing from the list: the key code refuses the struct at compile time
  // (write_fields static_asserts describes_every_field).
  static_assert(!describes_every_field<ParamsForgotten>);

  ParamsAfter off, on;
  on.clamp = true;
  EXPECT_NE(key_of(off), key_of(on)) << key_of(off);
  EXPECT_EQ(key_of(ParamsBefore{}), "stage size_vox=5 sigma_mm=1");
  EXPECT_EQ(key_of(off), "stage size_vox=5 sigma_mm=1 clamp=0");
}

TEST(StageKey, InputsAreBracketedAndValuesExact) {
  EXPECT_EQ(StageKey("b").input("a x=1").input("c").value("iso", -650.0f).str(), "[a x=1] [c] b iso=-650");
  EXPECT_NE(StageKey("b").input("a").str(), StageKey("b").input("a ").str());
  // 17 significant digits: neighbouring doubles differ.
  const double x = 0.1;
  EXPECT_NE(StageKey("s").value("v", x).str(), StageKey("s").value("v", std::nextafter(x, 1.0)).str());
  EXPECT_EQ(StageKey("s").value("v", std::optional<double>()).str(), "s v=none");
  EXPECT_EQ(StageKey("s").value("v", glm::dvec3(1.0, -2.0, 0.5)).str(), "s v=(1,-2,0.5)");
  EXPECT_EQ(StageKey("s").value("v", std::string("a b\"c")).str(), "s v=\"a b\\\"c\"");
  EXPECT_EQ(StageKey("s").params("p", ParamsBefore{}).str(), "s p={size_vox=5 sigma_mm=1}");
}

TEST(StageKey, IgnoringKeepsTheKeyOfTheNamedMembersOnly) {
  ParamsAfter a, b;
  b.clamp = true;
  EXPECT_EQ(key_of(ignoring(a, &ParamsAfter::clamp)), key_of(ignoring(b, &ParamsAfter::clamp)));
  b.size_vox = 7;
  EXPECT_NE(key_of(ignoring(a, &ParamsAfter::clamp)), key_of(ignoring(b, &ParamsAfter::clamp)));
}

// --- every parameter struct a stage key is built from -----------------------------------

template <typename V>
V changed_value(const V& v) {
  if constexpr (std::is_same_v<V, bool>) {
    return !v;
  } else if constexpr (std::is_enum_v<V>) {
    return static_cast<V>(static_cast<std::underlying_type_t<V>>(v) + 1);
  } else if constexpr (std::is_arithmetic_v<V>) {
    return static_cast<V>(v + 1);
  } else if constexpr (stage_key_detail::is_glm_vec<V>) {
    V w = v;
    w[0] += 1;
    return w;
  } else if constexpr (stage_key_detail::is_optional<V>) {
    return v ? V() : V(typename V::value_type{});
  } else if constexpr (std::is_same_v<V, std::string>) {
    return v + "x";
  } else {
    return V();  // an Unkeyed callback: another (empty) one
  }
}

// Calls check(copy, name, keyed) for each copy of `base` with one leaf field changed
// (nested described structs field by field).
template <typename T, typename Check>
void for_each_single_change(const T& base, const Check& check) {
  std::apply(
      [&](const auto&... field) {
        (
            [&] {
              using FieldType = std::remove_cvref_t<decltype(field)>;
              using V = std::remove_cvref_t<decltype(base.*field.member)>;
              constexpr bool keyed = !is_unkeyed_field<FieldType>;
              if constexpr (DescribedFields<V>) {
                for_each_single_change(base.*field.member, [&](const V& inner, const std::string& name, bool k) {
                  T copy = base;
                  copy.*field.member = inner;
                  check(copy, concat(field.name, ".", name), keyed && k);
                });
              } else {
                T copy = base;
                copy.*field.member = changed_value(base.*field.member);
                check(copy, std::string(field.name), keyed);
              }
            }(),
            ...);
      },
      fields_of<T>());
}

template <typename T>
class StageKeyFields : public ::testing::Test {};

using KeyedParams =
    ::testing::Types<PhantomParams, AnisotropicDiffusionParams, VolumeReadOptions, ImplicitOptions,
                     MeshCurvatureOptions, VolumetricCurvatureOptions, WallMaskParams, MaskedFilterParams,
                     PhysicalClusterParams, GaussianSplatParams, ContrastSplatParams, DilationParams,
                     DisplacementParams, ElevationParams, CandidateParams, LumenMaskOptions, CenterlineOptions,
                     AoParams, WallThicknessParams>;
TYPED_TEST_SUITE(StageKeyFields, KeyedParams);

TYPED_TEST(StageKeyFields, TheListNamesEveryMemberOnce) {
  using T = TypeParam;
  static_assert(describes_every_field<T>, "the field list misses a member");
  // As many entries as members, each a different member: together, every member.
  const T value{};
  std::set<std::ptrdiff_t> offsets;
  std::set<std::string_view> names;
  std::apply(
      [&](const auto&... field) {
        ((offsets.insert(reinterpret_cast<const char*>(&(value.*field.member)) -
                         reinterpret_cast<const char*>(&value)),
          names.insert(field.name)),
         ...);
      },
      fields_of<T>());
  EXPECT_EQ(offsets.size(), aggregate_field_count<T>) << "two entries name one member";
  EXPECT_EQ(names.size(), aggregate_field_count<T>) << "two entries share a name";
}

TYPED_TEST(StageKeyFields, EveryKeyedFieldChangesTheKey) {
  using T = TypeParam;
  const T base{};
  const std::string base_key = key_of(base);
  int changes = 0;
  for_each_single_change(base, [&](const T& copy, const std::string& name, bool keyed) {
    ++changes;
    if (keyed) {
      EXPECT_NE(key_of(copy), base_key) << name << " does not reach the key " << base_key;
    } else {
      EXPECT_EQ(key_of(copy), base_key) << name << " is unkeyed but changes the key";
    }
  });
  EXPECT_GE(changes, static_cast<int>(aggregate_field_count<T>));
}

}  // namespace
}  // namespace colonray
