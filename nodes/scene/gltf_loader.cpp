// glTF 2.0 meshes, materials, node animations, skins, morph targets, punctual lights and cameras
// (tinygltf) into the scene model; the format's coverage is in nodes/scene/README.md "glTF".
//
// A user's export must either load as it looks in a viewer or say what it lacks: every
// extension the file requires and this reader lacks is an error naming it, every problem of
// the file is collected into one error, and every feature read as something less (an ignored
// extension, an orthographic camera, a clamping sampler) is a warning naming the file and the
// object.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <set>

#include <fmt/format.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtx/matrix_decompose.hpp>
#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

#include "nodes/scene/gltf_accessors.h"
#include "nodes/scene/gltf_materials.h"
#include "nodes/scene/loader_internal.h"
#include "nodes/scene/material_checks.h"

namespace r2m::scene::loading {

namespace fs = std::filesystem;

namespace {

// Extensions this reader implements; a file may require these.
const std::set<std::string>& supported_extensions() {
  static const std::set<std::string> names = {"KHR_lights_punctual",       "KHR_materials_emissive_strength",
                                              "KHR_materials_ior",         "KHR_materials_transmission",
                                              "KHR_materials_volume",      "KHR_mesh_quantization",
                                              "KHR_texture_transform"};
  return names;
}

// Lumens per watt: glTF lights are photometric (candela, lux), the renderer's radiometric
// (W/sr, W/m^2). 683 lm/W is the photometric definition, and the factor Blender's exporter
// multiplies by, so a Blender light of P watts comes back as P / (4 pi) W/sr.
constexpr float kLumensPerWatt = 683.0f;

// The file's top-level JSON, read before tinygltf: an extension such as Draco changes what
// the accessors mean, and tinygltf would fail on them with a message that does not name it.
nlohmann::json read_json(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SceneError(path.string(), 0, 0, "cannot open glTF file");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::string text = bytes;
  if (bytes.size() >= 20 && bytes.compare(0, 4, "glTF") == 0) {
    std::uint32_t length = 0, type = 0;
    std::memcpy(&length, bytes.data() + 12, 4);
    std::memcpy(&type, bytes.data() + 16, 4);
    if (type != 0x4E4F534Au || 20 + static_cast<std::size_t>(length) > bytes.size())
      throw SceneError(path.string(), 0, 0, "binary glTF without a JSON chunk");
    text = bytes.substr(20, length);
  }
  nlohmann::json json = nlohmann::json::parse(text, nullptr, false);
  if (json.is_discarded()) throw SceneError(path.string(), 0, 0, "cannot load glTF: the JSON does not parse");
  return json;
}

std::vector<std::string> string_list(const nlohmann::json& json, const char* key) {
  std::vector<std::string> names;
  if (auto it = json.find(key); it != json.end() && it->is_array())
    for (const auto& entry : *it)
      if (entry.is_string()) names.push_back(entry.get<std::string>());
  return names;
}

std::string join(const std::vector<std::string>& items, const char* separator = ", ") {
  std::string text;
  for (const std::string& item : items) text += (text.empty() ? "" : separator) + item;
  return text;
}

std::string quoted_list(const std::set<std::string>& items) {
  std::vector<std::string> quoted;
  for (const std::string& item : items) quoted.push_back("'" + item + "'");
  return join(quoted);
}

KeyInterpolation interpolation_of(const std::string& mode, const std::string& what) {
  if (mode == "STEP") return KeyInterpolation::step;
  if (mode == "CUBICSPLINE") return KeyInterpolation::cubic_spline;
  if (mode.empty() || mode == "LINEAR") return KeyInterpolation::linear;
  throw GltfProblem{fmt::format("{}: unknown interpolation '{}' (LINEAR, STEP, CUBICSPLINE)", what, mode)};
}

// The reader of one file: holds the model, the problems and the warnings found so far.
class GltfReader {
 public:
  GltfReader(Context& ctx, const fs::path& path, const MeshAssignment& assignment, const GltfOptions& options)
      : ctx_(ctx), path_(path), file_(path.string()), assignment_(assignment), options_(options) {}

  GltfResult read();

 private:
  struct MaterialUse {
    std::uint32_t material = 0;
    int texcoord = 0;                    // the TEXCOORD_n set the base colour texture reads
    glm::mat3 uv_transform{1.0f};        // KHR_texture_transform, in glTF's UV space
  };

  void check_extensions();
  void load_model();
  void read_materials();
  Material convert_material(const tinygltf::Material& source, std::size_t index, const std::string& label, int texture);
  void read_animations();
  void read_node_tracks();
  std::vector<TransformTrack> chain_of(int node);
  void read_mesh_node(int node_index, GltfResult& result);
  void read_primitive(const tinygltf::Mesh& mesh, std::size_t primitive_index, const std::string& label,
                      Object& object, std::optional<MorphTargets>& morph, std::optional<Skin>& skin,
                      const tinygltf::Skin* gltf_skin);
  void read_light(int node_index, GltfResult& result);
  void read_camera(int node_index, GltfResult& result);

