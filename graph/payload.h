#pragma once
// Typed, immutable, versioned messages: what travels on an edge of a pipeline.
//
// A port declares the C++ type it carries through a PayloadType (a name for humans and
// error messages, a type_index for checking). A Value is one message: a shared pointer to an
// immutable payload plus its content version. Equal versions mean equal content; that is
// what lets the executor skip a node whose inputs did not change (DESIGN.md "Skipping").
#include <cstdint>
#include <memory>
#include <vector>
#include <string_view>
#include <typeindex>

#include "graph/band.h"

namespace r2m::graph {

struct PayloadType {
  std::string_view name;  // as shown in `r2m nodes` and in error messages
  std::type_index type;
  std::string_view doc;
  // Where the pixel rows of a payload are (one span per array of pixels), for a type that
  // nodes may render by band (see graph/band.h); null for every other type. The payload is
  // not yet published when the framework fills the other processes' rows through them.
  std::vector<RowSpan> (*rows)(const void* payload) = nullptr;
};

// Each payload type is bound to its name once, next to the C++ type, with
// R2M_PAYLOAD_TYPE(Type, "name", "doc") at namespace scope (outside any namespace).
template <class T>
const PayloadType& payload_type();

#define R2M_PAYLOAD_TYPE(CppType, Name, Doc)                                   \
  namespace r2m::graph {                                                       \
  template <>                                                                  \
  inline const PayloadType& payload_type<CppType>() {                          \
    static const PayloadType descriptor{Name, typeid(CppType), Doc};           \
    return descriptor;                                                         \
  }                                                                            \
  }

// R2M_PAYLOAD_TYPE_ROWS(Type, "name", "doc", rows): the same for a type that can be split
// into pixel rows; `rows` is a function `std::vector<RowSpan>(const Type&)`.
#define R2M_PAYLOAD_TYPE_ROWS(CppType, Name, Doc, RowsOf)                                      \
  namespace r2m::graph {                                                                       \
  template <>                                                                                  \
  inline const PayloadType& payload_type<CppType>() {                                          \
    static const PayloadType descriptor{                                                       \
        Name, typeid(CppType), Doc, [](const void* payload) { return RowsOf(*static_cast<const CppType*>(payload)); }}; \
    return descriptor;                                                                         \
  }                                                                                            \
  }

struct Value {
  std::shared_ptr<const void> data;  // null for the empty value (a back-edge's frame-0 initial value)
  const PayloadType* type = nullptr;
  std::uint64_t version = 0;  // 0 only for the empty value

  bool empty() const { return data == nullptr; }

  template <class T>
  std::shared_ptr<const T> as() const {
    if (!data) return nullptr;
    if (type == nullptr || type->type != std::type_index(typeid(T))) return nullptr;
    return std::static_pointer_cast<const T>(data);
  }
};

}  // namespace r2m::graph
