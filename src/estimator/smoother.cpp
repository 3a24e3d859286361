// The Ceres fixed-lag smoother. See include/stride/estimator/smoother.hpp; the factors are in
// src/estimator/smoother_factors.hpp.
#include "stride/estimator/smoother.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <deque>
#include <map>
#include <memory>
#include <thread>

#include "lie.hpp"
#include "smoother_factors.hpp"
#include "smoother_prior.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/core/spsc_ring.hpp"
#include "stride/core/triple_buffer.hpp"
#include "stride/estimator/leg_kinematics.hpp"
#include "stride/model/geometry.hpp"

namespace stride::estimator {
namespace {

constexpr int kLegs = core::kNumLegs;
const Eigen::Vector3d kGravity(0.0, 0.0, -9.81);

struct Keyframe {
  std::int64_t stamp_ns = 0;
  double p[3] = {0, 0, 0}, q[4] = {0, 0, 0, 1}, v[3] = {0, 0, 0}, b[6] = {0, 0, 0, 0, 0, 0};
  detail::Preintegration pre;  // from the previous keyframe to this one
  std::array<int, kLegs> landmark{-1, -1, -1, -1};
  std::array<Eigen::Vector3d, kLegs> y{}, rolled{};
  std::array<Eigen::Matrix3d, kLegs> leg_cov{};
  FilterSnapshot filter;
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();  // the tick's last rate sample

  detail::GaugeFactor gauge{};

  std::vector<detail::PriorBlock> blocks() {
    using B = detail::PriorBlock;
    return {{p, 3, B::kPoint}, {q, 4, B::kRotation}, {v, 3, B::kVector}, {b, 6, B::kBias}};
  }
  // The gauge's reference: this keyframe's position and orientation now.
  void gauge_here() {
    std::copy(p, p + 3, gauge.p0);
    std::copy(q, q + 4, gauge.q0);
  }
  Eigen::Matrix3d rotation() const {
    return Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
  }
  SmoothedKeyframe smoothed() const {
    SmoothedKeyframe s;
    s.stamp_ns = stamp_ns;
    s.position = Eigen::Vector3d(p[0], p[1], p[2]);
    s.rotation = rotation();
    s.velocity = Eigen::Vector3d(v[0], v[1], v[2]);
    s.gyro_bias = Eigen::Vector3d(b[0], b[1], b[2]);
    s.accel_bias = Eigen::Vector3d(b[3], b[4], b[5]);
    s.omega = gyro - s.gyro_bias;
    return s;
  }
};

}  // namespace

SmootherParams smoother_params_for(const config::Board& board) {
  SmootherParams p;
  p.gyro_noise = board.imu.gyro_noise_density;
  p.accel_noise = board.imu.accel_noise_density;
  p.gyro_bias_walk = board.imu.gyro_bias_random_walk;
  p.accel_bias_walk = board.imu.accel_bias_random_walk;
  p.joint_latency_s = 1.0 / board.control_rate_hz;
  p.keyframe_every_ticks = static_cast<int>(std::lround(board.control_rate_hz / 20.0));
  return p;
}

struct FixedLagSmoother::Impl {
  Impl(const model::Model& m, const SmootherParams& p, const config::Pose& imu_in_base)
      : model(m), params(p), imu_in_base(imu_in_base), legs(m, imu_in_base), rolling_legs(m, imu_in_base) {
    for (int leg = 0; leg < kLegs; ++leg) foot_radius[leg] = p.rolling_feet ? m.foot_radius[leg] : 0.0;
  }

  const model::Model& model;
  SmootherParams params;
  config::Pose imu_in_base;
  LegKinematics legs;
  // The shanks' rates for the rolling from the angles' change, not the drives' qd: a constant qd
  // offset (0.016 rad/s per joint in the PD stand's replies) would roll a minute's stance 5 cm.
  LegKinematics rolling_legs;
  core::JointState last_joints;
  bool have_joints = false;
  std::array<double, kLegs> foot_radius{};

  core::SpscRing<SmootherInput, kInputCapacity> ring;
  core::TripleBuffer<Correction> corrections;
  core::TripleBuffer<SmootherStats> stats_out;
  core::TripleBuffer<SmoothedKeyframe> latest_out;
  std::atomic<bool> have_latest{false};

