#include "graph/pipeline.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace r2m::graph {

namespace {

SourceLocation location_of(const std::string& file, const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  if (mark.is_null()) return {file, 0, 0};
  return {file, mark.line + 1, mark.column + 1};
}

std::string describe_node(const NodeInstance& node) { return fmt::format("'{}' ({})", node.name, node.type); }

// Connected ports known to each setup (nodes adapt to what is wired).
void record_connected_ports(Pipeline& pipeline) {
  for (NodeInstance& node : pipeline.nodes) {
    node.setup.connected_inputs.clear();
    node.setup.connected_outputs.clear();
  }
  for (const Edge& e : pipeline.edges) {
    if (e.to.port_index < 0 || e.from.port_index < 0) continue;
    pipeline.nodes[e.to.node].setup.connected_inputs.push_back(e.to.port);
    pipeline.nodes[e.from.node].setup.connected_outputs.push_back(e.from.port);
  }
}

std::string port_list(const std::vector<PortSpec>& ports) {
  if (ports.empty()) return "none";
  std::string text;
  for (const PortSpec& p : ports) text += fmt::format("{}{} ({})", text.empty() ? "" : ", ", p.name, p.type->name);
  return text;
}

std::string trim(std::string_view text) {
  const auto first = text.find_first_not_of(" \t");
  if (first == std::string_view::npos) return {};
  const auto last = text.find_last_not_of(" \t");
  return std::string(text.substr(first, last - first + 1));
}

// "a.port" -> {a, port}; "a" -> {a, ""}.
Endpoint parse_endpoint(const std::string& text) {
  Endpoint endpoint;
  const auto dot = text.find('.');
  if (dot == std::string::npos) {
    endpoint.instance = text;
  } else {
    endpoint.instance = text.substr(0, dot);
    endpoint.port = text.substr(dot + 1);
  }
  return endpoint;
}

std::vector<std::string> split_endpoints(std::string_view text) {
  std::string body = trim(text);
  if (body.size() >= 2 && body.front() == '[' && body.back() == ']') body = body.substr(1, body.size() - 2);
  std::vector<std::string> parts;
  std::stringstream stream(body);
  std::string part;
  while (std::getline(stream, part, ',')) parts.push_back(trim(part));
  return parts;
}

bool valid_identifier(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

}  // namespace

ParameterOverride ParameterOverride::parse(const std::string& text) {
  const auto equals = text.find('=');
  const auto dot = text.find('.');
  if (equals == std::string::npos || dot == std::string::npos || dot > equals)
    throw std::invalid_argument("--set expects node.parameter=value, got '" + text + "'");
  return {text.substr(0, dot), text.substr(dot + 1, equals - dot - 1), text.substr(equals + 1)};
}

int Pipeline::find_node(std::string_view name) const {
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].name == name) return static_cast<int>(i);
  return -1;
}

std::vector<int> Pipeline::topological_order() const {
  const int n = static_cast<int>(nodes.size());
  std::vector<int> in_degree(n, 0);
  std::vector<std::vector<int>> successors(n);
  for (const Edge& e : edges) {
    if (e.delay != 0 || e.from.node < 0 || e.to.node < 0) continue;
    successors[e.from.node].push_back(e.to.node);
    ++in_degree[e.to.node];
  }
  // Kahn's algorithm, always taking the lowest index available, so the order is stable.
  std::set<int> ready;
  for (int i = 0; i < n; ++i)
    if (in_degree[i] == 0) ready.insert(i);
  std::vector<int> order;
  while (!ready.empty()) {
    const int i = *ready.begin();
    ready.erase(ready.begin());
    order.push_back(i);
    for (int s : successors[i])
      if (--in_degree[s] == 0) ready.insert(s);
  }
  return order;  // shorter than n if a cycle remains; validate reports that
}

// ---------------------------------------------------------------- stage 1: parse

Pipeline PipelineLoader::parse_file(const std::filesystem::path& path, Diagnostics& diagnostics) const {
  std::ifstream stream(path);
  if (!stream) {
    diagnostics.error({path.string(), 0, 0}, "cannot open pipeline file");
    return {};
  }
  std::stringstream text;
  text << stream.rdbuf();
  Pipeline pipeline = parse_text(text.str(), path.string(), diagnostics);
  pipeline.info.file = path;
  return pipeline;
}

