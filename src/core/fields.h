// A parameter struct's fields, described once, in the spirit of pbrt-v4's
// ParameterDictionary but at compile time: a list of each member's name and member
// pointer, found by argument-dependent lookup as
//
//   constexpr auto describe_fields(std::type_identity<MaskedFilterParams>) {
//     using P = MaskedFilterParams;
//     return std::tuple{Field{"kind", &P::kind}, Field{"width_mm", &P::width_mm}, Field{"sigma_mm", &P::sigma_mm}};
//   }
//
// Whatever needs every field (the pipeline's stage keys, src/pipeline/stage_key.h) walks
// that list instead of naming the members again. A member that cannot change a result (a
// warning callback) is listed as Unkeyed, so the list still names every member.
//
// describes_every_field<T> compares the list's length with the number of members of the
// aggregate T (counted as Boost.PFR does, by the longest brace initializer T accepts): a
// member added to the struct but not to its list stops the build where the list is used,
// and a member added to both reaches every key built from the list.
#pragma once

#include <cstddef>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <utility>

namespace colonray {

template <typename S, typename M>
struct Field {
  std::string_view name;
  M S::*member;
};
template <typename S, typename M>
Field(const char*, M S::*) -> Field<S, M>;

// A member that never changes what is computed from the struct.
template <typename S, typename M>
struct Unkeyed {
  std::string_view name;
  M S::*member;
};
template <typename S, typename M>
Unkeyed(const char*, M S::*) -> Unkeyed<S, M>;

template <typename F>
inline constexpr bool is_unkeyed_field = false;
template <typename S, typename M>
inline constexpr bool is_unkeyed_field<Unkeyed<S, M>> = true;

// A struct with a describe_fields(std::type_identity<T>) returning a tuple of Field and
// Unkeyed.
template <typename T>
concept DescribedFields = requires { std::tuple_size<decltype(describe_fields(std::type_identity<T>{}))>::value; };

template <DescribedFields T>
constexpr auto fields_of() {
  return describe_fields(std::type_identity<T>{});
}

template <DescribedFields T>
inline constexpr std::size_t described_field_count = std::tuple_size_v<decltype(fields_of<T>())>;

// Calls f(field, value.*field.member) for every entry of T's list, in its order
// (`field` is the Field or Unkeyed entry: its name, and its type says which).
template <DescribedFields T, typename F>
constexpr void for_each_field(const T& value, F&& f) {
  std::apply([&](const auto&... field) { (f(field, value.*field.member), ...); }, fields_of<T>());
}
template <DescribedFields T, typename F>
constexpr void for_each_field(T& value, F&& f) {
  std::apply([&](const auto&... field) { (f(field, value.*field.member), ...); }, fields_of<T>());
}

namespace fields_detail {

// Converts to any member type, in unevaluated brace initializers only.
struct AnyMember {
  template <typename U>
  operator U&() const;
};

template <typename T, typename... A>
concept BraceInitializable = requires { T{std::declval<A>()...}; };

template <typename T, typename... A>
constexpr std::size_t count_members() {
  if constexpr (BraceInitializable<T, A..., AnyMember>) {
    return count_members<T, A..., AnyMember>();
  } else {
    return sizeof...(A);
  }
}

}  // namespace fields_detail

// The number of members of the aggregate T (no base classes, no array members).
template <typename T>
  requires std::is_aggregate_v<T>
inline constexpr std::size_t aggregate_field_count = fields_detail::count_members<T>();

template <DescribedFields T>
inline constexpr bool describes_every_field = described_field_count<T> == aggregate_field_count<T>;

}  // namespace colonray
