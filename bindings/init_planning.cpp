// Bindings of the IGV-RRT planner (cpp/igv/planning/): convert numpy layers to views and forward.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>
#include <type_traits>

#include "igv/mapping/info_gain_map.hpp"
#include "igv/planning/planner.hpp"
#include "igv/planning/planner_config.hpp"
#include "numpy_checks.hpp"

namespace py = pybind11;
using igv::bindings::ArrayArg;
using igv::bindings::CArray;
using igv::bindings::require_shape;
using igv::bindings::to_array;
namespace ip = igv::planning;

namespace {

template <typename T>
ip::GridView<T> view_of(const CArray<T>& a, const char* name) {
  require_shape(a, name, {-1, -1}, "a (H, W) array on the planner grid");
  return {a.data(), static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1))};
}

py::array_t<double> points_array(const std::vector<Eigen::Vector2d>& pts) {
  py::array_t<double> out({static_cast<py::ssize_t>(pts.size()), py::ssize_t{2}});
  auto o = out.mutable_unchecked<2>();
  for (std::size_t i = 0; i < pts.size(); ++i) {
    o(i, 0) = pts[i].x();
    o(i, 1) = pts[i].y();
  }
  return out;
}

// Python's name for the builtin type of a field: the pydantic model declares its fields with it.
template <typename T>
const char* python_type_name() {
  if constexpr (std::is_same_v<T, bool>) {
    return "bool";
  } else if constexpr (std::is_integral_v<T>) {
    return "int";
  } else {
    static_assert(std::is_floating_point_v<T>, "PlannerConfig fields are bool, integers or floats");
    return "float";
  }
}