Pipeline PipelineLoader::parse_text(const std::string& text, const std::string& file_name,
                                    Diagnostics& diagnostics) const {
  Pipeline pipeline;
  pipeline.info.file = file_name;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    diagnostics.error({file_name, e.mark.line + 1, e.mark.column + 1}, "YAML syntax: " + e.msg);
    return pipeline;
  }
  if (!root.IsMap()) {
    diagnostics.error(location_of(file_name, root), "a pipeline is a YAML map with keys pipeline, nodes and edges");
    return pipeline;
  }
  auto where = [&](const YAML::Node& n) { return location_of(file_name, n); };
  auto read_int = [&](const YAML::Node& n, std::string_view what, int fallback) {
    try {
      return n.as<int>();
    } catch (const YAML::Exception&) {
      diagnostics.error(where(n), fmt::format("'{}' expects an integer, got '{}'", what, n.Scalar()));
      return fallback;
    }
  };

  static const std::set<std::string> known_keys = {
      "pipeline", "description", "scene", "frames", "fps", "resolution", "max_frames_in_flight", "nodes", "edges"};
  for (const auto& entry : root) {
    const std::string key = entry.first.Scalar();
    if (!known_keys.contains(key)) {
      std::vector<std::string_view> names(known_keys.begin(), known_keys.end());
      const std::string_view hint = closest_name(key, names);
      diagnostics.error(where(entry.first), fmt::format("unknown pipeline key '{}'{}", key,
                                                         hint.empty() ? "" : fmt::format("; did you mean '{}'?", hint)));
    }
  }

  PipelineInfo& info = pipeline.info;
  info.name = root["pipeline"] ? root["pipeline"].Scalar()
                               : std::filesystem::path(file_name).stem().string();
  if (const YAML::Node scene = root["scene"]) {
    std::filesystem::path scene_path = scene.Scalar();
    if (scene_path.is_relative()) scene_path = std::filesystem::path(file_name).parent_path() / scene_path;
    info.scene_file = scene_path.lexically_normal();
    std::error_code unusable_name;
    if (!std::filesystem::exists(info.scene_file, unusable_name))
      diagnostics.error(where(scene), fmt::format("scene file '{}' not found (looked for {})", scene.Scalar(),
                                                  info.scene_file.string()));
  }
  if (const YAML::Node frames = root["frames"]) {
    if (frames.IsMap()) {
      info.first_frame = frames["from"] ? read_int(frames["from"], "frames.from", 0) : 0;
      info.last_frame = frames["to"] ? read_int(frames["to"], "frames.to", info.first_frame) : info.first_frame;
    } else {
      info.first_frame = 0;
      info.last_frame = read_int(frames, "frames", 1) - 1;
    }
    if (info.last_frame < info.first_frame || info.first_frame < 0)
      diagnostics.error(where(frames), "'frames' must hold at least one frame, from a non-negative index");
  }
  if (const YAML::Node fps = root["fps"]) {
    try {
      info.fps = fps.as<double>();
    } catch (const YAML::Exception&) {
      info.fps = 0;
    }
    if (!(info.fps > 0 && info.fps <= 240)) diagnostics.error(where(fps), "'fps' must be a number in (0, 240]");
  }
  if (const YAML::Node resolution = root["resolution"]) {
    if (!resolution.IsSequence() || resolution.size() != 2) {
      diagnostics.error(where(resolution), "'resolution' expects [width, height]");
    } else {
      info.width = read_int(resolution[0], "resolution width", 512);
      info.height = read_int(resolution[1], "resolution height", 512);
      if (info.width < 16 || info.height < 16 || info.width > 8192 || info.height > 8192 || info.width % 16 != 0 ||
          info.height % 16 != 0)
        diagnostics.error(where(resolution), fmt::format("resolution {}x{}: width and height must be multiples of "
                                                         "16 (whole macroblocks) between 16 and 8192",
                                                         info.width, info.height));
    }
  }
  if (const YAML::Node in_flight = root["max_frames_in_flight"]) {
    info.max_frames_in_flight = read_int(in_flight, "max_frames_in_flight", 2);
    if (info.max_frames_in_flight < 1 || info.max_frames_in_flight > 16)
      diagnostics.error(where(in_flight), "'max_frames_in_flight' must be between 1 and 16");
  }

  const YAML::Node nodes = root["nodes"];
  if (!nodes || !nodes.IsMap()) {
    diagnostics.error(where(nodes ? nodes : root), "'nodes' must be a map from instance names to {type: ..., ...}");
  } else {
    for (const auto& entry : nodes) {
      NodeInstance instance;
      instance.name = entry.first.Scalar();
      instance.where = where(entry.first);
      if (!valid_identifier(instance.name))
        diagnostics.error(instance.where, fmt::format("node name '{}' must use letters, digits, '_' or '-'", instance.name));
      const YAML::Node body = entry.second;
      if (!body.IsMap() || !body["type"]) {
        diagnostics.error(where(body), fmt::format("node '{}' needs a map with a 'type'", instance.name));
        continue;
      }
      instance.type = body["type"].Scalar();
      // Groups ({n: 12, m: 3}) flatten to dotted names; the descriptor decides at stage 3
      // whether a map is a group or a value (a schedule).
      std::function<void(const YAML::Node&, const std::string&)> collect = [&](const YAML::Node& map,
                                                                            const std::string& prefix) {
        for (const auto& parameter : map) {
          const std::string name = prefix + parameter.first.Scalar();
          if (prefix.empty() && name == "type") continue;
          const bool is_group = parameter.second.IsMap() && !parameter.second["schedule"];
          if (is_group) {
            collect(parameter.second, name + ".");
          } else {
            instance.raw_parameters.push_back({name, parameter.second, where(parameter.first)});
          }
        }
      };
      collect(body, "");
      if (pipeline.find_node(instance.name) >= 0)
        diagnostics.error(instance.where, fmt::format("node '{}' is defined twice", instance.name));
      pipeline.nodes.push_back(std::move(instance));
    }
  }

  const YAML::Node edges = root["edges"];
  if (edges && !edges.IsSequence()) {
    diagnostics.error(where(edges), "'edges' must be a list of \"source -> target\" strings");
  } else if (edges) {
    for (const YAML::Node& entry : edges) {
      const SourceLocation at = where(entry);
      std::vector<std::string> sources, targets;
      int delay = 0;
      if (entry.IsScalar()) {
        std::string text = entry.Scalar();
        // Trailing options: "a -> b {delay: 1}".
        if (const auto brace = text.find('{'); brace != std::string::npos) {
          try {
            const YAML::Node options = YAML::Load(text.substr(brace));
            for (const auto& option : options) {
              if (option.first.Scalar() == "delay") {
                delay = option.second.as<int>();
              } else {
                diagnostics.error(at, fmt::format("unknown edge option '{}' (only 'delay' exists)", option.first.Scalar()));
              }
            }
          } catch (const YAML::Exception& e) {
            diagnostics.error(at, fmt::format("edge options '{}' do not parse: {}", text.substr(brace), e.msg));
          }
          text = text.substr(0, brace);
        }
        const auto arrow = text.find("->");
        if (arrow == std::string::npos || text.find("->", arrow + 2) != std::string::npos) {
          diagnostics.error(at, fmt::format("edge '{}' must have the form \"source -> target\"", entry.Scalar()));
          continue;
        }
        sources = split_endpoints(std::string_view(text).substr(0, arrow));
        targets = split_endpoints(std::string_view(text).substr(arrow + 2));
      } else if (entry.IsMap() && entry["from"] && entry["to"]) {
        sources = split_endpoints(entry["from"].Scalar());
        targets = split_endpoints(entry["to"].Scalar());
        if (entry["delay"]) delay = read_int(entry["delay"], "delay", 0);
      } else if (entry.IsMap() && entry.size() == 1 && entry.begin()->first.Scalar().find("->") != std::string::npos) {
        // `- a -> b {delay: 1}` unquoted is a YAML map ("a -> b {delay" : "1}").
        diagnostics.error(at, fmt::format("edge '{}: ...' has options: quote the whole edge, - \"a -> b {{delay: 1}}\"",
                                          entry.begin()->first.Scalar()));
        continue;
      } else {
        diagnostics.error(at, "an edge is a string \"source -> target\" or a map {from: ..., to: ..., delay: 1}");
        continue;
      }
      if (delay != 0 && delay != 1) {
        diagnostics.error(at, fmt::format("edge delay {} is not supported (0 or 1)", delay));
        delay = 1;
      }
      if (sources.size() > 1 && targets.size() > 1) {
        diagnostics.error(at, "an edge line may fan in (a, b -> c) or fan out (a -> b, c), not both");
        continue;
      }
      for (const std::string& s : sources)
        for (const std::string& t : targets) {
          if (s.empty() || t.empty()) {
            diagnostics.error(at, "empty endpoint in edge");
            continue;
          }
          pipeline.edges.push_back({parse_endpoint(s), parse_endpoint(t), delay, at});
        }
    }
  }
  return pipeline;
}

