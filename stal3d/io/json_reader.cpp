#include "stal3d/io/json_reader.h"

#include <c10/util/Exception.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <sstream>

namespace stal3d::io {
namespace {

template <typename T>
struct TypeName;
template <>
struct TypeName<bool> { static std::string get() { return "a boolean"; } };
template <>
struct TypeName<int64_t> { static std::string get() { return "an integer"; } };
template <>
struct TypeName<double> { static std::string get() { return "a number"; } };
template <>
struct TypeName<std::string> { static std::string get() { return "a string"; } };
template <typename T>
struct TypeName<std::vector<T>> { static std::string get() { return "an array whose items are " + TypeName<T>::get(); } };

template <typename T>
bool matches(const nlohmann::json& v);
template <>
bool matches<bool>(const nlohmann::json& v) { return v.is_boolean(); }
template <>
bool matches<int64_t>(const nlohmann::json& v) { return v.is_number_integer(); }
template <>
bool matches<double>(const nlohmann::json& v) { return v.is_number(); }
template <>
bool matches<std::string>(const nlohmann::json& v) { return v.is_string(); }

template <typename T>
struct Converter {
  static T convert(const nlohmann::json& v, const std::string& where) {
    TORCH_CHECK(matches<T>(v), where, ": expected ", TypeName<T>::get(), ", got ", v.type_name(), " ", v.dump());
    return v.get<T>();
  }
};

template <typename T>
struct Converter<std::vector<T>> {
  static std::vector<T> convert(const nlohmann::json& v, const std::string& where) {
    TORCH_CHECK(v.is_array(), where, ": expected ", TypeName<std::vector<T>>::get(), ", got ", v.type_name(), " ",
                v.dump());
    std::vector<T> out;
    for (size_t i = 0; i < v.size(); ++i) out.push_back(Converter<T>::convert(v[i], where + "[" + std::to_string(i) + "]"));
    return out;
  }
};

}  // namespace

JsonObject::JsonObject(const nlohmann::json& value, std::string path) : value_(value), path_(std::move(path)) {
  TORCH_CHECK(value_.is_object(), path_, ": expected an object, got ", value_.type_name());
}

bool JsonObject::has(const std::string& key) const { return value_.contains(key); }

std::string JsonObject::where(const std::string& key) const {
  const bool root = !path_.empty() && path_.back() == ':';
  return root ? path_ + " " + key : path_ + "." + key;
}

const nlohmann::json& JsonObject::at(const std::string& key) {
  TORCH_CHECK(value_.contains(key), where(key), ": missing required key");
  read_.insert(key);
  return value_.at(key);
}

template <typename T>
T JsonObject::require(const std::string& key) {
  return Converter<T>::convert(at(key), where(key));
}

template <typename T>
T JsonObject::get(const std::string& key, const T& fallback) {
  if (!value_.contains(key)) return fallback;
  return require<T>(key);
}

double JsonObject::number_in(const std::string& key, double fallback, double lo, double hi) {
  const double v = get<double>(key, fallback);
  TORCH_CHECK(std::isfinite(v) && v >= lo && v <= hi, where(key), ": expected a number in [", lo, ", ", hi,
              "], got ", v);
  return v;
}

int64_t JsonObject::integer_in(const std::string& key, int64_t fallback, int64_t lo, int64_t hi) {
  const int64_t v = get<int64_t>(key, fallback);
  TORCH_CHECK(v >= lo && v <= hi, where(key), ": expected an integer in [", lo, ", ", hi, "], got ", v);
  return v;
}

std::vector<std::string> JsonObject::keys() const {
  std::vector<std::string> out;
  for (const auto& item : value_.items())
    if (item.key().rfind('_', 0) != 0) out.push_back(item.key());
  return out;
}

JsonObject JsonObject::object(const std::string& key) { return JsonObject(at(key), where(key)); }

std::vector<JsonObject> JsonObject::objects(const std::string& key) {
  const nlohmann::json& v = at(key);
  TORCH_CHECK(v.is_array(), where(key), ": expected an array of objects, got ", v.type_name());
  std::vector<JsonObject> out;
  for (size_t i = 0; i < v.size(); ++i) out.emplace_back(v[i], where(key) + "[" + std::to_string(i) + "]");
  return out;
}

void JsonObject::finish() const {
  for (const auto& item : value_.items()) {
    // Keys starting with '_' are comments ("_comment", "_sources").
    if (read_.count(item.key()) || item.key().rfind('_', 0) == 0) continue;
    std::ostringstream known;
    for (const auto& k : read_) known << (known.tellp() > 0 ? ", " : "") << k;
    TORCH_CHECK(false, where(item.key()), ": unknown key (known keys here: ", known.str(), ")");
  }
}

#define STAL3D_JSON_INSTANTIATE(T)                                              \
  template T JsonObject::require<T>(const std::string&);                       \
  template T JsonObject::get<T>(const std::string&, const T&);
STAL3D_JSON_INSTANTIATE(bool)
STAL3D_JSON_INSTANTIATE(int64_t)
STAL3D_JSON_INSTANTIATE(double)
STAL3D_JSON_INSTANTIATE(std::string)
STAL3D_JSON_INSTANTIATE(std::vector<int64_t>)
STAL3D_JSON_INSTANTIATE(std::vector<double>)
STAL3D_JSON_INSTANTIATE(std::vector<std::string>)
STAL3D_JSON_INSTANTIATE(std::vector<std::vector<double>>)
STAL3D_JSON_INSTANTIATE(std::vector<std::vector<int64_t>>)
STAL3D_JSON_INSTANTIATE(std::vector<std::vector<std::vector<double>>>)
#undef STAL3D_JSON_INSTANTIATE

nlohmann::json load_json_file(const std::string& path) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), "cannot open config file '", path, "'");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    TORCH_CHECK(false, path, ": invalid JSON at byte ", e.byte, ": ", e.what());
  } catch (const nlohmann::json::exception& e) {
    // A number beyond double's range ("1e400") is an out_of_range error, not a parse_error.
    TORCH_CHECK(false, path, ": invalid JSON: ", e.what());
  }
}

}  // namespace stal3d::io