  std::thread thread;
  std::atomic<bool> run{false};
  // Lockstep: inputs pushed and inputs the thread has taken in (and solved on), for sync().
  bool lockstep = false;
  std::atomic<std::uint64_t> pushed{0};
  std::mutex sync_mutex;  // simulation only: sync() waits on it, with a limit
  std::condition_variable synced;
  std::uint64_t processed = 0;  // guarded by sync_mutex
  bool gave_up = false;         // a sync() waited past its limit: lockstep ended
  std::uint64_t popped = 0;  // the thread's

  // The smoother thread's state.
  std::deque<Keyframe> window;
  std::map<int, std::array<double, 3>> landmarks;  // stable addresses for Ceres
  std::array<int, kLegs> current_landmark{-1, -1, -1, -1};
  std::array<Eigen::Vector3d, kLegs> rolled{};
  int next_landmark = 0;
  detail::Preintegration pre;
  std::int64_t last_imu_ns = 0, last_tick_ns = 0;
  bool have_imu = false, have_tick = false;
  int ticks_since_keyframe = 0;
  std::uint64_t correction_seq = 0;
  SmootherStats stats;
  double solve_ms_sum = 0.0;
  std::vector<SmoothedKeyframe> trajectory;
  // What the keyframes that left the window knew (the first: the filter's state).
  detail::MarginalPrior prior;

  void ingest(const SmootherInput& in, bool* added);
  void add_keyframe(const SmootherInput& in);
  void drop_oldest();
  void marginalize_oldest();
  Eigen::VectorXd anchor_sigma() const;
  void solve();
  int process();
};

void FixedLagSmoother::Impl::ingest(const SmootherInput& in, bool* added) {
  ++stats.ticks;
  const TickInput& t = in.tick;
  const double tick_dt = have_tick ? std::clamp((t.t_ns - last_tick_ns) * 1e-9, 0.0, 0.05) : 0.0;
  last_tick_ns = t.t_ns;
  have_tick = true;
  for (int k = 0; k < t.num_imu; ++k) {
    const core::ImuSample& s = t.imu[k];
    if (have_imu && !window.empty()) {
      const double dt = static_cast<double>(s.device_time_ns - last_imu_ns) * 1e-9;
      if (dt > 0.0 && dt < 0.05) {
        pre.integrate(Eigen::Map<const Eigen::Vector3d>(s.angular_velocity),
                      Eigen::Map<const Eigen::Vector3d>(s.specific_force), dt, params.gyro_noise,
                      params.accel_noise);
      }
    }
    if (!have_imu || s.device_time_ns > last_imu_ns) last_imu_ns = s.device_time_ns;
    have_imu = true;
  }
  legs.compute(t.joints, params.joint_latency_s);
  core::JointState from_angles = t.joints;
  for (int j = 0; j < model::kNj; ++j) {
    from_angles.qd[j] = have_joints && tick_dt > 0.0 && last_joints.valid[j] && t.joints.valid[j]
                            ? (t.joints.q[j] - last_joints.q[j]) / tick_dt
                            : 0.0;
  }
  rolling_legs.compute(from_angles, 0.0);
  last_joints = t.joints;
  have_joints = true;
  // A standing foot's centre rolls; a foot that lifts ends its landmark.
  const Eigen::Matrix3d r_f = Eigen::Quaterniond(in.filter.quaternion_xyzw[3], in.filter.quaternion_xyzw[0],
                                                 in.filter.quaternion_xyzw[1], in.filter.quaternion_xyzw[2])
                                  .normalized()
                                  .toRotationMatrix();
  const Eigen::Vector3d gyro = t.num_imu > 0 ? Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(t.imu[t.num_imu - 1].angular_velocity))
                                             : Eigen::Vector3d::Zero();
  for (int leg = 0; leg < kLegs; ++leg) {
    if (!t.contacts.stance[leg] || !LegKinematics::leg_valid(model, t.joints, leg)) {
      current_landmark[leg] = -1;
      rolled[leg].setZero();
      continue;
    }
    if (current_landmark[leg] >= 0 && tick_dt > 0.0) {
      const Eigen::Vector3d omega = r_f * (gyro + rolling_legs.shank_omega(leg));
      rolled[leg] += omega.cross(Eigen::Vector3d(0.0, 0.0, foot_radius[leg])) * tick_dt;
    }
  }
  if (window.empty()) {
    if (!in.filter.valid) return;
    add_keyframe(in);
    *added = true;
    return;
  }
  if (++ticks_since_keyframe >= params.keyframe_every_ticks) {
    add_keyframe(in);
    *added = true;
  }
}