  std::string node_label(int node) const {
    const tinygltf::Node& n = model_.nodes[static_cast<std::size_t>(node)];
    return n.name.empty() ? fmt::format("node {}", node) : fmt::format("node '{}'", n.name);
  }
  void problem(const std::string& message) { problems_.push_back(message); }
  void warning(const std::string& message) { warn(ctx_, fmt::format("{}: {}", file_, message)); }
  // Features read as less than they are, gathered per kind so a large file gives one line each.
  void ignored(const std::string& feature, const std::string& where) { ignored_[feature].insert(where); }
  TimeWrap wrap() const { return options_.wrap.value_or(TimeWrap::clamp); }

  Context& ctx_;
  fs::path path_;
  std::string file_;
  const MeshAssignment& assignment_;
  GltfOptions options_;
  tinygltf::Model model_;
  nlohmann::json json_;
  std::vector<std::string> problems_;
  std::map<std::string, std::set<std::string>> ignored_;
  std::vector<MaterialUse> materials_;
  std::vector<TransformTrack> node_tracks_;
  std::map<int, WeightTrack> weight_tracks_;  // by node
  std::set<int> weights_used_;                 // nodes whose weight track drives morph targets
  std::vector<int> parent_;
  std::optional<TimeRange> clip_;             // every animation's keys
};

void GltfReader::check_extensions() {
  const std::vector<std::string> required = string_list(json_, "extensionsRequired");
  std::set<std::string> lacking;
  for (const std::string& name : required)
    if (!supported_extensions().count(name)) lacking.insert(name);
  if (!lacking.empty())
    throw SceneError(file_, 0, 0,
                     fmt::format("requires {} {}, which this loader lacks (it reads {})",
                                 lacking.size() == 1 ? "extension" : "extensions", quoted_list(lacking),
                                 quoted_list(supported_extensions())));
  std::set<std::string> unused;
  for (const std::string& name : string_list(json_, "extensionsUsed"))
    if (!supported_extensions().count(name)) unused.insert(name);
  if (!unused.empty())
    warning(fmt::format("ignores {} {} (the file looks as it does without {})",
                        unused.size() == 1 ? "extension" : "extensions", quoted_list(unused),
                        unused.size() == 1 ? "it" : "them"));
}

void GltfReader::load_model() {
  tinygltf::TinyGLTF gltf;
  std::string error, tiny_warning;
  const bool binary = path_.extension() == ".glb";
  const bool ok = binary ? gltf.LoadBinaryFromFile(&model_, &error, &tiny_warning, file_)
                         : gltf.LoadASCIIFromFile(&model_, &error, &tiny_warning, file_);
  if (!tiny_warning.empty()) warning(tiny_warning);
  if (!ok) throw SceneError(file_, 0, 0, "cannot load glTF: " + error);
}

void GltfReader::read_materials() {
  std::vector<int> texture_of_image(model_.images.size(), -1);
  auto texture_for = [&](int gltf_texture, const std::string& material_name) -> int {
    if (gltf_texture < 0 || static_cast<std::size_t>(gltf_texture) >= model_.textures.size()) return -1;
    const tinygltf::Texture& texture = model_.textures[static_cast<std::size_t>(gltf_texture)];
    if (texture.sampler >= 0 && static_cast<std::size_t>(texture.sampler) < model_.samplers.size()) {
      const tinygltf::Sampler& sampler = model_.samplers[static_cast<std::size_t>(texture.sampler)];
      auto mode = [](int wrap) {
        return wrap == TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE     ? "CLAMP_TO_EDGE"
               : wrap == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT ? "MIRRORED_REPEAT"
                                                               : nullptr;
      };
      if (const char* s = mode(sampler.wrapS)) ignored(fmt::format("sampler wrapS {} (textures repeat)", s), material_name);
      if (const char* t = mode(sampler.wrapT)) ignored(fmt::format("sampler wrapT {} (textures repeat)", t), material_name);
    }
    const int source = texture.source;
    if (source < 0 || static_cast<std::size_t>(source) >= model_.images.size()) {
      ignored("textures without an image this loader reads", material_name);
      return -1;
    }
    int& cached = texture_of_image[static_cast<std::size_t>(source)];
    if (cached >= 0) return cached;
    const tinygltf::Image& image = model_.images[static_cast<std::size_t>(source)];
    if (image.image.empty() || image.bits != 8) {
      const std::string reason = fmt::format("image {} ('{}') could not be decoded", source, image.uri);
      if (ctx_.options.missing_textures == MissingTexturePolicy::error) throw SceneError(file_, 0, 0, reason);
      warning(reason + "; using a magenta stand-in");
      ctx_.scene->textures.push_back(Texture::missing(image.uri));
    } else {
      ctx_.scene->textures.push_back(texture_from_bytes(file_ + "#" + std::to_string(source), image.width,
                                                        image.height, image.component, image.image.data()));
    }
    cached = static_cast<int>(ctx_.scene->textures.size()) - 1;
    return cached;
  };

  materials_.resize(model_.materials.size());
  for (std::size_t m = 0; m < model_.materials.size(); ++m) {
    const tinygltf::Material& source = model_.materials[m];
    const std::string label = source.name.empty() ? fmt::format("material {}", m) : "material '" + source.name + "'";
    MaterialUse& use = materials_[m];
    const tinygltf::TextureInfo& base = source.pbrMetallicRoughness.baseColorTexture;
    use.texcoord = base.texCoord;
    if (base.index >= 0) {
      if (auto it = base.extensions.find("KHR_texture_transform"); it != base.extensions.end()) {
        const tinygltf::Value& t = it->second;
        glm::vec2 offset(0.0f), scale(1.0f);
        float rotation = 0.0f;
        auto vec2_of = [](const tinygltf::Value& v, glm::vec2 fallback) {
          if (!v.IsArray() || v.ArrayLen() != 2) return fallback;
          return glm::vec2(static_cast<float>(v.Get(0).GetNumberAsDouble()), static_cast<float>(v.Get(1).GetNumberAsDouble()));
        };
        if (t.Has("offset")) offset = vec2_of(t.Get("offset"), offset);
        if (t.Has("scale")) scale = vec2_of(t.Get("scale"), scale);
        if (t.Has("rotation")) rotation = static_cast<float>(t.Get("rotation").GetNumberAsDouble());
        if (t.Has("texCoord")) use.texcoord = t.Get("texCoord").GetNumberAsInt();
        // The extension's matrix, translation * rotation * scale on (u, v, 1); its rotation
        // turns the UVs counter-clockwise in glTF's UV space (v down), as viewers implement it.
        const float c = std::cos(rotation), s = std::sin(rotation);
        const glm::mat3 translate(1, 0, 0, 0, 1, 0, offset.x, offset.y, 1);
        const glm::mat3 rotate(c, -s, 0, s, c, 0, 0, 0, 1);
        const glm::mat3 scale_matrix(scale.x, 0, 0, 0, scale.y, 0, 0, 0, 1);
        use.uv_transform = translate * rotate * scale_matrix;
      }
    }
    if (source.normalTexture.index >= 0) ignored("normal textures (shading uses the mesh's normals)", label);
    if (source.emissiveTexture.index >= 0) ignored("emissive textures (emission is the emissive factor)", label);
    if (source.alphaMode == "MASK" || source.alphaMode == "BLEND")
      ignored(fmt::format("alphaMode {} (surfaces are opaque)", source.alphaMode), label);

    if (auto it = assignment_.by_name.find(source.name); it != assignment_.by_name.end()) {
      use.material = it->second;
      continue;
    }
    use.material = add_material(ctx_, convert_material(source, m, label, texture_for(base.index, label)));
  }
  std::vector<std::string> names;
  for (const tinygltf::Material& source : model_.materials)
    if (!source.name.empty()) names.push_back(source.name);
  check_assignment_names(ctx_, assignment_, names, file_);
}

Material GltfReader::convert_material(const tinygltf::Material& source, std::size_t index, const std::string& label,
                                      int texture) {
  MaterialFindings findings;
  Material material =
      gltf_material(source, path_.stem().string() + "/" + (source.name.empty() ? std::to_string(index) : source.name),
                    file_, label, texture, ctx_.scene->textures, findings);
  for (const std::string& message : findings.problems) problem(message);
  for (const auto& [feature, where] : findings.ignored) ignored(feature, where);
  for (const std::string& message : findings.warnings) warning(message);
  return material;
}

void GltfReader::read_node_tracks() {
  node_tracks_.resize(model_.nodes.size());
  parent_.assign(model_.nodes.size(), -1);
  for (std::size_t n = 0; n < model_.nodes.size(); ++n) {
    const tinygltf::Node& node = model_.nodes[n];
    TransformTrack& track = node_tracks_[n];
    track.wrap = wrap();
    if (node.matrix.size() == 16) {
      glm::mat4 m;
      for (int i = 0; i < 16; ++i) m[i / 4][i % 4] = static_cast<float>(node.matrix[static_cast<std::size_t>(i)]);
      glm::vec3 skew;
      glm::vec4 perspective;
      glm::decompose(m, track.scale, track.rotation, track.translation, skew, perspective);
    }
    if (node.translation.size() == 3)
      track.translation = glm::vec3(node.translation[0], node.translation[1], node.translation[2]);
    if (node.rotation.size() == 4)  // glTF stores x, y, z, w
      track.rotation = glm::quat(static_cast<float>(node.rotation[3]), static_cast<float>(node.rotation[0]),
                                 static_cast<float>(node.rotation[1]), static_cast<float>(node.rotation[2]));
    if (node.scale.size() == 3) track.scale = glm::vec3(node.scale[0], node.scale[1], node.scale[2]);
    for (int child : node.children) {
      if (child < 0 || static_cast<std::size_t>(child) >= model_.nodes.size()) {
        problem(fmt::format("{} has child {} out of range", node_label(static_cast<int>(n)), child));
        continue;
      }
      if (parent_[static_cast<std::size_t>(child)] >= 0)
        problem(fmt::format("{} has two parents", node_label(child)));
      else
        parent_[static_cast<std::size_t>(child)] = static_cast<int>(n);
    }
  }
}

// Channels of every animation, played together. A later animation driving a property an
// earlier one drives would interleave two clips' keys; it is left out, with a warning.
void GltfReader::read_animations() {
  for (const tinygltf::Animation& animation : model_.animations)
    for (const tinygltf::AnimationSampler& sampler : animation.samplers) {
      if (sampler.input < 0 || static_cast<std::size_t>(sampler.input) >= model_.accessors.size()) continue;
      const tinygltf::Accessor& input = model_.accessors[static_cast<std::size_t>(sampler.input)];
      double first = input.minValues.empty() ? NAN : input.minValues[0];
      double last = input.maxValues.empty() ? NAN : input.maxValues[0];
      if (!std::isfinite(first) || !std::isfinite(last)) {
        try {
          const std::vector<double> times = read_times(model_, sampler.input, "animation input");
          if (times.empty()) continue;
          first = times.front();
          last = times.back();
        } catch (const GltfProblem&) {
          continue;  // reported with its channel below
        }
      }
      if (!clip_) clip_ = TimeRange{first, last};
      clip_->first = std::min(clip_->first, first);
      clip_->last = std::max(clip_->last, last);
    }

  std::map<std::pair<int, std::string>, std::string> driven;  // (node, path) -> animation
  for (std::size_t a = 0; a < model_.animations.size(); ++a) {
    const tinygltf::Animation& animation = model_.animations[a];
    const std::string animation_name = animation.name.empty() ? fmt::format("animation {}", a) : "animation '" + animation.name + "'";
    for (std::size_t c = 0; c < animation.channels.size(); ++c) {
      const tinygltf::AnimationChannel& channel = animation.channels[c];
      const std::string what = fmt::format("{} channel {}", animation_name, c);
      try {
        if (channel.target_node < 0 || static_cast<std::size_t>(channel.target_node) >= model_.nodes.size()) {
          ignored("animation channels without a target node (KHR_animation_pointer)", what);
          continue;
        }
        const std::string& target = channel.target_path;
        if (target != "translation" && target != "rotation" && target != "scale" && target != "weights") {
          ignored(fmt::format("animation of '{}'", target), what);
          continue;
        }
        if (channel.sampler < 0 || static_cast<std::size_t>(channel.sampler) >= animation.samplers.size())
          throw GltfProblem{fmt::format("{}: sampler {} out of range", what, channel.sampler)};
        const auto key = std::make_pair(channel.target_node, target);
        if (auto it = driven.find(key); it != driven.end()) {
          warning(fmt::format("{} drives the {} of {} as {} does; only {}'s keys are used", animation_name, target,
                              node_label(channel.target_node), it->second, it->second));
          continue;
        }
        driven[key] = animation_name;
        const tinygltf::AnimationSampler& sampler = animation.samplers[static_cast<std::size_t>(channel.sampler)];
        const KeyInterpolation mode = interpolation_of(sampler.interpolation, what);
        const std::vector<double> times = read_times(model_, sampler.input, what + " input");
        const std::size_t per_key = mode == KeyInterpolation::cubic_spline ? 3 : 1;
        if (times.empty()) throw GltfProblem{what + ": no keys"};
        TransformTrack& track = node_tracks_[static_cast<std::size_t>(channel.target_node)];
        track.range = clip_;
        if (target == "weights") {
          const AccessorValues values = read_accessor(model_, sampler.output, {1}, what + " output");
          if (values.count % (times.size() * per_key) != 0)
            throw GltfProblem{fmt::format("{}: {} weight values do not fill {} keys", what, values.count, times.size())};
          WeightTrack weights;
          weights.times = times;
          weights.count = values.count / (times.size() * per_key);
          weights.interpolation = mode;
          weights.wrap = wrap();
          weights.range = clip_;
          weights.values.assign(values.data.begin(), values.data.end());
          weight_tracks_[channel.target_node] = std::move(weights);
          continue;
        }
        const bool rotation = target == "rotation";
        const AccessorValues values = read_accessor(model_, sampler.output, {rotation ? 4 : 3}, what + " output");
        if (values.count != times.size() * per_key)
          throw GltfProblem{fmt::format("{}: {} output values for {} keys ({} per key)", what, values.count, times.size(),
                                    per_key)};
        // Cubic-spline outputs are (in-tangent, value, out-tangent) per key.
        const std::size_t value_at = per_key == 3 ? 1 : 0;
        for (std::size_t k = 0; k < times.size(); ++k) {
          const std::size_t base = k * per_key;
          if (rotation) {
            TransformTrack::Key<glm::quat> key_value{times[k], quat_at(values, base + value_at)};
            if (glm::length(key_value.value) < 1e-6f) throw GltfProblem{fmt::format("{}: key {} is a zero quaternion", what, k)};
            if (per_key == 3) {
              key_value.in_tangent = quat_at(values, base);
              key_value.out_tangent = quat_at(values, base + 2);
            } else {
              key_value.value = glm::normalize(key_value.value);
            }
            track.rotation_keys.push_back(key_value);
          } else {
            TransformTrack::Key<glm::vec3> key_value{times[k], vec3_at(values, base + value_at)};
            if (per_key == 3) {
              key_value.in_tangent = vec3_at(values, base);
              key_value.out_tangent = vec3_at(values, base + 2);
            }
            (target == "translation" ? track.translation_keys : track.scale_keys).push_back(key_value);
          }
        }
        if (rotation) track.rotation_interpolation = mode;
        else if (target == "translation") track.translation_interpolation = mode;
        else track.scale_interpolation = mode;
      } catch (const GltfProblem& p) {
        problem(p.message);
      }
    }
  }
}

// The tracks from the file's root down to `node`, outermost first.
std::vector<TransformTrack> GltfReader::chain_of(int node) {
  std::vector<int> path;
  std::set<int> seen;
  for (int n = node; n >= 0; n = parent_[static_cast<std::size_t>(n)]) {
    if (!seen.insert(n).second) throw GltfProblem{fmt::format("{} is part of a cycle", node_label(node))};
    path.push_back(n);
  }
  std::vector<TransformTrack> chain;
  for (auto it = path.rbegin(); it != path.rend(); ++it) chain.push_back(node_tracks_[static_cast<std::size_t>(*it)]);
  return chain;
}

void GltfReader::read_primitive(const tinygltf::Mesh& mesh, std::size_t primitive_index, const std::string& label,
                                Object& object, std::optional<MorphTargets>& morph, std::optional<Skin>& skin,
                                const tinygltf::Skin* gltf_skin) {
  const tinygltf::Primitive& primitive = mesh.primitives[primitive_index];
  const std::string what = fmt::format("{} primitive {}", label, primitive_index);
  const int mode = primitive.mode < 0 ? TINYGLTF_MODE_TRIANGLES : primitive.mode;
  if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN) {
    ignored("points and lines (only triangles are rendered)", what);
    return;
  }
  auto attribute = [&](const char* name) {
    auto it = primitive.attributes.find(name);
    return it == primitive.attributes.end() ? -1 : it->second;
  };
  if (attribute("POSITION") < 0) {
    ignored("primitives without POSITION", what);
    return;
  }
  const AccessorValues positions = read_accessor(model_, attribute("POSITION"), {3}, what + " POSITION");
  const std::size_t count = positions.count;
  AccessorValues normals, uvs, colors, joints, weights;
  if (attribute("NORMAL") >= 0) normals = read_accessor(model_, attribute("NORMAL"), {3}, what + " NORMAL");