// ---------------------------------------------------------------- stage 2: create

void PipelineLoader::create(Pipeline& pipeline, Diagnostics& diagnostics) const {
  for (NodeInstance& node : pipeline.nodes) {
    node.descriptor = registry_.find(node.type);
    if (node.descriptor == nullptr) {
      const std::string_view hint = registry_.closest(node.type);
      diagnostics.error(node.where, fmt::format("unknown node type '{}' for node '{}'{}", node.type, node.name,
                                                hint.empty() ? "" : fmt::format("; did you mean '{}'?", hint)));
    }
  }
}

// ---------------------------------------------------------------- stage 3: parameters

namespace {

// Converts one YAML value to the declared kind; returns an error message or "".
std::string convert_scalar(const ParamSpec& spec, const YAML::Node& node, ParamScalar& out) {
  const std::string text = node.IsScalar() ? node.Scalar() : std::string("<") + (node.IsMap() ? "map" : "list") + ">";
  try {
    switch (spec.kind) {
      case ParamKind::integer: {
        if (!node.IsScalar()) return fmt::format("expects an integer, got {}", text);
        const double value = node.as<double>();
        if (std::floor(value) != value || std::abs(value) > 9.0e15) return fmt::format("expects an integer, got '{}'", text);
        out = static_cast<std::int64_t>(value);
        return {};
      }
      case ParamKind::real: {
        if (!node.IsScalar()) return fmt::format("expects a number, got {}", text);
        const double value = node.as<double>();
        if (!std::isfinite(value)) return fmt::format("expects a finite number, got '{}'", text);
        out = value;
        return {};
      }
      case ParamKind::boolean:
        if (!node.IsScalar()) return fmt::format("expects true or false, got {}", text);
        out = node.as<bool>();
        return {};
      case ParamKind::string:
        if (!node.IsScalar()) return fmt::format("expects a string, got {}", text);
        out = node.Scalar();
        return {};
      case ParamKind::choice: {
        if (!node.IsScalar()) return fmt::format("expects one of its choices, got {}", text);
        const std::string value = node.Scalar();
        if (std::find(spec.choices.begin(), spec.choices.end(), value) == spec.choices.end()) {
          std::string choices;
          for (std::string_view c : spec.choices) choices += fmt::format("{}{}", choices.empty() ? "" : ", ", c);
          return fmt::format("is '{}', not one of: {}", value, choices);
        }
        out = value;
        return {};
      }
      case ParamKind::real_list: {
        std::vector<double> values;
        if (node.IsSequence()) {
          for (const YAML::Node& item : node) values.push_back(item.as<double>());
        } else if (node.IsScalar()) {
          values.push_back(node.as<double>());
        } else {
          return "expects a list of numbers";
        }
        out = std::move(values);
        return {};
      }
    }
  } catch (const YAML::Exception&) {
    return fmt::format("expects {} {}, got '{}'", spec.kind == ParamKind::integer ? "an" : "a", to_string(spec.kind), text);
  }
  return "unsupported parameter kind";
}

std::string check_range(const ParamSpec& spec, const ParamScalar& value) {
  auto out_of_range = [&](double v) {
    return v < spec.min || v > spec.max
               ? fmt::format("is {}, outside its range {}..{}", format_scalar(value), spec.min, spec.max)
               : std::string{};
  };
  if (auto* i = std::get_if<std::int64_t>(&value)) return out_of_range(static_cast<double>(*i));
  if (auto* d = std::get_if<double>(&value)) return out_of_range(*d);
  if (auto* l = std::get_if<std::vector<double>>(&value))
    for (double v : *l)
      if (std::string message = out_of_range(v); !message.empty()) return message;
  return {};
}

// Parses a YAML value (constant or {schedule: {frame: value}}) for `spec`.
std::string convert_parameter(const ParamSpec& spec, const YAML::Node& node, ParamValue& out) {
  if (node.IsMap() && node["schedule"]) {
    if (!spec.schedulable) return "does not accept a schedule";
    const YAML::Node steps = node["schedule"];
    if (!steps.IsMap() || steps.size() == 0) return "schedule must map frames to values, {schedule: {0: a, 30: b}}";
    bool first = true;
    for (const auto& step : steps) {
      int frame = 0;
      try {
        frame = step.first.as<int>();
      } catch (const YAML::Exception&) {
        return fmt::format("schedule frame '{}' is not an integer", step.first.Scalar());
      }
      ParamScalar value;
      if (std::string message = convert_scalar(spec, step.second, value); !message.empty()) return message;
      if (std::string message = check_range(spec, value); !message.empty()) return message;
      if (first) out.constant = value;  // before the first step, the first value holds
      first = false;
      out.schedule[frame] = std::move(value);
    }
    return {};
  }
  if (std::string message = convert_scalar(spec, node, out.constant); !message.empty()) return message;
  return check_range(spec, out.constant);
}

}  // namespace

