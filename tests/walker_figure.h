#pragma once
// The walking figure of scenes/walker.yaml, written procedurally: a mannequin of ellipsoids on an
// eleven-joint skeleton with a one-second walk cycle (skin, LINEAR joint rotations and a hip
// bob), and a breathing chest (one morph target stored as a sparse accessor, its weight animated
// with CUBICSPLINE). It walks on the spot; the scene moves it. tests/write_walker.cpp writes
// scenes/walker/walker.gltf from it, and the scene test checks the committed file is this.
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "tests/gltf_builder.h"

namespace r2m::testing {

inline std::string walker_gltf() {
  constexpr float kPi = 3.14159265358979f;
  struct Joint {
    const char* name;
    int parent;
    std::array<float, 3> offset;  // rest translation from the parent
  };
  // y up, facing +z; the pelvis 0.95 m above the ground.
  const std::vector<Joint> joints = {
      {"pelvis", -1, {0.0f, 0.95f, 0.0f}},     {"spine", 0, {0.0f, 0.08f, 0.0f}},
      {"head", 1, {0.0f, 0.56f, 0.0f}},        {"hip_l", 0, {0.1f, -0.04f, 0.0f}},
      {"knee_l", 3, {0.0f, -0.43f, 0.0f}},     {"hip_r", 0, {-0.1f, -0.04f, 0.0f}},
      {"knee_r", 5, {0.0f, -0.43f, 0.0f}},     {"shoulder_l", 1, {0.21f, 0.46f, 0.0f}},
      {"elbow_l", 7, {0.0f, -0.29f, 0.0f}},    {"shoulder_r", 1, {-0.21f, 0.46f, 0.0f}},
      {"elbow_r", 9, {0.0f, -0.29f, 0.0f}},
  };
  std::vector<std::array<float, 3>> rest(joints.size());  // joint positions in the rest pose
  for (std::size_t j = 0; j < joints.size(); ++j)
    for (int c = 0; c < 3; ++c)
      rest[j][c] = joints[j].offset[c] + (joints[j].parent >= 0 ? rest[joints[j].parent][c] : 0.0f);

  // Body parts: an ellipsoid from `from` to `to` (relative to the joint), radii across, bound to
  // `joint`, blending into `parent_joint` over the quarter of its length nearest it.
  struct Part {
    int joint;
    int blend_joint;
    std::array<float, 3> from, to;
    float radius_x, radius_z;
  };
  const std::vector<Part> parts = {
      {0, -1, {0.0f, -0.1f, 0.0f}, {0.0f, 0.12f, 0.0f}, 0.16f, 0.11f},     // pelvis
      {1, 0, {0.0f, -0.02f, 0.0f}, {0.0f, 0.52f, 0.0f}, 0.2f, 0.13f},      // torso
      {2, 1, {0.0f, -0.04f, 0.0f}, {0.0f, 0.24f, 0.0f}, 0.1f, 0.11f},      // head
      {3, 0, {0.0f, 0.05f, 0.0f}, {0.0f, -0.45f, 0.0f}, 0.075f, 0.08f},    // thigh l
      {4, 3, {0.0f, 0.03f, 0.0f}, {0.0f, -0.46f, 0.0f}, 0.06f, 0.065f},    // shin l
      {4, -1, {0.0f, -0.44f, -0.05f}, {0.0f, -0.44f, 0.18f}, 0.05f, 0.04f}, // foot l (along z)
      {5, 0, {0.0f, 0.05f, 0.0f}, {0.0f, -0.45f, 0.0f}, 0.075f, 0.08f},    // thigh r
      {6, 5, {0.0f, 0.03f, 0.0f}, {0.0f, -0.46f, 0.0f}, 0.06f, 0.065f},    // shin r
      {6, -1, {0.0f, -0.44f, -0.05f}, {0.0f, -0.44f, 0.18f}, 0.05f, 0.04f}, // foot r
      {7, 1, {0.0f, 0.04f, 0.0f}, {0.0f, -0.31f, 0.0f}, 0.05f, 0.05f},     // upper arm l
      {8, 7, {0.0f, 0.02f, 0.0f}, {0.0f, -0.3f, 0.0f}, 0.042f, 0.042f},    // forearm l
      {9, 1, {0.0f, 0.04f, 0.0f}, {0.0f, -0.31f, 0.0f}, 0.05f, 0.05f},     // upper arm r
      {10, 9, {0.0f, 0.02f, 0.0f}, {0.0f, -0.3f, 0.0f}, 0.042f, 0.042f},   // forearm r
  };
  constexpr int kSegments = 12, kRings = 10;
  std::vector<float> positions, normals, uvs, weights, breath;
  std::vector<std::uint8_t> joint_indices;
  std::vector<std::uint16_t> indices, breath_vertices;
  for (std::size_t p = 0; p < parts.size(); ++p) {
    const Part& part = parts[p];
    const auto& origin = rest[static_cast<std::size_t>(part.joint)];
    float axis[3], length2 = 0.0f;
    for (int c = 0; c < 3; ++c) axis[c] = part.to[c] - part.from[c], length2 += axis[c] * axis[c];
    const float length = std::sqrt(length2);
    for (float& a : axis) a /= length;
    // Two directions across the axis: x unless the axis is along x.
    float across1[3] = {1.0f, 0.0f, 0.0f}, across2[3];
    across2[0] = axis[1] * across1[2] - axis[2] * across1[1];
    across2[1] = axis[2] * across1[0] - axis[0] * across1[2];
    across2[2] = axis[0] * across1[1] - axis[1] * across1[0];
    const std::uint16_t base = static_cast<std::uint16_t>(positions.size() / 3);
    for (int ring = 0; ring <= kRings; ++ring) {
      const float t = static_cast<float>(ring) / kRings;  // 0 at `from`, 1 at `to`
      const float polar = kPi * t;
      const float along = 0.5f * (1.0f - std::cos(polar)), spread = std::sin(polar);
      for (int segment = 0; segment <= kSegments; ++segment) {
        const float azimuth = 2.0f * kPi * static_cast<float>(segment) / kSegments;
        const float cx = std::cos(azimuth), cz = std::sin(azimuth);
        float position[3], normal[3], n2 = 0.0f;
        for (int c = 0; c < 3; ++c) {
          const float off = spread * (part.radius_x * cx * across1[c] + part.radius_z * cz * across2[c]);
          position[c] = origin[c] + part.from[c] + along * length * axis[c] + off;
          // The ellipsoid's normal: its implicit gradient.
          normal[c] = -std::cos(polar) * axis[c] / (0.5f * length) +
                      spread * (cx * across1[c] / part.radius_x + cz * across2[c] / part.radius_z);
          n2 += normal[c] * normal[c];
        }
        for (int c = 0; c < 3; ++c) {
          positions.push_back(position[c]);
          normals.push_back(normal[c] / std::sqrt(n2));
        }
        uvs.push_back(static_cast<float>(segment) / kSegments);
        uvs.push_back(t);
        const float blend =
            part.blend_joint >= 0 ? 0.5f * std::max(0.0f, 1.0f - t / 0.25f) : 0.0f;  // toward the parent joint
        joint_indices.insert(joint_indices.end(), {static_cast<std::uint8_t>(part.joint),
                                                   static_cast<std::uint8_t>(std::max(part.blend_joint, 0)), 0, 0});
        weights.insert(weights.end(), {1.0f - blend, blend, 0.0f, 0.0f});
        if (p == 1 && t > 0.25f && t < 0.8f) {  // the chest breathes outwards, across the axis
          breath_vertices.push_back(static_cast<std::uint16_t>(positions.size() / 3 - 1));
          const float swell = 0.12f * std::sin(kPi * (t - 0.25f) / 0.55f);
          for (int c = 0; c < 3; ++c)
            breath.push_back(swell * spread * (part.radius_x * cx * across1[c] + part.radius_z * cz * across2[c]));
        }
      }
    }
    for (int ring = 0; ring < kRings; ++ring)
      for (int segment = 0; segment < kSegments; ++segment) {
        const std::uint16_t a = static_cast<std::uint16_t>(base + ring * (kSegments + 1) + segment);
        const std::uint16_t b = static_cast<std::uint16_t>(a + kSegments + 1);
        // Counter-clockwise seen from outside.
        indices.insert(indices.end(), {a, static_cast<std::uint16_t>(a + 1), b});
        indices.insert(indices.end(), {static_cast<std::uint16_t>(a + 1), static_cast<std::uint16_t>(b + 1), b});
      }
  }

  GltfBuilder gltf;
  const std::size_t vertex_count = positions.size() / 3;
  nlohmann::json attributes = {{"POSITION", gltf.accessor(positions, "VEC3")},
                               {"NORMAL", gltf.accessor(normals, "VEC3")},
                               {"TEXCOORD_0", gltf.accessor(uvs, "VEC2")},
                               {"JOINTS_0", gltf.accessor(joint_indices, "VEC4")},
                               {"WEIGHTS_0", gltf.accessor(weights, "VEC4")}};
  const int breath_accessor = gltf.sparse_accessor(vertex_count, "VEC3", breath_vertices, breath);
  // Skin is no metal: glTF's default metallicFactor is 1.
  gltf.add("materials", {{"name", "skin"},
                         {"pbrMetallicRoughness", {{"baseColorFactor", {0.8, 0.6, 0.5, 1.0}}, {"metallicFactor", 0.0}}}});
  gltf.add("meshes", {{"name", "mannequin"},
                      {"primitives", {{{"attributes", attributes},
                                       {"indices", gltf.accessor(indices, "SCALAR")},
                                       {"material", 0},
                                       {"targets", {{{"POSITION", breath_accessor}}}}}}},
                      {"weights", {0.0}}});

  // Joint nodes: the skeleton is a child of one root node, the mesh another (a skinned mesh's
  // node transform does not matter; its joints place it).
  const int first_joint = 2;
  const int root = gltf.node({{"name", "walker"}, {"children", {1, first_joint}}});
  gltf.node({{"name", "body"}, {"mesh", 0}, {"skin", 0}}, false);
  std::vector<int> joint_nodes;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    nlohmann::json node = {{"name", joints[j].name}, {"translation", joints[j].offset}};
    std::vector<int> children;
    for (std::size_t k = 0; k < joints.size(); ++k)
      if (joints[k].parent == static_cast<int>(j)) children.push_back(first_joint + static_cast<int>(k));
    if (!children.empty()) node["children"] = children;
    joint_nodes.push_back(gltf.node(node, false));
  }
  (void)root;
  std::vector<float> inverse_bind;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const float m[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, -rest[j][0], -rest[j][1], -rest[j][2], 1};
    inverse_bind.insert(inverse_bind.end(), m, m + 16);
  }
  gltf.add("skins", {{"name", "skeleton"}, {"joints", joint_nodes}, {"skeleton", first_joint},
                     {"inverseBindMatrices", gltf.accessor(inverse_bind, "MAT4")}});

  // The walk cycle: 16 keys a second, phase 2 pi t.
  constexpr int kKeys = 17;
  std::vector<float> times;
  for (int k = 0; k < kKeys; ++k) times.push_back(static_cast<float>(k) / (kKeys - 1));
  const int input = gltf.accessor(times, "SCALAR");
  nlohmann::json channels = nlohmann::json::array(), samplers = nlohmann::json::array();
  auto rotation_channel = [&](int joint, auto angle_of, int axis) {
    std::vector<float> values;
    for (float t : times) {
      const float half = 0.5f * angle_of(2.0f * kPi * t), s = std::sin(half);
      values.insert(values.end(), {axis == 0 ? s : 0.0f, axis == 1 ? s : 0.0f, axis == 2 ? s : 0.0f, std::cos(half)});
    }
    samplers.push_back({{"input", input}, {"output", gltf.accessor(values, "VEC4")}, {"interpolation", "LINEAR"}});
    channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", joint_nodes[joint]}, {"path", "rotation"}}}});
  };
  // Positive rotation about x swings a hanging limb backwards (toward -z).
  auto leg = [](float phase) { return -0.45f * std::sin(phase); };
  auto knee = [](float phase) { return 0.25f + 0.3f * std::max(0.0f, std::sin(phase + 1.2f)); };
  rotation_channel(3, [&](float f) { return leg(f); }, 0);
  rotation_channel(4, [&](float f) { return knee(f); }, 0);
  rotation_channel(5, [&](float f) { return leg(f + kPi); }, 0);
  rotation_channel(6, [&](float f) { return knee(f + kPi); }, 0);
  rotation_channel(7, [&](float f) { return 0.35f * std::sin(f); }, 0);
  rotation_channel(8, [&](float f) { return -0.25f - 0.15f * std::sin(f); }, 0);
  rotation_channel(9, [&](float f) { return -0.35f * std::sin(f); }, 0);
  rotation_channel(10, [&](float f) { return -0.25f + 0.15f * std::sin(f); }, 0);
  rotation_channel(1, [&](float f) { return 0.1f * std::sin(f); }, 1);  // the shoulders turn against the hips
  std::vector<float> bob;
  for (float t : times) bob.insert(bob.end(), {0.0f, 0.95f + 0.025f * std::cos(4.0f * kPi * t), 0.0f});
  samplers.push_back({{"input", input}, {"output", gltf.accessor(bob, "VEC3")}, {"interpolation", "LINEAR"}});
  channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", joint_nodes[0]}, {"path", "translation"}}}});
  // Breathing: weight 0 -> 1 -> 0 over the cycle, a Hermite curve with zero tangents at its keys.
  const std::vector<float> breath_times = {0.0f, 0.5f, 1.0f};
  const std::vector<float> breath_weights = {0, 0, 0, 0, 1, 0, 0, 0, 0};  // (in, value, out) per key
  samplers.push_back({{"input", gltf.accessor(breath_times, "SCALAR")},
                      {"output", gltf.accessor(breath_weights, "SCALAR")},
                      {"interpolation", "CUBICSPLINE"}});
  channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", 1}, {"path", "weights"}}}});
  gltf.add("animations", {{"name", "walk"}, {"channels", channels}, {"samplers", samplers}});
  return gltf.text();
}

}  // namespace r2m::testing