  MaterialUse use;
  if (primitive.material >= 0 && static_cast<std::size_t>(primitive.material) < materials_.size())
    use = materials_[static_cast<std::size_t>(primitive.material)];
  else
    use.material = assignment_.all ? *assignment_.all : default_material(ctx_);
  if (assignment_.all) use.material = *assignment_.all;
  const std::string uv_name = fmt::format("TEXCOORD_{}", use.texcoord);
  if (attribute(uv_name.c_str()) >= 0) {
    uvs = read_accessor(model_, attribute(uv_name.c_str()), {2}, what + " " + uv_name);
  } else if (use.texcoord != 0 && attribute("TEXCOORD_0") >= 0) {
    ignored(fmt::format("textures naming a missing {} (TEXCOORD_0 used)", uv_name), what);
    uvs = read_accessor(model_, attribute("TEXCOORD_0"), {2}, what + " TEXCOORD_0");
  }
  if (attribute("COLOR_0") >= 0) colors = read_accessor(model_, attribute("COLOR_0"), {3, 4}, what + " COLOR_0");
  if (attribute("COLOR_0") >= 0 && colors.components == 4) ignored("vertex alpha (surfaces are opaque)", what);
  if (gltf_skin) {
    if (attribute("JOINTS_0") < 0 || attribute("WEIGHTS_0") < 0)
      throw GltfProblem{what + ": a skinned mesh's primitive needs JOINTS_0 and WEIGHTS_0"};
    joints = read_accessor(model_, attribute("JOINTS_0"), {4}, what + " JOINTS_0");
    weights = read_accessor(model_, attribute("WEIGHTS_0"), {4}, what + " WEIGHTS_0");
    if (attribute("JOINTS_1") >= 0) ignored("influences past the fourth (JOINTS_1, WEIGHTS_1)", what);
  }
  for (const AccessorValues* v : {&normals, &uvs, &colors, &joints, &weights})
    if (v->components > 0 && v->count != count)
      throw GltfProblem{fmt::format("{}: an attribute has {} elements, POSITION {}", what, v->count, count)};