void FixedLagSmoother::Impl::add_keyframe(const SmootherInput& in) {
  Keyframe k;
  k.stamp_ns = in.tick.t_ns;
  k.filter = in.filter;
  if (in.tick.num_imu > 0) {
    k.gyro = Eigen::Map<const Eigen::Vector3d>(in.tick.imu[in.tick.num_imu - 1].angular_velocity);
  }
  if (window.empty()) {
    for (int i = 0; i < 3; ++i) {
      k.p[i] = in.filter.position[i];
      k.v[i] = in.filter.velocity[i];
    }
    for (int i = 0; i < 4; ++i) k.q[i] = in.filter.quaternion_xyzw[i];
    for (int i = 0; i < 6; ++i) k.b[i] = in.filter.bias[i];
  } else {
    // The guess: the previous keyframe's smoothed state carried by the preintegration.
    const Keyframe& prev = window.back();
    const Eigen::Matrix3d ri = prev.rotation();
    const Eigen::Vector3d pi(prev.p[0], prev.p[1], prev.p[2]), vi(prev.v[0], prev.v[1], prev.v[2]);
    const double dt = pre.dt;
    const Eigen::Vector3d pj = pi + vi * dt + 0.5 * kGravity * dt * dt + ri * pre.d_p;
    const Eigen::Vector3d vj = vi + kGravity * dt + ri * pre.d_v;
    const Eigen::Quaterniond qj(ri * pre.d_r);
    for (int i = 0; i < 3; ++i) {
      k.p[i] = pj[i];
      k.v[i] = vj[i];
    }
    k.q[0] = qj.x();
    k.q[1] = qj.y();
    k.q[2] = qj.z();
    k.q[3] = qj.w();
    for (int i = 0; i < 6; ++i) k.b[i] = prev.b[i];
    k.pre = pre;
  }
  const Eigen::Matrix3d r = k.rotation();
  const Eigen::Vector3d p(k.p[0], k.p[1], k.p[2]);
  const double enc = params.encoder_noise_rad * params.encoder_noise_rad;
  const double kin = params.kinematics_noise_m * params.kinematics_noise_m;
  for (int leg = 0; leg < kLegs; ++leg) {
    if (!in.tick.contacts.stance[leg] || !LegKinematics::leg_valid(model, in.tick.joints, leg)) continue;
    if (current_landmark[leg] < 0) {
      // Touchdown (or the first keyframe): the foot's landmark starts where the keyframe sees it.
      current_landmark[leg] = next_landmark++;
      const Eigen::Vector3d f = p + r * legs.foot(leg);
      landmarks[current_landmark[leg]] = {f.x(), f.y(), f.z()};
      rolled[leg].setZero();
    }
    k.landmark[leg] = current_landmark[leg];
    k.y[leg] = legs.foot(leg);
    k.rolled[leg] = rolled[leg];
    k.leg_cov[leg] = enc * legs.jacobian(leg) * legs.jacobian(leg).transpose() +
                     kin * Eigen::Matrix3d::Identity();
  }
  const bool first = window.empty();
  window.push_back(k);
  if (first) {  // the filter's state
    window.front().gauge_here();
    prior.reset(window.front().blocks(), anchor_sigma());
  }
  pre.reset(Eigen::Vector3d(k.b[0], k.b[1], k.b[2]), Eigen::Vector3d(k.b[3], k.b[4], k.b[5]));
  ticks_since_keyframe = 0;
  ++stats.keyframes;
  while (static_cast<int>(window.size()) > params.window_keyframes) drop_oldest();
}