// (name, type, default, description) per field, in declaration order; the defaults are read from a
// default-constructed struct, so they are the C++ ones.
py::list config_fields() {
  const ip::PlannerConfig defaults;
  const py::module_ builtins = py::module_::import("builtins");
  py::list fields;
#define IGV_FIELD_INFO(type, name, value, description) \
  fields.append(py::make_tuple(#name, builtins.attr(python_type_name<type>()), defaults.name, description));
  IGV_PLANNER_CONFIG_FIELDS(IGV_FIELD_INFO)
#undef IGV_FIELD_INFO
  return fields;
}

void bind_config(py::module_& m) {
  py::class_<ip::PlannerConfig> config(m, "PlannerConfig",
                                       "IGV-RRT parameters (see cpp/igv/planning/planner_config.hpp).");
  config.def(py::init<>());
#define IGV_BIND_FIELD(type, name, value, description) \
  config.def_readwrite(#name, &ip::PlannerConfig::name, description);
  IGV_PLANNER_CONFIG_FIELDS(IGV_BIND_FIELD)
#undef IGV_BIND_FIELD
  config.def_static("fields", &config_fields,
                    "[(name, type, default, description)] of every field, in declaration order.");
  config.def("validate", &ip::PlannerConfig::validate, "Raises ValueError naming the first bad field.");
}

void bind_result(py::module_& m) {
  py::enum_<ip::PlanMode>(m, "PlanMode")
      .value("IDLE", ip::PlanMode::kIdle)
      .value("LOCAL", ip::PlanMode::kLocal)
      .value("GLOBAL_FALLBACK", ip::PlanMode::kGlobalFallback)
      .value("ESCAPE", ip::PlanMode::kEscape);

  py::class_<ip::UtilityTerms>(m, "UtilityTerms", "eq. (10) terms of the chosen node.")
      .def_readonly("utility", &ip::UtilityTerms::utility)
      .def_readonly("distance", &ip::UtilityTerms::distance)
      .def_readonly("entropy", &ip::UtilityTerms::entropy)
      .def_readonly("semantic", &ip::UtilityTerms::semantic)
      .def_readonly("raw_entropy", &ip::UtilityTerms::raw_entropy)
      .def_readonly("raw_semantic", &ip::UtilityTerms::raw_semantic)
      .def_readonly("explored", &ip::UtilityTerms::explored)
      .def_readonly("gated", &ip::UtilityTerms::gated);

  py::class_<ip::PlanResult>(m, "PlanResult", "One planning cycle's decision.")
      .def_readonly("mode", &ip::PlanResult::mode)
      .def_property_readonly(
          "sub_goal",
          [](const ip::PlanResult& r) { return py::make_tuple(r.sub_goal.x, r.sub_goal.y, r.sub_goal.yaw); })
      .def_property_readonly(
          "path", [](const ip::PlanResult& r) { return points_array(r.path); }, "(M, 2) robot -> sub-goal")
      .def_property_readonly(
          "prefix", [](const ip::PlanResult& r) { return points_array(r.prefix); },
          "(K, 2) the first prefix_length metres of path")
      .def_readonly("terms", &ip::PlanResult::terms)
      .def_readonly("tree_size", &ip::PlanResult::tree_size)
      .def_readonly("graph_vertices", &ip::PlanResult::graph_vertices)
      .def_readonly("valid_subgoals", &ip::PlanResult::valid_subgoals)
      .def_readonly("gain_queries", &ip::PlanResult::gain_queries,
                    "IGM disc queries this cycle (candidates whose E, S the map left unchanged reuse theirs)")
      .def_readonly("escape_sector", &ip::PlanResult::escape_sector)
      .def_property_readonly("sector_counts",
                             [](const ip::PlanResult& r) {
                               py::array_t<int> a(8);
                               std::copy(r.sector_counts.begin(), r.sector_counts.end(), a.mutable_data());
                               return a;
                             })
      .def_readonly("cycle_ms", &ip::PlanResult::cycle_ms)
      .def_readonly("upkeep_ms", &ip::PlanResult::upkeep_ms)
      .def_readonly("expand_ms", &ip::PlanResult::expand_ms)
      .def_readonly("graph_ms", &ip::PlanResult::graph_ms)
      .def_readonly("select_ms", &ip::PlanResult::select_ms);
}

// An optional layer converted by to_array (empty when None).
template <typename T>
std::optional<CArray<T>> optional_array(const std::optional<ArrayArg<T>>& arg, const char* name) {
  if (!arg) return std::nullopt;
  return to_array(*arg, name);
}

ip::PlanResult plan(ip::IgvPlanner& self, const igv::mapping::Grid2D& grid,
                    const ArrayArg<std::uint8_t>& navigable_arg, const ArrayArg<double>& robot_arg,
                    const std::optional<ArrayArg<std::uint8_t>>& explored_arg,
                    const std::optional<ArrayArg<std::int8_t>>& occupancy_arg,
                    const std::optional<ArrayArg<float>>& vlm_value_arg, const igv::mapping::InfoGainMap* igm,
                    const std::optional<ArrayArg<int>>& frontiers_arg) {
  // Converted (and their dtype/values checked) before anything is used; they stay referenced by this
  // frame while the GIL is released.
  const CArray<std::uint8_t> navigable = to_array(navigable_arg, "navigable");
  const CArray<double> robot = to_array(robot_arg, "robot");
  const auto explored = optional_array(explored_arg, "explored");
  const auto occupancy = optional_array(occupancy_arg, "occupancy");
  const auto vlm_value = optional_array(vlm_value_arg, "vlm_value");
  const auto frontiers = optional_array(frontiers_arg, "frontiers");
  require_shape(robot, "robot", {3}, "(3,) float64 (x, y, yaw)");
  ip::PlannerInputs in;
  in.grid = &grid;
  in.navigable = view_of(navigable, "navigable");
  if (explored) in.explored = view_of(*explored, "explored");
  if (occupancy) in.occupancy = view_of(*occupancy, "occupancy");
  if (vlm_value) in.vlm_value = view_of(*vlm_value, "vlm_value");
  in.igm = igm;
  if (frontiers) {
    require_shape(*frontiers, "frontiers", {-1, 2}, "(N, 2) int (row, col)");
    auto f = frontiers->unchecked<2>();
    in.frontiers.resize(f.shape(0));
    for (py::ssize_t i = 0; i < f.shape(0); ++i) in.frontiers[i] = {f(i, 0), f(i, 1)};
  }
  in.robot = {robot.at(0), robot.at(1), robot.at(2)};
  // The arrays stay referenced by this frame while the GIL is released.
  py::gil_scoped_release release;
  return self.plan(in);
}

py::dict tree_arrays(const ip::IgvPlanner& self) {
  const ip::RrtTree& t = self.tree();
  const std::vector<int> ids = t.alive_ids();
  std::vector<int> compact(t.capacity(), -1);
  for (std::size_t i = 0; i < ids.size(); ++i) compact[ids[i]] = static_cast<int>(i);
  const auto n = static_cast<py::ssize_t>(ids.size());
  py::array_t<double> pose({n, py::ssize_t{3}});
  py::array_t<int> parent(n);
  py::array_t<double> cost(n), edge_cost(n), utility(n);
  auto p = pose.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const ip::TreeNode& node = t.node(ids[i]);
    p(i, 0) = node.pose.x;
    p(i, 1) = node.pose.y;
    p(i, 2) = node.pose.yaw;
    parent.mutable_at(i) = node.parent >= 0 ? compact[node.parent] : -1;
    cost.mutable_at(i) = node.cost;
    edge_cost.mutable_at(i) = node.edge_cost;
    utility.mutable_at(i) = node.utility;
  }
  py::dict d;
  d["pose"] = pose;
  d["parent"] = parent;
  d["cost"] = cost;
  d["edge_cost"] = edge_cost;
  d["utility"] = utility;
  d["root"] = t.empty() ? -1 : compact[t.root()];
  return d;
}

py::dict graph_arrays(const ip::IgvPlanner& self) {
  const ip::GlobalGraph& g = self.graph();
  std::vector<Eigen::Vector2d> vertices;
  std::vector<std::array<int, 2>> edges;
  for (int v = 0; v < g.vertex_count(); ++v) {
    vertices.push_back(g.position(v));
    for (const auto& e : g.edges(v)) {
      if (e.to > v) edges.push_back({v, e.to});
    }
  }
  py::array_t<int> e({static_cast<py::ssize_t>(edges.size()), py::ssize_t{2}});
  auto ea = e.mutable_unchecked<2>();
  for (std::size_t i = 0; i < edges.size(); ++i) {
    ea(i, 0) = edges[i][0];
    ea(i, 1) = edges[i][1];
  }
  py::dict d;
  d["vertices"] = points_array(vertices);
  d["edges"] = e;
  return d;
}

}  // namespace

void init_planning(py::module_& m) {
  bind_config(m);
  bind_result(m);
  py::class_<ip::IgvPlanner>(m, "IgvPlanner", "IGV-RRT: one plan() call per decision step (paper Sec. II-C).")
      .def(py::init<const ip::PlannerConfig&>(), py::arg("config") = ip::PlannerConfig{})
      .def("plan", &plan, py::arg("grid"), py::arg("navigable"), py::arg("robot"), py::kw_only(),
           py::arg("explored") = py::none(), py::arg("occupancy") = py::none(),
           py::arg("vlm_value") = py::none(), py::arg("igm") = py::none(), py::arg("frontiers") = py::none(),
           "One cycle. Layers are (H, W) arrays on `grid` (navigable uint8, explored uint8, occupancy int8, "
           "vlm_value float32); igm an InfoGainMap refreshed with the same M_exp and V_t; robot (x, y, yaw). "
           "Releases the GIL.")
      .def("reset", &ip::IgvPlanner::reset)
      .def_property_readonly("config", &ip::IgvPlanner::config)
      .def_property_readonly("cycles", &ip::IgvPlanner::cycles)
      .def_property(
          "incremental_gains", &ip::IgvPlanner::incremental_gains, &ip::IgvPlanner::set_incremental_gains,
          "True (default): E, S of tree nodes are kept while the map leaves them unchanged (exact); "
          "False: every candidate is re-queried each cycle (the reference; same results)")
      .def_property_readonly("tree_size", [](const ip::IgvPlanner& p) { return p.tree().size(); })
      .def("tree", &tree_arrays,
           "dict of arrays: pose (N, 3), parent (N,) (-1 for the root), cost, edge_cost, utility (N,), root "
           "index")
      .def("graph", &graph_arrays, "dict of arrays: vertices (V, 2), edges (E, 2) vertex indices")
      .def(
          "check_invariants", [](const ip::IgvPlanner& p) { return p.tree().check_invariants(nullptr); },
          "'' when the tree's structural invariants hold, else the first violation");
  m.def(
      "mode_name", [](ip::PlanMode mode) { return std::string(ip::to_string(mode)); }, py::arg("mode"));
}