  std::vector<std::uint32_t> indices;
  if (primitive.indices >= 0) {
    const AccessorValues index_values = read_accessor(model_, primitive.indices, {1}, what + " indices");
    indices.reserve(index_values.count);
    for (double i : index_values.data) {
      if (!(i >= 0.0 && i < static_cast<double>(count)))
        throw GltfProblem{fmt::format("{}: index {} out of range ({} vertices)", what, i, count)};
      indices.push_back(static_cast<std::uint32_t>(i));
    }
  } else {
    indices.resize(count);
    for (std::size_t i = 0; i < count; ++i) indices[i] = static_cast<std::uint32_t>(i);
  }

  TriangleMesh& out = object.mesh;
  const std::uint32_t base = static_cast<std::uint32_t>(out.positions.size());
  if (!colors.data.empty() && out.colors.empty()) out.colors.assign(base, glm::vec3(1.0f));
  for (std::size_t v = 0; v < count; ++v) {
    const glm::vec3 p = vec3_at(positions, v);
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      throw GltfProblem{fmt::format("{}: vertex {} has a non-finite coordinate", what, v)};
    out.positions.push_back(p);
    out.normals.push_back(normals.data.empty() ? glm::vec3(0.0f) : vec3_at(normals, v));
    glm::vec2 uv(0.0f);
    if (!uvs.data.empty()) {
      const glm::vec3 t = use.uv_transform * glm::vec3(uvs.at(v, 0), uvs.at(v, 1), 1.0f);
      // glTF puts the UV origin at the top left; the model's convention is v up.
      uv = glm::vec2(t.x, 1.0f - t.y);
    }
    out.uvs.push_back(uv);
    if (!colors.data.empty())
      out.colors.push_back(glm::vec3(colors.at(v, 0), colors.at(v, 1), colors.at(v, 2)));
    else if (!out.colors.empty())
      out.colors.push_back(glm::vec3(1.0f));
  }
  if (gltf_skin) {
    for (std::size_t v = 0; v < count; ++v) {
      glm::uvec4 j;
      glm::vec4 w;
      for (int k = 0; k < 4; ++k) {
        const double index = joints.at(v, k);
        w[k] = static_cast<float>(weights.at(v, k));
        if (!(index >= 0.0 && index < static_cast<double>(gltf_skin->joints.size())))
          throw GltfProblem{fmt::format("{}: vertex {} names joint {} of {}", what, v, index, gltf_skin->joints.size())};
        j[k] = static_cast<std::uint32_t>(index);
      }
      // Exporters round weights; renormalised, a vertex follows its joints exactly.
      const float sum = w.x + w.y + w.z + w.w;
      w = sum > 0.0f ? w / sum : glm::vec4(1.0f, 0.0f, 0.0f, 0.0f);
      skin->vertex_joints.push_back(j);
      skin->vertex_weights.push_back(w);
    }
  }
  if (!primitive.targets.empty()) {
    if (!morph) morph.emplace();
    if (morph->position_deltas.size() < primitive.targets.size()) {
      morph->position_deltas.resize(primitive.targets.size());
      morph->normal_deltas.resize(primitive.targets.size());
    }
    for (std::size_t t = 0; t < primitive.targets.size(); ++t) {
      const auto& target = primitive.targets[t];
      auto& position_deltas = morph->position_deltas[t];
      auto& normal_deltas = morph->normal_deltas[t];
      position_deltas.resize(base, glm::vec3(0.0f));
      if (auto it = target.find("POSITION"); it != target.end()) {
        const AccessorValues d = read_accessor(model_, it->second, {3}, fmt::format("{} target {} POSITION", what, t));
        if (d.count != count) throw GltfProblem{fmt::format("{}: target {} has {} positions for {} vertices", what, t, d.count, count)};
        for (std::size_t v = 0; v < count; ++v) position_deltas.push_back(vec3_at(d, v));
      }
      if (auto it = target.find("NORMAL"); it != target.end()) {
        const AccessorValues d = read_accessor(model_, it->second, {3}, fmt::format("{} target {} NORMAL", what, t));
        if (d.count != count) throw GltfProblem{fmt::format("{}: target {} has {} normals for {} vertices", what, t, d.count, count)};
        normal_deltas.resize(base, glm::vec3(0.0f));
        for (std::size_t v = 0; v < count; ++v) normal_deltas.push_back(vec3_at(d, v));
      }
    }
  }

