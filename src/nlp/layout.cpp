// The formulation's layout: the variables (base nodes, footholds and swing apexes, force nodes,
// switch times), their bounds, the constraint rows with their bounds, the Jacobian's pattern, the
// task's bounds, and the layout's fingerprint.
//
// Phase timing is a switch time per phase (the time it ends), not a duration: a point of a foot's
// trajectory depends on the start and end of the one phase it lies in, not on every duration
// before it (TOWR's durations make the Jacobian 3.5 times denser), and the durations' sum equals
// the horizon by construction. Each switch time stays within a window about its nominal value that
// is less than half the shortest phase, so phases keep their order without ordering constraints,
// and a row at time t can only fall into the few phases whose windows cover t: the pattern is the
// union over those, computed once (docs/nlp.md).
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "formulation_impl.hpp"
#include "rotations.hpp"

namespace stride::nlp {

void Formulation::Impl::nominal_swings(Swings& swings) const {
  const double move = spec.horizon - 2 * spec.stand_time;
  if (spec.gait == Gait::kTrot) {
    if (spec.steps % 2 != 0) throw std::invalid_argument("nlp: a trot needs an even step count");
    const int slots = spec.steps / 2;
    const double ts = move / slots;
    for (int k = 0; k < slots; ++k) {
      const double a = spec.stand_time + k * ts, b = a + ts;
      const int f0 = k % 2 == 0 ? 0 : 1, f1 = k % 2 == 0 ? 3 : 2;  // LF+RH, then RF+LH
      swings[f0].push_back({a, b});
      swings[f1].push_back({a, b});
    }
  } else {
    const double ts = move / spec.steps;
    const int order[4] = {2, 0, 3, 1};  // LH, LF, RH, RF
    if (spec.walk_start < 0 || spec.walk_start > 3) {
      throw std::invalid_argument("nlp: walk_start " + std::to_string(spec.walk_start) +
                                  " is not a foot of the cycle LH, LF, RH, RF (0..3)");
    }
    for (int k = 0; k < spec.steps; ++k) {
      const double a = spec.stand_time + k * ts;
      swings[order[(k + spec.walk_start) % 4]].push_back({a, a + ts});
    }
  }
}

void Formulation::Impl::build() {
  if (spec.steps < 4 || spec.horizon <= 2 * spec.stand_time) {
    throw std::invalid_argument("nlp: need at least 4 steps and a horizon longer than the stands");
  }
  num_seg = static_cast<int>(std::lround(spec.horizon / spec.dt));
  if (std::abs(num_seg * spec.dt - spec.horizon) > 1e-9) {
    throw std::invalid_argument("nlp: the horizon must be a multiple of dt");
  }
  const bool opt_times = spec.variant == Variant::kFull;

  zero_node = new_node(false, false);
  zero_time = new_time(0.0, false);
  end_time = new_time(spec.horizon, false);
  for (int k = 0; k <= num_seg; ++k) {
    base_lin.push_back(new_node(true, true));
    base_ang.push_back(new_node(true, true));
  }
  counts[0] = n;

  Swings swings;
  nominal_swings(swings);
  if (opt_times) check_timing_window(swings);
  add_feet(swings);
  counts[1] = n - counts[0];
  add_forces();
  counts[2] = n - counts[0] - counts[1];
  add_switch_times();
  counts[3] = n - counts[0] - counts[1] - counts[2];
  assign_categories();
  set_variable_bounds();
  add_rows();
  find_pattern();
}

void Formulation::Impl::check_timing_window(const Swings& swings) const {
  double min_phase = spec.horizon;
  for (int f = 0; f < kNumFeet; ++f) {
    double t = 0.0;
    for (const auto& [a, b] : swings[f]) {
      min_phase = std::min({min_phase, a - t, b - a});
      t = b;
    }
    min_phase = std::min(min_phase, spec.horizon - t);
  }
  if (spec.timing_window > 0.5 * min_phase - 0.02) {
    throw std::invalid_argument("nlp: timing window too wide for the shortest phase");
  }
}

// Feet: stance footholds and swing apexes.
void Formulation::Impl::add_feet(const Swings& swings) {
  const bool fix_feet = spec.variant == Variant::kFixFeet;
  for (int f = 0; f < kNumFeet; ++f) {
    double t = 0.0;
    for (const auto& [a, b] : swings[f]) {
      Phase st;
      st.stance = true;
      st.nominal_t0 = t;
      st.nominal_t1 = a;
      phases[f].push_back(st);
      Phase sw;
      sw.stance = false;
      sw.nominal_t0 = a;
      sw.nominal_t1 = b;
      phases[f].push_back(sw);
      t = b;
    }
    Phase last;
    last.nominal_t0 = t;
    last.nominal_t1 = spec.horizon;
    phases[f].push_back(last);
    for (Phase& ph : phases[f]) {
      if (ph.stance) {
        ph.foot_node = new_node(!fix_feet, false);
        if (!fix_feet) stance_nodes.push_back(ph.foot_node);
      }
    }
    for (int p = 0; p < static_cast<int>(phases[f].size()); ++p) {
      Phase& ph = phases[f][p];
      if (ph.stance) continue;
      ph.foot_node = new_node(false, false);
      const int id = ph.foot_node;
      // Apex: z always free; x, y and their rates free unless the footholds are fixed; z rate 0.
      if (!fix_feet) {
        node_var[id * 6 + 0] = new_var();
        node_var[id * 6 + 1] = new_var();
        node_var[id * 6 + 3] = new_var();
        node_var[id * 6 + 4] = new_var();
      }
      node_var[id * 6 + 2] = new_var();
      ph.prev = phases[f][p - 1].foot_node;
      ph.next = phases[f][p + 1].foot_node;
      apex_nodes.push_back(id);
    }
  }
}

// Forces: 3 polynomials per stance, zero at lift-off and touch-down.
void Formulation::Impl::add_forces() {
  for (int f = 0; f < kNumFeet; ++f) {
    const int np = static_cast<int>(phases[f].size());
    for (int p = 0; p < np; ++p) {
      Phase& ph = phases[f][p];
      if (!ph.stance) continue;
      for (int i = 0; i < 4; ++i) {
        const bool boundary = (i == 0 && p > 0) || (i == 3 && p < np - 1);
        ph.force[i] = boundary ? zero_node : new_node(true, true);
        if (!boundary) force_nodes.push_back(ph.force[i]);
      }
    }
  }
}

// Timing: the switch times between phases (constants unless the variant optimizes them).
void Formulation::Impl::add_switch_times() {
  const bool opt_times = spec.variant == Variant::kFull;
  for (int f = 0; f < kNumFeet; ++f) {
    std::vector<Phase>& ph = phases[f];
    ph.front().t0 = zero_time;
    for (size_t p = 0; p + 1 < ph.size(); ++p) {
      ph[p].t1 = new_time(ph[p].nominal_t1, opt_times);
      ph[p + 1].t0 = ph[p].t1;
    }
    ph.back().t1 = end_time;
  }
}

void Formulation::Impl::assign_categories() {
  category.assign(n, VariableCategory::kTiming);
  var_node.assign(n, -1);
  var_slot.assign(n, -1);
  for (size_t i = 0; i < node_var.size(); ++i) {
    const int v = node_var[i];
    if (v < 0) continue;
    var_node[v] = static_cast<int>(i / 6);
    var_slot[v] = static_cast<int>(i % 6);
    category[v] = v < counts[0]               ? VariableCategory::kBaseLinear
                  : v < counts[0] + counts[1] ? VariableCategory::kFoot
                                              : VariableCategory::kForce;
  }
  for (int id : base_ang) {
    for (int k = 0; k < 6; ++k) category[slot(id, k)] = VariableCategory::kBaseAngular;
  }
}

// Variable bounds (the task's are set in set_task).
void Formulation::Impl::set_variable_bounds() {
  xl = Eigen::VectorXd::Constant(n, -kInf);
  xu = Eigen::VectorXd::Constant(n, kInf);
  for (int id : force_nodes) {
    for (int d = 0; d < 3; ++d) {
      xl[slot(id, d)] = d == 2 ? 0.0 : -robot.max_force;
      xu[slot(id, d)] = robot.max_force;
    }
  }
  for (int f = 0; f < kNumFeet; ++f) {
    const int z = slot(phases[f].back().foot_node, 2);
    if (z >= 0) xl[z] = spec.final_foothold_min_z;
  }
  for (size_t i = 0; i < time_var.size(); ++i) {
    if (time_var[i] < 0) continue;
    xl[time_var[i]] = time_lo[i];
    xu[time_var[i]] = time_hi[i];
  }
}

void Formulation::Impl::add_rows() {
  const int npts = num_seg + 1;
  auto block = [&](const std::string& name, int count) {
    blocks.push_back({name, m, count});
    m += count;
  };
  block("dynamics", 12 * num_seg);
  block("kinematic_box", 3 * kNumFeet * npts);
  block("base_clearance", kNumFeet * npts);
  block("terrain", static_cast<int>(stance_nodes.size()));
  block("swing_clearance", 2 * static_cast<int>(apex_nodes.size()));
  block("friction", 4 * static_cast<int>(force_nodes.size()));
  // Inner Bezier control points of every force segment whose end node is not the zero node.
  for (int f = 0; f < kNumFeet; ++f) {
    for (const Phase& ph : phases[f]) {
      if (!ph.stance) continue;
      for (int i = 0; i < 3; ++i) {
        if (ph.force[i] != zero_node) ++num_hull;
        if (ph.force[i + 1] != zero_node) ++num_hull;
      }
    }
  }
  block("force_hull", 5 * num_hull);
  gl = Eigen::VectorXd::Zero(m);
  gu = Eigen::VectorXd::Zero(m);
  {
    int r = blocks[1].first;
    for (int k = 0; k < npts * kNumFeet; ++k) {
      for (int d = 0; d < 3; ++d, ++r) {
        // The horizontal caps shape where the plan puts its feet; with the footholds fixed (the
        // heuristic's even spacing) the robot's x, y apply (capped, a 1.5 m task's fixed steps
        // do not fit); the height's cap holds for every variant.
        const bool fixed_steps = d < 2 && spec.variant == Variant::kFixFeet;
        const bool capped = spec.box_half_max[d] > 0.0 && !fixed_steps;
        const double half =
            capped ? std::min(robot.box_half[d], spec.box_half_max[d]) : robot.box_half[d];
        gl[r] = -half;
        gu[r] = half;
      }
    }
    for (int i = 0; i < blocks[2].count; ++i) {
      gl[blocks[2].first + i] = spec.base_clearance;
      gu[blocks[2].first + i] = kInf;
    }
    for (int i = 0; i < blocks[4].count; ++i) {
      gl[blocks[4].first + i] = spec.swing_clearance;
      gu[blocks[4].first + i] = kInf;
    }
    for (int i = 0; i < blocks[5].count; ++i) {
      gl[blocks[5].first + i] = -kInf;
      gu[blocks[5].first + i] = 0.0;
    }
    for (int i = 0; i < blocks[6].count; ++i) {
      gl[blocks[6].first + i] = -kInf;
      gu[blocks[6].first + i] = i % 5 == 4 ? robot.max_force : 0.0;
    }
  }
}

// Pattern: one structural pass over every row with every candidate phase.
void Formulation::Impl::find_pattern() {
  Task t0;
  t0.goal = Eigen::Vector3d(1.0, 0.0, 0.0);
  task = t0;
  Eigen::VectorXd x(n);
  building.assign(m, {});
  structure = true;
  acc.assign(static_cast<size_t>(6) * n, 0.0);
  g_scratch.assign(m, 0.0);
  grad_scratch.assign(n, 0.0);
  x_scratch = Eigen::VectorXd::Zero(n);
  x.setZero();
  // The pattern pass runs at a generic point: every node value a distinct non-zero number (so that
  // rotations, cross products and their derivatives have no accidental zeros and a zero product
  // in add_lin is a structural one), the times at their nominal values (the terms that move with
  // them are kept whatever their value). The values are put back afterwards.
  const std::vector<double> saved = node_val;
  for (size_t i = 0; i < node_val.size(); ++i) {
    if (static_cast<int>(i / 6) == zero_node) continue;
    const double u = std::sin(12.9898 * static_cast<double>(i + 1)) * 43758.5453;
    node_val[i] = 0.2 + 0.6 * (u - std::floor(u));
  }
  eval_rows(x.data(), nullptr, reinterpret_cast<double*>(1));
  node_val = saved;
  structure = false;
  row_ptr.assign(m + 1, 0);
  for (int r = 0; r < m; ++r) {
    std::vector<int>& c = building[r];
    std::sort(c.begin(), c.end());
    c.erase(std::unique(c.begin(), c.end()), c.end());
    row_ptr[r + 1] = row_ptr[r] + static_cast<int>(c.size());
    for (int col : c) {
      cols.push_back(col);
      rows_of_entry.push_back(r);
    }
  }
  building.clear();
  building.shrink_to_fit();
}

void Formulation::set_task(const Task& task) {
  unpin();
  Impl& s = *impl_;
  s.task = task;
  const double hc = s.robot.com_height();
  auto fix = [&](int node, int k, double v) {
    const int var = s.slot(node, k);
    if (var >= 0) s.xl[var] = s.xu[var] = v;
  };
  const Eigen::Vector3d ends[2] = {task.start, task.goal};
  const int nodes[2] = {0, s.num_seg};
  for (int i = 0; i < 2; ++i) {
    const double z = s.map.smooth_height(ends[i].x(), ends[i].y()) + hc;
    const int lin = s.base_lin[nodes[i]], ang = s.base_ang[nodes[i]];
    fix(lin, 0, ends[i].x());
    fix(lin, 1, ends[i].y());
    fix(lin, 2, z);
    fix(ang, 0, 0.0);
    fix(ang, 1, 0.0);
    fix(ang, 2, ends[i].z());
    for (int k = 3; k < 6; ++k) {
      fix(lin, k, 0.0);
      fix(ang, k, 0.0);
    }
  }
  // The feet start where they stand: nominal stance under the start pose.
  const Eigen::Matrix3d rz = yaw_rotation(task.start.z());
  for (int f = 0; f < kNumFeet; ++f) {
    const int id = s.phases[f].front().foot_node;
    const Eigen::Vector3d p =
        Eigen::Vector3d(task.start.x(), task.start.y(), 0) + rz * s.robot.nominal_foot[f];
    fix(id, 0, p.x());
    fix(id, 1, p.y());
  }
  if (s.spec.variant == Variant::kFixFeet) {
    // Fixed footholds and apex x, y: take them from the heuristic (stored in the constants).
    heuristic(s.x_scratch);
  }
}

std::uint64_t Formulation::layout_hash() const {
  const Impl& s = *impl_;
  std::uint64_t h = 14695981039346656037ull;  // FNV-1a, 64 bit
  auto mix = [&h](std::int64_t v) {
    for (int b = 0; b < 8; ++b) {
      h ^= static_cast<std::uint64_t>(v >> (8 * b)) & 0xffu;
      h *= 1099511628211ull;
    }
  };
  auto mix_real = [&mix](double v) { mix(std::llround(v * 1e6)); };
  mix(static_cast<int>(s.spec.gait));
  mix(static_cast<int>(s.spec.env));
  mix(static_cast<int>(s.spec.variant));
  mix(s.spec.steps);
  mix_real(s.spec.horizon);
  mix_real(s.spec.dt);
  mix_real(s.spec.stand_time);
  mix_real(s.spec.timing_window);
  // Mixed only when not the default, so that the hashes of weights trained before it stay valid.
  if (s.spec.walk_start != 0) mix(1000 + s.spec.walk_start);
  mix(s.n);
  mix(s.m);
  for (int v = 0; v < s.n; ++v) {
    mix(static_cast<int>(s.category[v]));
    mix(s.var_slot[v]);
  }
  return h;
}

}  // namespace stride::nlp
