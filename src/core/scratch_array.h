// Stack storage for up to N objects that are constructed only when written.
//
// A std::array of a type with default member initialisers (Ray, LightSample) is
// initialised in full on every call: for a block's 128 shadow-ray slots that is 8 KB
// of stores per 4 x 4 pixels, a measurable part of a shaded frame (bench_render), while
// the block writes only the slots it uses. T must be trivially copyable and trivially
// destructible; read only what was emplaced.
#pragma once

#include <cstddef>
#include <new>
#include <type_traits>

namespace colonray {

template <typename T, std::size_t N>
class ScratchArray {
  static_assert(std::is_trivially_copyable_v<T> && std::is_trivially_destructible_v<T>,
                "ScratchArray holds trivially copyable, trivially destructible objects");

 public:
  T& emplace(std::size_t i, const T& value) { return *::new (static_cast<void*>(bytes_ + i * sizeof(T))) T(value); }
  T* data() { return std::launder(reinterpret_cast<T*>(bytes_)); }
  const T* data() const { return std::launder(reinterpret_cast<const T*>(bytes_)); }
  T& operator[](std::size_t i) { return data()[i]; }
  const T& operator[](std::size_t i) const { return data()[i]; }
  static constexpr std::size_t size() { return N; }

 private:
  alignas(T) std::byte bytes_[N * sizeof(T)];
};

}  // namespace colonray
