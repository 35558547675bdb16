// Finding the files a scene names (its folder, then R2M_ASSETS) and decoding its images into
// linear textures.
#include <array>
#include <cmath>
#include <cstdlib>

#include <fmt/format.h>
#include <stb_image.h>

#include "nodes/scene/loader_internal.h"

namespace r2m::scene {

namespace fs = std::filesystem;

namespace loading {

// Relative paths resolve against the scene file's folder, then each R2M_ASSETS folder. The
// non-throwing filesystem calls matter: a name from a user's file may be too long or otherwise
// unusable as a path, which is "not found" for the caller to report, not an exception.
std::optional<fs::path> resolve(const Context& ctx, const fs::path& folder, const std::string& name) {
  const auto found = [](const fs::path& candidate) -> std::optional<fs::path> {
    std::error_code error;
    if (!fs::exists(candidate, error)) return std::nullopt;
    fs::path canonical = fs::weakly_canonical(candidate, error);
    return error ? candidate : canonical;
  };
  const fs::path relative(name);
  if (relative.is_absolute()) {
    std::error_code error;
    return fs::exists(relative, error) ? std::optional<fs::path>(relative) : std::nullopt;
  }
  if (std::optional<fs::path> path = found(folder / relative)) return path;
  for (const fs::path& root : ctx.search_path)
    if (std::optional<fs::path> path = found(root / relative)) return path;
  return std::nullopt;
}

std::string search_description(const Context& ctx, const fs::path& folder) {
  std::string text = folder.string();
  for (const fs::path& root : ctx.search_path) text += ", " + root.string();
  if (ctx.search_path.empty()) text += " (R2M_ASSETS unset)";
  return text;
}

namespace {

float srgb_to_linear(float c) { return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f); }

const std::array<float, 256>& srgb_table() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[i] = srgb_to_linear(static_cast<float>(i) / 255.0f);
    return t;
  }();
  return table;
}

}  // namespace

Texture texture_from_bytes(std::string name, int width, int height, int channels, const unsigned char* data) {
  const auto& table = srgb_table();
  std::vector<glm::vec3> texels(static_cast<std::size_t>(width) * height);
  for (std::size_t i = 0; i < texels.size(); ++i) {
    const unsigned char* p = data + i * static_cast<std::size_t>(channels);
    texels[i] = channels >= 3 ? glm::vec3(table[p[0]], table[p[1]], table[p[2]]) : glm::vec3(table[p[0]]);
  }
  return Texture(std::move(name), width, height, std::move(texels));
}

int load_texture(Context& ctx, const fs::path& folder, const std::string& name, const std::string& referrer,
                 int line) {
  const auto path = resolve(ctx, folder, name);
  const std::string key = path ? path->string() : "missing:" + name;
  if (auto it = ctx.texture_by_path.find(key); it != ctx.texture_by_path.end()) return it->second;
  Scene& scene = *ctx.scene;
  int width = 0, height = 0, channels = 0;
  unsigned char* data = path ? stbi_load(path->c_str(), &width, &height, &channels, 0) : nullptr;
  if (!data) {
    const std::string reason =
        path ? fmt::format("cannot decode texture '{}' ({})", path->string(), stbi_failure_reason())
             : fmt::format("texture file '{}' not found (searched {})", name, search_description(ctx, folder));
    // Under the error policy the stand-in only lets the reading go on to find the scene's
    // other problems: the load fails with all of them.
    if (ctx.options.missing_textures == MissingTexturePolicy::error)
      defer_error(ctx, {referrer, line, 0}, reason);
    else
      warn(ctx, fmt::format("{}: {}; using a magenta stand-in", line > 0 ? fmt::format("{}:{}", referrer, line) : referrer,
                            reason));
    scene.textures.push_back(Texture::missing(name));
  } else {
    scene.textures.push_back(texture_from_bytes(key, width, height, channels, data));
    stbi_image_free(data);
  }
  const int index = static_cast<int>(scene.textures.size()) - 1;
  ctx.texture_by_path[key] = index;
  return index;
}

}  // namespace loading

std::vector<fs::path> asset_search_path() {
  std::vector<fs::path> folders;
  const char* value = std::getenv("R2M_ASSETS");
  if (!value) return folders;
  std::string text(value);
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(':', start), text.size());
    if (end > start) folders.emplace_back(text.substr(start, end - start));
    start = end + 1;
  }
  return folders;
}

}  // namespace r2m::scene
