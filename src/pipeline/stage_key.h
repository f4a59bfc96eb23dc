// Internal to src/pipeline: the keys of the StageCache (stage_cache.h), built from the
// parameter structs' field lists (src/core/fields.h, stage_fields.h) and the keys of the
// stages a stage reads, so no key names a parameter by hand:
//
//   StageKey("wall masks").input(volume_key()).params(scene.lesions.masks).str()
//     == "[<volume key>] wall masks lumen_threshold_hu=-650 exclude_border_air=1 layers=6 first_connectivity=1"
//
// Text: every input's key in brackets, the stage, then name=value for every field in the
// order of its list; numbers exactly (17 significant digits), enums as their underlying
// value, vectors as (x,y,z), strings quoted, an unset optional as "none", a nested struct
// as {…}. Two parameter sets give the same key only if every keyed field is equal.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <type_traits>

#include <glm/glm.hpp>

#include "src/core/fields.h"

namespace colonray {

namespace stage_key_detail {

template <typename V>
inline constexpr bool is_optional = false;
template <typename V>
inline constexpr bool is_optional<std::optional<V>> = true;

template <typename V>
inline constexpr bool is_glm_vec = false;
template <glm::length_t L, typename T, glm::qualifier Q>
inline constexpr bool is_glm_vec<glm::vec<L, T, Q>> = true;

template <typename V>
inline constexpr bool unsupported = false;

void write_number(std::string& out, double v);
void write_string(std::string& out, std::string_view s);

template <typename V>
void write_value(std::string& out, const V& v);

template <DescribedFields T>
void write_fields(std::string& out, const T& params) {
  static_assert(describes_every_field<T>,
                "a member of this struct is missing from its describe_fields list (src/pipeline/stage_fields.h)");
  bool first = true;
  for_each_field(params, [&](const auto& field, const auto& value) {
    if constexpr (!is_unkeyed_field<std::remove_cvref_t<decltype(field)>>) {
      if (!first) out += ' ';
      first = false;
      out += field.name;
      out += '=';
      write_value(out, value);
    }
  });
}

template <typename V>
void write_value(std::string& out, const V& v) {
  if constexpr (DescribedFields<V>) {
    out += '{';
    write_fields(out, v);
    out += '}';
  } else if constexpr (std::is_same_v<V, bool>) {
    out += v ? '1' : '0';
  } else if constexpr (std::is_enum_v<V>) {
    out += std::to_string(static_cast<long long>(static_cast<std::underlying_type_t<V>>(v)));
  } else if constexpr (std::is_integral_v<V> && std::is_signed_v<V>) {
    out += std::to_string(static_cast<long long>(v));
  } else if constexpr (std::is_integral_v<V>) {
    out += std::to_string(static_cast<unsigned long long>(v));
  } else if constexpr (std::is_floating_point_v<V>) {
    write_number(out, static_cast<double>(v));
  } else if constexpr (is_glm_vec<V>) {
    out += '(';
    for (glm::length_t i = 0; i < V::length(); ++i) {
      if (i > 0) out += ',';
      write_value(out, v[i]);
    }
    out += ')';
  } else if constexpr (is_optional<V>) {
    if (v) {
      write_value(out, *v);
    } else {
      out += "none";
    }
  } else if constexpr (std::is_convertible_v<const V&, std::string_view>) {
    write_string(out, v);
  } else {
    static_assert(unsupported<V>, "no key text for this member type");
  }
}

}  // namespace stage_key_detail

class StageKey {
 public:
  explicit StageKey(std::string_view stage) : stage_(stage) {}

  // The key of a stage this one reads.
  StageKey& input(std::string_view key) {
    inputs_ += '[';
    inputs_ += key;
    inputs_ += "] ";
    return *this;
  }
  // Every keyed field of `params`.
  template <DescribedFields T>
  StageKey& params(const T& params) {
    separate();
    stage_key_detail::write_fields(body_, params);
    return *this;
  }
  // The same, as name={…}: for a stage reading two structs.
  template <DescribedFields T>
  StageKey& params(std::string_view name, const T& params) {
    return value(name, params);
  }
  // One parameter that belongs to no struct the stage reads whole.
  template <typename V>
  StageKey& value(std::string_view name, const V& v) {
    separate();
    body_ += name;
    body_ += '=';
    stage_key_detail::write_value(body_, v);
    return *this;
  }

  std::string str() const { return inputs_ + stage_ + body_; }

 private:
  void separate() { body_ += ' '; }

  std::string stage_;
  std::string inputs_;
  std::string body_;
};

// `params` with the given members set to their defaults: for a stage that reads a struct
// except those members, so changing them keeps its key and its result. Every member not
// named stays in the key, so a member added later is keyed until shown to be unread.
template <typename T, typename... M>
T ignoring(T params, M T::*... members) {
  const T defaults{};
  ((params.*members = defaults.*members), ...);
  return params;
}

}  // namespace colonray