// The first prior's standard deviations (tangent order: position, rotation about the world's x,
// y, z, velocity, gyro bias, accelerometer bias).
Eigen::VectorXd FixedLagSmoother::Impl::anchor_sigma() const {
  Eigen::VectorXd sigma(15);
  sigma << Eigen::Vector3d::Constant(params.anchor_position_m), params.anchor_tilt_rad, params.anchor_tilt_rad,
      params.anchor_yaw_rad, Eigen::Vector3d::Constant(params.anchor_velocity_m_s),
      Eigen::Vector3d::Constant(params.anchor_gyro_bias), Eigen::Vector3d::Constant(params.anchor_accel_bias);
  return sigma;
}

void FixedLagSmoother::Impl::marginalize_oldest() {
  Keyframe& k0 = window[0];
  Keyframe& k1 = window[1];
  // The factors the oldest keyframe leaves: the IMU's to the next one, its stance feet's (as solve()
  // adds them).
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  std::vector<detail::LinearizedFactor> factors;
  costs.emplace_back(detail::ImuFactor::create(k1.pre, kGravity, params.gyro_bias_walk, params.accel_bias_walk));
  factors.push_back({costs.back().get(), nullptr, {k0.p, k0.q, k0.v, k0.b, k1.p, k1.q, k1.v, k1.b}});
  const ceres::CauchyLoss cauchy(params.cauchy_scale);
  std::vector<int> ids;
  for (int leg = 0; leg < kLegs; ++leg) {
    auto it = k0.landmark[leg] >= 0 ? landmarks.find(k0.landmark[leg]) : landmarks.end();
    if (it == landmarks.end()) continue;
    costs.emplace_back(detail::LegFactor::create(k0.y[leg], k0.rolled[leg], k0.leg_cov[leg]));
    factors.push_back({costs.back().get(), &cauchy, {k0.p, k0.q, it->second.data()}});
    ids.push_back(it->first);
  }
  for (const auto& [id, f] : landmarks) {
    if (prior.constrains(f.data())) ids.push_back(id);
  }
  // A landmark no later keyframe sees (and no standing foot still holds) goes with the keyframe.
  std::vector<detail::PriorBlock> drop = k0.blocks(), keep = k1.blocks();
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  for (int id : ids) {
    bool used = false;
    for (std::size_t i = 1; i < window.size(); ++i) {
      for (int l : window[i].landmark) used |= l == id;
    }
    for (int l : current_landmark) used |= l == id;
    (used ? keep : drop).push_back({landmarks[id].data(), 3, detail::PriorBlock::kPoint});
  }
  if (!prior.marginalize(factors, drop, keep)) {
    ++stats.failed;
    prior.reset(k1.blocks(), anchor_sigma());  // start over from the next keyframe's state
  }
}

void FixedLagSmoother::Impl::drop_oldest() {
  if (params.record_trajectory) trajectory.push_back(window.front().smoothed());
  marginalize_oldest();
  window.pop_front();
  window.front().gauge_here();  // where the last solve put it
  // Landmarks no keyframe sees any more (and no standing foot still holds, nor the prior) go.
  for (auto it = landmarks.begin(); it != landmarks.end();) {
    bool used = prior.constrains(it->second.data());
    for (const Keyframe& k : window) {
      for (int id : k.landmark) used |= id == it->first;
    }
    for (int id : current_landmark) used |= id == it->first;
    it = used ? std::next(it) : landmarks.erase(it);
  }
}