  auto add_triangle = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    out.triangles.emplace_back(base + a, base + b, base + c);
    out.triangle_materials.push_back(use.material);
  };
  if (mode == TINYGLTF_MODE_TRIANGLES) {
    for (std::size_t i = 0; i + 2 < indices.size(); i += 3) add_triangle(indices[i], indices[i + 1], indices[i + 2]);
  } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
    // Every other triangle of a strip flips its order, keeping one winding.
    for (std::size_t i = 0; i + 2 < indices.size(); ++i)
      i % 2 == 0 ? add_triangle(indices[i], indices[i + 1], indices[i + 2])
                 : add_triangle(indices[i + 1], indices[i], indices[i + 2]);
  } else {
    for (std::size_t i = 1; i + 1 < indices.size(); ++i) add_triangle(indices[0], indices[i], indices[i + 1]);
  }
}

void GltfReader::read_mesh_node(int node_index, GltfResult& result) {
  const tinygltf::Node& node = model_.nodes[static_cast<std::size_t>(node_index)];
  if (static_cast<std::size_t>(node.mesh) >= model_.meshes.size())
    throw GltfProblem{fmt::format("{} references mesh {} out of range", node_label(node_index), node.mesh)};
  const tinygltf::Mesh& mesh = model_.meshes[static_cast<std::size_t>(node.mesh)];
  const std::string label =
      fmt::format("{} (mesh {})", node_label(node_index), mesh.name.empty() ? std::to_string(node.mesh) : "'" + mesh.name + "'");
  const tinygltf::Skin* gltf_skin = nullptr;
  if (node.skin >= 0) {
    if (static_cast<std::size_t>(node.skin) >= model_.skins.size())
      throw GltfProblem{fmt::format("{} references skin {} out of range", label, node.skin)};
    gltf_skin = &model_.skins[static_cast<std::size_t>(node.skin)];
  }
  Object object;
  object.name = node.name.empty() ? fmt::format("{}#{}", path_.stem().string(), node_index) : node.name;
  std::optional<MorphTargets> morph;
  std::optional<Skin> skin;
  if (gltf_skin) {
    skin.emplace();
    if (gltf_skin->joints.empty()) throw GltfProblem{label + ": its skin has no joints"};
    for (int joint : gltf_skin->joints) {
      if (joint < 0 || static_cast<std::size_t>(joint) >= model_.nodes.size())
        throw GltfProblem{fmt::format("{}: skin joint {} out of range", label, joint)};
      skin->joints.push_back(Motion{chain_of(joint)});
    }
    if (gltf_skin->inverseBindMatrices >= 0) {
      const AccessorValues matrices = read_accessor(model_, gltf_skin->inverseBindMatrices, {16}, label + " inverseBindMatrices");
      if (matrices.count < gltf_skin->joints.size())
        throw GltfProblem{fmt::format("{}: {} inverse bind matrices for {} joints", label, matrices.count, gltf_skin->joints.size())};
      for (std::size_t j = 0; j < gltf_skin->joints.size(); ++j) {
        glm::mat4 m;
        for (int i = 0; i < 16; ++i) m[i / 4][i % 4] = static_cast<float>(matrices.at(j, i));
        skin->inverse_bind.push_back(m);
      }
    } else {
      skin->inverse_bind.assign(gltf_skin->joints.size(), glm::mat4(1.0f));
    }
  }
  for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
    try {
      read_primitive(mesh, p, label, object, morph, skin, gltf_skin);
    } catch (const GltfProblem& problem_found) {
      problem(problem_found.message);
    }
  }
  if (object.mesh.triangles.empty()) return;
  if (morph) {
    const std::size_t vertices = object.mesh.positions.size();
    for (auto& deltas : morph->position_deltas) deltas.resize(vertices, glm::vec3(0.0f));
    for (auto& deltas : morph->normal_deltas)
      if (!deltas.empty()) deltas.resize(vertices, glm::vec3(0.0f));
    const std::vector<double>& defaults = node.weights.empty() ? mesh.weights : node.weights;
    morph->default_weights.assign(morph->position_deltas.size(), 0.0f);
    for (std::size_t t = 0; t < defaults.size() && t < morph->default_weights.size(); ++t)
      morph->default_weights[t] = static_cast<float>(defaults[t]);
    if (auto it = weight_tracks_.find(node_index); it != weight_tracks_.end()) {
      if (it->second.count != morph->position_deltas.size())
        throw GltfProblem{fmt::format("{}: its weights animation has {} weights for {} morph targets", label,
                                  it->second.count, morph->position_deltas.size())};
      morph->weights = it->second;
      weights_used_.insert(node_index);
    }
  }
  // A skinned mesh is placed by its joints alone (the glTF spec ignores the mesh node's own
  // transform); any other mesh by its node chain.
  if (!gltf_skin) object.motion.tracks = chain_of(node_index);
  if (morph || skin) {
    auto deformation = std::make_shared<Deformation>();
    deformation->morph = std::move(morph);
    deformation->skin = std::move(skin);
    if (deformation->animated()) {
      const TimeRange range = clip_.value_or(TimeRange{0.0, 0.0});
      object.mesh.pose_bounds = deformation->pose_bounds(object.mesh, range.first, range.last);
      object.deformation = std::move(deformation);
    } else {
      // A pose that never changes (a posed skin, fixed mesh weights) is baked into the mesh.
      DeformedVertices pose;
      deformation->evaluate(object.mesh, 0.0, pose);
      object.mesh.positions = std::move(pose.positions);
      object.mesh.normals = std::move(pose.normals);
    }
  }
  result.objects.push_back(std::move(object));
}