void PipelineLoader::apply_parameters(Pipeline& pipeline, const std::vector<ParameterOverride>& overrides,
                                      Diagnostics& diagnostics) const {
  // Overrides become raw parameters of their node, applied after the file's own values.
  for (const ParameterOverride& o : overrides) {
    const int index = pipeline.find_node(o.instance);
    if (index < 0) {
      diagnostics.error({"<command line>", 0, 0}, fmt::format("--set {}.{}: no node named '{}'", o.instance,
                                                              o.parameter, o.instance));
      continue;
    }
    YAML::Node value;
    try {
      value = YAML::Load(o.value_yaml);
    } catch (const YAML::Exception& e) {
      diagnostics.error({"<command line>", 0, 0}, fmt::format("--set {}.{}: value does not parse: {}", o.instance,
                                                              o.parameter, e.msg));
      continue;
    }
    pipeline.nodes[index].raw_parameters.push_back({o.parameter, value, {"<command line>", 0, 0}});
  }

  for (NodeInstance& node : pipeline.nodes) {
    if (node.descriptor == nullptr) continue;
    NodeSetup& setup = node.setup;
    setup.instance = node.name;
    setup.descriptor = node.descriptor;
    setup.pipeline = &pipeline.info;
    setup.parameters = ParameterSet{};
    std::set<std::string> given;
    for (const RawParameter& raw : node.raw_parameters) {
      const ParamSpec* spec = node.descriptor->find_parameter(raw.name);
      if (spec == nullptr) {
        std::vector<std::string_view> names;
        for (const ParamSpec& p : node.descriptor->parameters) names.push_back(p.name);
        const std::string_view hint = closest_name(raw.name, names);
        diagnostics.error(raw.where, fmt::format("unknown parameter '{}' for node {}{}", raw.name, describe_node(node),
                                                 hint.empty() ? "" : fmt::format("; did you mean '{}'?", hint)));
        continue;
      }
      ParamValue value;
      if (std::string message = convert_parameter(*spec, raw.value, value); !message.empty()) {
        diagnostics.error(raw.where, fmt::format("parameter '{}' of node {} {}", raw.name, describe_node(node), message));
        continue;
      }
      setup.parameters.set(raw.name, std::move(value));
      given.insert(raw.name);
    }
    for (const ParamSpec& spec : node.descriptor->parameters) {
      if (given.contains(std::string(spec.name))) continue;
      if (spec.default_value.empty()) {
        diagnostics.error(node.where, fmt::format("node {} needs parameter '{}' ({})", describe_node(node), spec.name,
                                                  spec.doc));
        continue;
      }
      ParamValue value;
      const std::string message = convert_parameter(spec, YAML::Load(std::string(spec.default_value)), value);
      if (!message.empty())
        throw std::logic_error(fmt::format("default of {}.{} {}", node.type, spec.name, message));
      setup.parameters.set(std::string(spec.name), std::move(value));
    }
  }
}