void FixedLagSmoother::Impl::solve() {
  ceres::Problem problem;
  // One manifold for every orientation; the problem deletes it once.
  auto* quaternion = new ceres::EigenQuaternionManifold;
  for (Keyframe& k : window) {
    problem.AddParameterBlock(k.p, 3);
    problem.AddParameterBlock(k.q, 4, quaternion);
    problem.AddParameterBlock(k.v, 3);
    problem.AddParameterBlock(k.b, 6);
  }
  {
    std::vector<double*> blocks;
    for (const detail::PriorBlock& b : prior.blocks()) blocks.push_back(b.data);
    problem.AddResidualBlock(prior.cost_function(), nullptr, blocks);
    detail::GaugeFactor g = window.front().gauge;
    g.sigma_p = params.anchor_position_m;
    g.sigma_yaw = params.anchor_yaw_rad;
    problem.AddResidualBlock(detail::GaugeFactor::create(g), nullptr, window.front().p, window.front().q);
  }
  int leg_factors = 0;
  for (std::size_t i = 0; i < window.size(); ++i) {
    Keyframe& k = window[i];
    if (i > 0) {
      Keyframe& prev = window[i - 1];
      problem.AddResidualBlock(
          detail::ImuFactor::create(k.pre, kGravity, params.gyro_bias_walk, params.accel_bias_walk),
          nullptr, prev.p, prev.q, prev.v, prev.b, k.p, k.q, k.v, k.b);
    }
    for (int leg = 0; leg < kLegs; ++leg) {
      if (k.landmark[leg] < 0) continue;
      auto it = landmarks.find(k.landmark[leg]);
      if (it == landmarks.end()) continue;
      problem.AddResidualBlock(detail::LegFactor::create(k.y[leg], k.rolled[leg], k.leg_cov[leg]),
                               new ceres::CauchyLoss(params.cauchy_scale), k.p, k.q, it->second.data());
      ++leg_factors;
    }
  }
  ceres::Solver::Options options;
  options.linear_solver_type =
      ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)
          ? ceres::SPARSE_NORMAL_CHOLESKY
          : ceres::DENSE_NORMAL_CHOLESKY;
  options.max_num_iterations = params.max_iterations;
  options.max_solver_time_in_seconds = params.max_solver_time_s;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  const auto t0 = std::chrono::steady_clock::now();
  ceres::Solve(options, &problem, &summary);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

  ++stats.solves;
  stats.solve_ns.record(static_cast<std::int64_t>(ms * 1e6));
  stats.last_solve_ms = ms;
  stats.max_solve_ms = std::max(stats.max_solve_ms, ms);
  solve_ms_sum += ms;
  stats.mean_solve_ms = solve_ms_sum / static_cast<double>(stats.solves);
  stats.leg_factors = static_cast<std::uint64_t>(leg_factors);
  stats.window = static_cast<int>(window.size());
  if (summary.termination_type == ceres::NO_CONVERGENCE) {
    if (summary.message.find("time") != std::string::npos) {
      ++stats.time_limited;
    } else {
      ++stats.iteration_limited;
    }
  }
  if (!summary.IsSolutionUsable()) {
    ++stats.failed;
    return;
  }

  // The newest keyframe against the filter's state at the same tick: the filter's drift.
  const Keyframe& newest = window.back();
  latest_out.write_buffer() = newest.smoothed();
  latest_out.publish();
  have_latest = true;
  if (newest.filter.valid) {
    const Eigen::Matrix3d rf = Eigen::Quaterniond(newest.filter.quaternion_xyzw[3], newest.filter.quaternion_xyzw[0],
                                                  newest.filter.quaternion_xyzw[1], newest.filter.quaternion_xyzw[2])
                                   .normalized()
                                   .toRotationMatrix();
    Correction& c = corrections.write_buffer();
    c.seq = ++correction_seq;
    c.stamp_ns = newest.stamp_ns;
    for (int i = 0; i < 3; ++i) c.position[i] = newest.p[i] - newest.filter.position[i];
    c.yaw = std::remainder(detail::yaw_of(newest.rotation() * rf.transpose()), 2.0 * M_PI);
    for (int i = 0; i < 4; ++i) c.applied_at_stamp[i] = newest.filter.applied[i];
    corrections.publish();
  }
}

int FixedLagSmoother::Impl::process() {
  const core::AllocationScope heap;
  bool added = false;
  SmootherInput in;
  while (ring.pop(&in)) {
    ingest(in, &added);
    ++popped;
  }
  stats.dropped_inputs = ring.dropped();
  const bool solved = added && window.size() >= 2;
  if (solved) solve();
  stats.heap_allocations += heap.count();
  stats.heap_frees += heap.deallocation_count();
  stats_out.write_buffer() = stats;
  stats_out.publish();
  return solved ? 1 : 0;
}