void GltfReader::read_light(int node_index, GltfResult& result) {
  const tinygltf::Node& node = model_.nodes[static_cast<std::size_t>(node_index)];
  auto it = node.extensions.find("KHR_lights_punctual");
  if (it == node.extensions.end() || !it->second.Has("light")) return;
  const int index = it->second.Get("light").GetNumberAsInt();
  if (index < 0 || static_cast<std::size_t>(index) >= model_.lights.size())
    throw GltfProblem{fmt::format("{} references light {} out of range", node_label(node_index), index)};
  const tinygltf::Light& source = model_.lights[static_cast<std::size_t>(index)];
  const std::string label = source.name.empty() ? fmt::format("light {}", index) : "light '" + source.name + "'";
  Light light;
  light.name = !node.name.empty() ? node.name : !source.name.empty() ? source.name : fmt::format("light{}", index);
  // A punctual light sits at its node's origin and shines down the node's -z.
  light.position = glm::vec3(0.0f);
  light.direction = glm::vec3(0.0f, 0.0f, -1.0f);
  glm::vec3 color(1.0f);
  if (source.color.size() == 3) color = glm::vec3(source.color[0], source.color[1], source.color[2]);
  light.intensity = color * static_cast<float>(source.intensity) / kLumensPerWatt;
  if (const std::string p = radiance_problem("intensity times color", light.intensity); !p.empty())
    throw GltfProblem{fmt::format("{}: {}", label, p)};
  if (source.type == "point") {
    light.type = LightType::point;
  } else if (source.type == "spot") {
    light.type = LightType::spot;
    const float inner = static_cast<float>(source.spot.innerConeAngle), outer = static_cast<float>(source.spot.outerConeAngle);
    if (!(inner >= 0.0f && inner <= outer && outer <= glm::half_pi<float>() + 1e-6f))
      throw GltfProblem{fmt::format("{}: spot cones need 0 <= innerConeAngle <= outerConeAngle <= pi/2", label)};
    light.inner_cone = inner;
    light.outer_cone = outer;
  } else if (source.type == "directional") {
    light.type = LightType::directional;
  } else {
    throw GltfProblem{fmt::format("{}: unknown light type '{}' (point, spot, directional)", label, source.type)};
  }
  if (source.range > 0.0 && light.type != LightType::directional)
    ignored("light range (lights fall off with the inverse square, without a cut-off)", label);
  light.motion.tracks = chain_of(node_index);
  result.lights.push_back(std::move(light));
}