// ---------------------------------------------------------------- stage 4: link

void PipelineLoader::link(Pipeline& pipeline, Diagnostics& diagnostics) const {
  for (Edge& edge : pipeline.edges) {
    edge.from.node = pipeline.find_node(edge.from.instance);
    edge.to.node = pipeline.find_node(edge.to.instance);
    bool ok = true;
    for (Endpoint* endpoint : {&edge.from, &edge.to}) {
      if (endpoint->node < 0) {
        std::vector<std::string_view> names;
        for (const NodeInstance& n : pipeline.nodes) names.push_back(n.name);
        const std::string_view hint = closest_name(endpoint->instance, names);
        diagnostics.error(edge.where, fmt::format("edge names node '{}', which the pipeline does not define{}",
                                                  endpoint->instance,
                                                  hint.empty() ? "" : fmt::format("; did you mean '{}'?", hint)));
        ok = false;
      } else if (pipeline.nodes[endpoint->node].descriptor == nullptr) {
        ok = false;  // unknown type, reported at stage 2
      }
    }
    if (!ok) continue;
    const NodeInstance& source = pipeline.nodes[edge.from.node];
    const NodeInstance& target = pipeline.nodes[edge.to.node];
    const auto& outputs = source.descriptor->outputs;
    const auto& inputs = target.descriptor->inputs;

    if (!edge.from.port.empty() && source.descriptor->find_output(edge.from.port) == nullptr) {
      diagnostics.error(edge.where, fmt::format("node {} has no output port '{}'; its outputs: {}", describe_node(source),
                                                edge.from.port, port_list(outputs)));
      continue;
    }
    if (!edge.to.port.empty() && target.descriptor->find_input(edge.to.port) == nullptr) {
      diagnostics.error(edge.where, fmt::format("node {} has no input port '{}'; its inputs: {}", describe_node(target),
                                                edge.to.port, port_list(inputs)));
      continue;
    }
    // Candidate (output, input) pairs given what is named; omitted ports resolve by type,
    // ties broken by matching names (port name or source instance name).
    std::vector<std::pair<int, int>> candidates;
    for (int o = 0; o < static_cast<int>(outputs.size()); ++o) {
      if (!edge.from.port.empty() && outputs[o].name != edge.from.port) continue;
      for (int i = 0; i < static_cast<int>(inputs.size()); ++i) {
        if (!edge.to.port.empty() && inputs[i].name != edge.to.port) continue;
        if (edge.from.port.empty() || edge.to.port.empty()) {
          if (outputs[o].type->type != inputs[i].type->type) continue;
        }
        candidates.emplace_back(o, i);
      }
    }
    if (candidates.size() > 1) {
      std::vector<std::pair<int, int>> named;
      for (auto [o, i] : candidates)
        if (inputs[i].name == outputs[o].name || inputs[i].name == source.name) named.emplace_back(o, i);
      if (named.size() == 1) candidates = named;
    }
    const std::string from_text = edge.from.instance + (edge.from.port.empty() ? "" : "." + edge.from.port);
    const std::string to_text = edge.to.instance + (edge.to.port.empty() ? "" : "." + edge.to.port);
    if (candidates.empty()) {
      if (!edge.from.port.empty() && !edge.to.port.empty()) continue;  // cannot happen: explicit ports always pair
      diagnostics.error(edge.where,
                        fmt::format("no port of {} fits {}: outputs {} cannot feed inputs {} (types differ); name the "
                                    "ports",
                                    from_text, to_text, port_list(outputs), port_list(inputs)));
      continue;
    }
    if (candidates.size() > 1) {
      std::string options;
      for (auto [o, i] : candidates)
        options += fmt::format("{}{}.{} -> {}.{}", options.empty() ? "" : ", ", source.name, outputs[o].name,
                               target.name, inputs[i].name);
      diagnostics.error(edge.where, fmt::format("edge {} -> {} is ambiguous ({}); name the ports", from_text, to_text,
                                                options));
      continue;
    }
    const auto [o, i] = candidates.front();
    edge.from.port = outputs[o].name;
    edge.from.port_index = o;
    edge.to.port = inputs[i].name;
    edge.to.port_index = i;
    if (outputs[o].type->type != inputs[i].type->type) {
      diagnostics.error(edge.where, fmt::format("type mismatch: {}.{} ({}) -> {}.{} ({})", source.name, outputs[o].name,
                                                outputs[o].type->name, target.name, inputs[i].name,
                                                inputs[i].type->name));
      edge.to.port_index = -1;
      continue;
    }
    if (edge.delay == 1 && !inputs[i].accepts_delayed) {
      diagnostics.error(edge.where, fmt::format("input {}.{} ({}) takes no delayed edge: it declares no initial value "
                                                "for frame 0",
                                                target.name, inputs[i].name, inputs[i].type->name));
      edge.to.port_index = -1;
    }
  }
}