FixedLagSmoother::FixedLagSmoother(const model::Model& model, const SmootherParams& params,
                                   const config::Pose& imu_in_base)
    : impl_(std::make_unique<Impl>(model, params, imu_in_base)) {}

FixedLagSmoother::~FixedLagSmoother() { stop(); }

bool FixedLagSmoother::push(const SmootherInput& in) {
  if (!impl_->ring.push(in)) return false;
  if (impl_->lockstep) {
    impl_->pushed.fetch_add(1, std::memory_order_release);
    impl_->pushed.notify_one();
  }
  return true;
}

void FixedLagSmoother::set_lockstep(bool lockstep) {
  impl_->lockstep = lockstep;
  // The solves' length in iterations only: what a solve gives must not depend on the machine.
  if (lockstep) impl_->params.max_solver_time_s = 1e6;
}

void FixedLagSmoother::sync() {
  Impl& m = *impl_;
  if (!m.lockstep || !m.run.load(std::memory_order_acquire)) return;
  const std::uint64_t target = m.pushed.load(std::memory_order_acquire);
  std::unique_lock<std::mutex> lock(m.sync_mutex);
  if (m.gave_up) return;
  // A stuck smoother thread must not hang the simulation: 30 s of wall time, then no more waits.
  if (!m.synced.wait_for(lock, std::chrono::seconds(30), [&] { return m.processed >= target; })) m.gave_up = true;
}

bool FixedLagSmoother::poll_correction(Correction* out) {
  if (!impl_->corrections.update()) return false;
  *out = impl_->corrections.read_buffer();
  return out->seq != 0;
}

void FixedLagSmoother::start(const core::RtConfig* rt) {
  if (impl_->run.exchange(true)) return;
  core::RtConfig cfg;
  const bool use_rt = rt != nullptr;
  if (use_rt) cfg = *rt;
  impl_->thread = std::thread([this, cfg, use_rt] {
    if (use_rt) core::setup_realtime(cfg);
    Impl& m = *impl_;
    while (m.run.load(std::memory_order_acquire)) {
      if (m.lockstep) {
        // Woken by each push; done with everything pushed before saying so.
        const std::uint64_t seen = m.pushed.load(std::memory_order_acquire);
        m.process();
        {
          std::lock_guard<std::mutex> lock(m.sync_mutex);
          m.processed = m.popped;
        }
        m.synced.notify_all();
        if (m.popped >= seen) m.pushed.wait(seen, std::memory_order_acquire);
      } else if (m.process() == 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    }
  });
}

void FixedLagSmoother::stop() {
  if (!impl_->run.exchange(false)) return;
  impl_->pushed.fetch_add(1, std::memory_order_release);  // wakes a lockstep thread
  impl_->pushed.notify_all();
  if (impl_->thread.joinable()) impl_->thread.join();
}

bool FixedLagSmoother::running() const { return impl_->run.load(); }

int FixedLagSmoother::process() { return impl_->process(); }

void FixedLagSmoother::flush_trajectory() {
  for (const Keyframe& k : impl_->window) impl_->trajectory.push_back(k.smoothed());
}

const std::vector<SmoothedKeyframe>& FixedLagSmoother::trajectory() const { return impl_->trajectory; }

bool FixedLagSmoother::latest(SmoothedKeyframe* out) const {
  if (!impl_->have_latest) return false;
  impl_->latest_out.update();
  *out = impl_->latest_out.read_buffer();
  return true;
}

const config::Pose& FixedLagSmoother::imu_in_base() const { return impl_->imu_in_base; }

SmoothedBase base_of(const SmoothedKeyframe& k, const config::Pose& imu_in_base) {
  const Eigen::Matrix3d r_ib = model::rpy_rotation(imu_in_base.rpy);
  const Eigen::Vector3d t_ib = model::to_vector(imu_in_base.xyz);
  SmoothedBase b;
  b.rotation = k.rotation * r_ib.transpose();
  b.position = k.position - b.rotation * t_ib;
  b.velocity = k.velocity - (k.rotation * k.omega).cross(b.rotation * t_ib);
  return b;
}

SmootherStats FixedLagSmoother::stats() const {
  impl_->stats_out.update();
  return impl_->stats_out.read_buffer();
}

}  // namespace stride::estimator