void GltfReader::read_camera(int node_index, GltfResult& result) {
  const tinygltf::Node& node = model_.nodes[static_cast<std::size_t>(node_index)];
  if (node.camera < 0 || !options_.use_camera) return;
  if (static_cast<std::size_t>(node.camera) >= model_.cameras.size())
    throw GltfProblem{fmt::format("{} references camera {} out of range", node_label(node_index), node.camera)};
  const tinygltf::Camera& gltf_camera = model_.cameras[static_cast<std::size_t>(node.camera)];
  if (gltf_camera.type != "perspective") {
    ignored(fmt::format("{} cameras (only perspective ones are used)", gltf_camera.type),
            gltf_camera.name.empty() ? node_label(node_index) : "camera '" + gltf_camera.name + "'");
    return;
  }
  if (result.camera) return;
  // The camera looks down its local -z with +y up; its path is sampled at every key of its
  // chain, and between them where the keys are not joined linearly.
  const std::vector<TransformTrack> chain = chain_of(node_index);
  Motion motion{chain};
  std::set<double> times;
  bool curved = false;
  for (const TransformTrack& track : chain) {
    for (const auto& k : track.translation_keys) times.insert(k.time);
    for (const auto& k : track.rotation_keys) times.insert(k.time);
    for (const auto& k : track.scale_keys) times.insert(k.time);
    curved |= track.translation_interpolation != KeyInterpolation::linear ||
              track.rotation_interpolation != KeyInterpolation::linear ||
              track.scale_interpolation != KeyInterpolation::linear;
  }
  if (times.empty()) times.insert(0.0);
  if (curved && times.size() > 1) {
    const double first = *times.begin(), last = *times.rbegin();
    for (double t = first; t < last; t += 1.0 / 240.0) times.insert(t);
  }
  CameraPath camera;
  camera.interpolation = Interpolation::linear;
  camera.wrap = wrap();
  const float fov = glm::degrees(static_cast<float>(gltf_camera.perspective.yfov));
  for (double t : times) {
    const glm::mat4 m = motion.at(t);
    CameraKey key;
    key.time = t;
    key.position = glm::vec3(m[3]);
    key.target = key.position + glm::normalize(glm::vec3(m * glm::vec4(0.0f, 0.0f, -1.0f, 0.0f)));
    key.up = glm::normalize(glm::vec3(m * glm::vec4(0.0f, 1.0f, 0.0f, 0.0f)));
    key.fov_degrees = fov;
    camera.keys.push_back(key);
  }
  result.camera = camera;
}