// ---------------------------------------------------------------- stage 5: validate

void PipelineLoader::validate(Pipeline& pipeline, Diagnostics& diagnostics) const {
  const int n = static_cast<int>(pipeline.nodes.size());
  // One source per input.
  std::map<std::pair<int, int>, const Edge*> source_of;
  for (const Edge& edge : pipeline.edges) {
    if (edge.to.port_index < 0 || edge.from.port_index < 0) continue;
    auto [it, inserted] = source_of.emplace(std::make_pair(edge.to.node, edge.to.port_index), &edge);
    if (!inserted) {
      const Edge& first = *it->second;
      const NodeInstance& target = pipeline.nodes[edge.to.node];
      const PortSpec& port = target.descriptor->inputs[edge.to.port_index];
      diagnostics.error(edge.where,
                        fmt::format("input {}.{} ({}) has two sources: {}.{} (line {}) and {}.{}", target.name,
                                    port.name, port.type->name, first.from.instance, first.from.port, first.where.line,
                                    edge.from.instance, edge.from.port));
    }
  }
  // Required inputs connected.
  for (int i = 0; i < n; ++i) {
    const NodeInstance& node = pipeline.nodes[i];
    if (node.descriptor == nullptr) continue;
    for (int p = 0; p < static_cast<int>(node.descriptor->inputs.size()); ++p) {
      const PortSpec& port = node.descriptor->inputs[p];
      if (!port.optional && !source_of.contains({i, p}))
        diagnostics.error(node.where, fmt::format("required input {}.{} ({}) of node {} is not connected", node.name,
                                                  port.name, port.type->name, describe_node(node)));
    }
  }
  // Cycles through non-delayed edges (Tarjan's strongly connected components).
  {
    std::vector<std::vector<int>> successors(n);
    std::set<int> self_loops;
    for (const Edge& e : pipeline.edges) {
      if (e.delay != 0 || e.from.node < 0 || e.to.node < 0) continue;
      successors[e.from.node].push_back(e.to.node);
      if (e.from.node == e.to.node) self_loops.insert(e.from.node);
    }
    std::vector<int> index(n, -1), low(n, 0), stack;
    std::vector<bool> on_stack(n, false);
    int counter = 0;
    std::function<void(int)> strongconnect = [&](int v) {
      index[v] = low[v] = counter++;
      stack.push_back(v);
      on_stack[v] = true;
      for (int w : successors[v]) {
        if (index[w] < 0) {
          strongconnect(w);
          low[v] = std::min(low[v], low[w]);
        } else if (on_stack[w]) {
          low[v] = std::min(low[v], index[w]);
        }
      }
      if (low[v] == index[v]) {
        std::vector<int> component;
        int w;
        do {
          w = stack.back();
          stack.pop_back();
          on_stack[w] = false;
          component.push_back(w);
        } while (w != v);
        if (component.size() > 1 || self_loops.contains(v)) {
          std::sort(component.begin(), component.end());
          std::string names;
          for (int c : component) names += fmt::format("{}{}", names.empty() ? "" : " -> ", pipeline.nodes[c].name);
          names += " -> " + pipeline.nodes[component.front()].name;
          diagnostics.error(pipeline.nodes[component.front()].where,
                            fmt::format("cycle without a delayed edge: {}; a back-edge needs {{delay: 1}}", names));
        }
      }
    };
    for (int v = 0; v < n; ++v)
      if (index[v] < 0) strongconnect(v);
  }
  record_connected_ports(pipeline);
  // Node types' own cross-parameter checks.
  for (NodeInstance& node : pipeline.nodes) {
    if (node.descriptor == nullptr || node.descriptor->check == nullptr) continue;
    std::vector<ParameterProblem> problems;
    try {
      node.descriptor->check(node.setup, problems);
    } catch (const std::exception& e) {
      problems.push_back({"", e.what()});
    }
    for (const ParameterProblem& problem : problems) {
      SourceLocation where = node.where;
      for (const RawParameter& raw : node.raw_parameters)
        if (raw.name == problem.parameter) where = raw.where;
      diagnostics.error(where, fmt::format("node {}: {}", describe_node(node), problem.message));
    }
  }
  // Something must be written.
  bool has_sink = false;
  for (const NodeInstance& node : pipeline.nodes) has_sink |= node.descriptor != nullptr && node.descriptor->side_effect;
  if (!has_sink && !pipeline.nodes.empty())
    diagnostics.error({pipeline.info.file.string(), 1, 1},
                      "the pipeline has no sink (a node such as mux or stream_sink): it would compute nothing");
}