GltfResult GltfReader::read() {
  json_ = read_json(path_);
  check_extensions();
  load_model();
  read_materials();
  read_node_tracks();
  read_animations();

  GltfResult result;
  // Walk the default scene's node tree.
  std::vector<int> roots;
  if (!model_.scenes.empty()) {
    const int scene_index = model_.defaultScene >= 0 ? model_.defaultScene : 0;
    if (static_cast<std::size_t>(scene_index) >= model_.scenes.size())
      throw SceneError(file_, 0, 0, fmt::format("default scene {} out of range", scene_index));
    roots = model_.scenes[static_cast<std::size_t>(scene_index)].nodes;
    if (model_.scenes.size() > 1)
      warning(fmt::format("has {} scenes; only scene {} is loaded", model_.scenes.size(), scene_index));
  } else {
    for (std::size_t n = 0; n < model_.nodes.size(); ++n)
      if (parent_[n] < 0) roots.push_back(static_cast<int>(n));
  }
  std::vector<int> stack(roots.rbegin(), roots.rend());
  std::set<int> visited;
  while (!stack.empty()) {
    const int current = stack.back();
    stack.pop_back();
    if (current < 0 || static_cast<std::size_t>(current) >= model_.nodes.size() || !visited.insert(current).second) {
      problem(fmt::format("node {} is out of range or part of a cycle", current));
      continue;
    }
    const tinygltf::Node& node = model_.nodes[static_cast<std::size_t>(current)];
    try {
      if (node.mesh >= 0) read_mesh_node(current, result);
      read_light(current, result);
      read_camera(current, result);
    } catch (const GltfProblem& p) {
      problem(p.message);
    }
    for (auto it = node.children.rbegin(); it != node.children.rend(); ++it)
      if (*it >= 0 && static_cast<std::size_t>(*it) < model_.nodes.size()) stack.push_back(*it);
  }

  for (const auto& [node, track] : weight_tracks_)
    if (!weights_used_.count(node)) ignored("weights animations of nodes without morph targets", node_label(node));
  for (const auto& [feature, where] : ignored_) {
    std::vector<std::string> names(where.begin(), where.end());
    const std::size_t shown = std::min<std::size_t>(names.size(), 5);
    std::string list = join(std::vector<std::string>(names.begin(), names.begin() + static_cast<std::ptrdiff_t>(shown)));
    if (names.size() > shown) list += fmt::format(" and {} more", names.size() - shown);
    warning(fmt::format("ignores {}: {}", feature, list));
  }
  if (!problems_.empty()) {
    if (problems_.size() == 1) throw SceneError(file_, 0, 0, problems_.front());
    throw SceneError(file_, 0, 0, fmt::format("{} problems:\n  {}", problems_.size(), join(problems_, "\n  ")));
  }
  return result;
}

}  // namespace

GltfResult load_gltf(Context& ctx, const fs::path& path, const MeshAssignment& assignment, const GltfOptions& options) {
  GltfReader reader(ctx, path, assignment, options);
  return reader.read();
}

}  // namespace r2m::scene::loading