void PipelineLoader::check_inputs(Pipeline& pipeline, Diagnostics& diagnostics) const {
  for (NodeInstance& node : pipeline.nodes) {
    if (node.descriptor == nullptr || node.descriptor->check_inputs == nullptr) continue;
    std::vector<ParameterProblem> problems;
    try {
      node.descriptor->check_inputs(node.setup, problems);
    } catch (const std::exception& e) {
      problems.push_back({"", e.what()});
    }
    // Worded as instantiate words a constructor's failure: validate and run say the same.
    for (const ParameterProblem& problem : problems)
      diagnostics.error(node.where, fmt::format("node {} cannot start: {}", describe_node(node), problem.message));
  }
}

// ---------------------------------------------------------------- stage 6: instantiate

void PipelineLoader::instantiate(Pipeline& pipeline, OutputFiles* files, Diagnostics& diagnostics,
                                 const Services* services) const {
  const int n = static_cast<int>(pipeline.nodes.size());
  // Keep what reaches a sink, following edges backwards (delayed ones too: a threshold
  // map that only feeds the next frame's shading still matters).
  std::vector<bool> keep(n, false);
  std::vector<int> work;
  for (int i = 0; i < n; ++i)
    if (pipeline.nodes[i].descriptor && pipeline.nodes[i].descriptor->side_effect) {
      keep[i] = true;
      work.push_back(i);
    }
  while (!work.empty()) {
    const int v = work.back();
    work.pop_back();
    for (const Edge& e : pipeline.edges)
      if (e.to.node == v && e.from.node >= 0 && !keep[e.from.node]) {
        keep[e.from.node] = true;
        work.push_back(e.from.node);
      }
  }
  for (int i = 0; i < n; ++i) {
    NodeInstance& node = pipeline.nodes[i];
    node.pruned = !keep[i];
    if (node.pruned) pipeline.notes.push_back(fmt::format("node {} reaches no sink and is pruned", describe_node(node)));
  }
  // Edges to pruned nodes go with them, before any node starts: an output whose only
  // consumers were pruned is unconnected, so its producer can skip computing it.
  std::erase_if(pipeline.edges, [&](const Edge& e) { return pipeline.nodes[e.from.node].pruned || pipeline.nodes[e.to.node].pruned; });
  record_connected_ports(pipeline);
  for (NodeInstance& node : pipeline.nodes) {
    if (node.pruned) continue;
    node.setup.files = files;
    node.setup.services = services;
    try {
      node.node = node.descriptor->create(node.setup);
    } catch (const std::exception& e) {
      diagnostics.error(node.where, fmt::format("node {} cannot start: {}", describe_node(node), e.what()));
    }
  }
}

Pipeline PipelineLoader::load(const std::filesystem::path& path, const std::vector<ParameterOverride>& overrides,
                              OutputFiles* files, bool instantiate_nodes) const {
  Diagnostics diagnostics;
  Pipeline pipeline = parse_file(path, diagnostics);
  create(pipeline, diagnostics);
  apply_parameters(pipeline, overrides, diagnostics);
  link(pipeline, diagnostics);
  validate(pipeline, diagnostics);
  if (!diagnostics.empty()) throw PipelineError(std::move(diagnostics));
  if (instantiate_nodes) {
    instantiate(pipeline, files, diagnostics);
    if (!diagnostics.empty()) throw PipelineError(std::move(diagnostics));
  }
  return pipeline;
}

}  // namespace r2m::graph
