#include "stride/app/perception.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "stride/app/frame_io.hpp"
#include "stride/core/clock.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride/terrain/height_map.hpp"

namespace stride::app {

// ---- BasePoseHistory ----

// Each slot's words are atomics copied with relaxed loads and stores between the sequence
// number's release and acquire: the sequence lock without a data race.
void BasePoseHistory::after_tick(const control::ControlLoop& loop) {
  const estimator::BaseState& b = loop.base_state();
  Entry e;
  e.stamp_ns = hw_.now_ns();
  e.valid = loop.record().base_ok;
  e.state = loop.supervisor().state();
  e.world_from_base.linear() =
      Eigen::Quaterniond(b.quaternion_xyzw[3], b.quaternion_xyzw[0], b.quaternion_xyzw[1], b.quaternion_xyzw[2])
          .normalized()
          .toRotationMatrix();
  e.world_from_base.translation() = b.position;
  push(e);
}

void BasePoseHistory::push(const Entry& e) {
  const std::int64_t n = written_.load(std::memory_order_relaxed);
  Slot& slot = slots_[static_cast<std::size_t>(n % kSize)];
  const std::uint32_t seq = slot.seq.load(std::memory_order_relaxed);
  slot.seq.store(seq + 1, std::memory_order_relaxed);  // odd: being written
  std::atomic_thread_fence(std::memory_order_release);
  auto put = [&slot](int i, double v) { slot.words[i].store(std::bit_cast<std::uint64_t>(v), std::memory_order_relaxed); };
  slot.words[0].store(static_cast<std::uint64_t>(e.stamp_ns), std::memory_order_relaxed);
  slot.words[1].store((e.valid ? 1u : 0u) | (static_cast<std::uint64_t>(e.state) << 8), std::memory_order_relaxed);
  for (int i = 0; i < 3; ++i) put(2 + i, e.world_from_base.translation()[i]);
  for (int i = 0; i < 9; ++i) put(5 + i, e.world_from_base.linear()(i / 3, i % 3));
  slot.seq.store(seq + 2, std::memory_order_release);
  written_.store(n + 1, std::memory_order_release);
}

bool BasePoseHistory::read(int index, Entry* out) const {
  const Slot& slot = slots_[static_cast<std::size_t>(index % kSize)];
  for (int attempt = 0; attempt < 8; ++attempt) {
    const std::uint32_t before = slot.seq.load(std::memory_order_acquire);
    if (before & 1u) continue;
    std::array<std::uint64_t, kWords> w;
    for (int i = 0; i < kWords; ++i) w[i] = slot.words[i].load(std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_acquire);
    if (slot.seq.load(std::memory_order_relaxed) != before) continue;
    out->stamp_ns = static_cast<std::int64_t>(w[0]);
    out->valid = (w[1] & 1u) != 0;
    out->state = static_cast<control::ControlState>((w[1] >> 8) & 0xff);
    out->world_from_base = Eigen::Isometry3d::Identity();
    for (int i = 0; i < 3; ++i) out->world_from_base.translation()[i] = std::bit_cast<double>(w[2 + i]);
    for (int i = 0; i < 9; ++i) out->world_from_base.linear()(i / 3, i % 3) = std::bit_cast<double>(w[5 + i]);
    return true;
  }
  return false;
}

std::optional<BasePoseHistory::Entry> BasePoseHistory::latest() const {
  const std::int64_t n = written_.load(std::memory_order_acquire);
  Entry e;
  if (n == 0 || !read(static_cast<int>((n - 1) % kSize), &e)) return std::nullopt;
  return e;
}

std::optional<BasePoseHistory::Entry> BasePoseHistory::at(std::int64_t stamp_ns, std::int64_t tolerance_ns) const {
  const std::int64_t n = written_.load(std::memory_order_acquire);
  std::optional<Entry> best;
  std::int64_t best_gap = tolerance_ns + 1;
  // Newest first; the writer may lap the oldest slots meanwhile, so keep clear of them.
  for (std::int64_t k = n - 1; k >= 0 && k >= n - (kSize - 8); --k) {
    Entry e;
    if (!read(static_cast<int>(k % kSize), &e)) continue;
    const std::int64_t gap = std::llabs(e.stamp_ns - stamp_ns);
    if (gap < best_gap) {
      best_gap = gap;
      best = e;
    }
    if (e.stamp_ns < stamp_ns) break;  // older ones are further away
  }
  return best;
}

// ---- TickObservers ----

TickObservers::TickObservers(std::initializer_list<control::TickObserver*> list) {
  for (control::TickObserver* o : list) {
    if (!o) continue;
    if (n_ == static_cast<int>(list_.size())) throw std::invalid_argument("TickObservers: more than 4 observers");
    list_[n_++] = o;
  }
}

void TickObservers::after_tick(const control::ControlLoop& loop) {
  for (int i = 0; i < n_; ++i) list_[i]->after_tick(loop);
}

// ---- Perception ----

namespace {

double wrap_angle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

// Pulls x into [lo, hi] when within `slack` of it; false when further out.
bool pull_into(double& x, double lo, double hi, double slack) {
  if (x < lo - slack || x > hi + slack) return false;
  x = std::clamp(x, lo, hi);
  return true;
}

}  // namespace

std::optional<Eigen::Vector3d> Perception::task_for(terrain::TerrainKind env, const terrain::PalletPose& pallet,
                                                    const Eigen::Isometry3d& world_from_base,
                                                    const Eigen::Vector3d& com_in_base, std::string* why) {
  const Eigen::Vector3d com = world_from_base * com_in_base;
  const Eigen::Matrix3d& r = world_from_base.linear();
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  const terrain::HeightMap map(env, pallet);
  const Eigen::Vector2d uv = map.to_pallet(com.x(), com.y());
  Eigen::Vector3d task(uv.x() + terrain::kPalletLength / 2, uv.y(), wrap_angle(yaw - pallet.yaw));
  // The ranges nlp::scenario_task allows a pallet's task.
  constexpr double kSlackM = 0.03, kSlackRad = 0.035;
  char b[200];
  if (!pull_into(task.x(), -1.5, -0.5, kSlackM)) {
    std::snprintf(b, sizeof b, "the robot stands %.3f m from the pallet's front face; allowed 0.5 to 1.5 m",
                  -task.x());
  } else if (!pull_into(task.y(), -0.75, 0.75, kSlackM)) {
    std::snprintf(b, sizeof b, "the robot stands %.3f m beside the pallet's centre line; allowed within 0.75 m",
                  task.y());
  } else if (!pull_into(task.z(), -nlp::kMaxYaw, nlp::kMaxYaw, kSlackRad)) {
    std::snprintf(b, sizeof b, "the robot faces %.1f deg off the pallet's axis; allowed within %.0f deg",
                  task.z() * 180.0 / M_PI, nlp::kMaxYaw * 180.0 / M_PI);
  } else {
    return task;
  }
  if (why) *why = b;
  return std::nullopt;
}

Perception::Perception(const PerceptionConfig& config, hal::Hardware& hw, const vision::CameraModel& camera,
                       const Eigen::Isometry3d& base_from_camera, const BasePoseHistory& history,
                       planner::PlannerThread* planner)
    : config_(config),
      hw_(hw),
      history_(history),
      planner_(planner),
      localizer_(camera, base_from_camera, config.tags) {
  const int w = camera.width(), h = camera.height();
  for (KeptFrame* k : {&first_, &request_, &last_}) k->image = vision::GrayImage(w, h);
  first_.name = "first_detection";
  request_.name = "plan_request";
  last_.name = "last_detection";
  raw_.resize(static_cast<std::size_t>(std::max(config.save_raw_frames, 0)));
  for (std::size_t i = 0; i < raw_.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "raw_%04zu", i);
    raw_[i].name = name;
    raw_[i].image = vision::GrayImage(w, h);
  }
  summary_.waiting = "no frame yet";
  thread_ = std::thread([this] { loop(); });
}

Perception::~Perception() { stop(); }

void Perception::stop() {
  stop_.store(true, std::memory_order_release);
  if (thread_.joinable()) thread_.join();
}

PerceptionSummary Perception::summary() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return summary_;
}

std::vector<const KeptFrame*> Perception::frames() const {
  std::vector<const KeptFrame*> out;
  for (const KeptFrame* k : {&first_, &request_, &last_}) {
    if (k->index >= 0) out.push_back(k);
  }
  for (int i = 0; i < raw_kept_; ++i) out.push_back(&raw_[static_cast<std::size_t>(i)]);
  return out;
}

void Perception::loop() {
  const core::RtResult rt = core::setup_realtime(config_.rt);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    summary_.realtime = rt;
  }
  hal::CameraFrame f;
  while (!stop_.load(std::memory_order_acquire)) {
    try {
      const std::int64_t t0 = core::now_ns();
      if (!hw_.read_camera(&f, 50'000'000)) {
        // A target that returns at once (no camera, a device in error): no spinning at FIFO 20.
        if (core::now_ns() - t0 < 1'000'000) core::sleep_until_ns(t0 + 10'000'000);
        continue;
      }
      {
        std::lock_guard<std::mutex> lock(mutex_);
        summary_.read_ns.record(f.produce_ns);
      }
      frame(f);
    } catch (const std::exception& e) {
      // The camera failed or a frame could not be used: perception ends here, the run goes on
      // without it (no plan is asked for from here on) and the report says why.
      std::lock_guard<std::mutex> lock(mutex_);
      summary_.error = e.what();
      if (!summary_.requested) summary_.waiting = std::string("perception stopped: ") + e.what();
      break;
    }
  }
  if (config_.on_exit) config_.on_exit();
}

void Perception::keep(KeptFrame& slot, const hal::CameraFrame& f) {
  for (int y = 0; y < f.height; ++y) {
    std::memcpy(slot.image.data() + static_cast<std::size_t>(y) * f.width,
                f.grey + static_cast<std::size_t>(y) * f.stride, static_cast<std::size_t>(f.width));
  }
  slot.index = f.index;
  slot.stamp_s = static_cast<double>(f.stamp_ns) * 1e-9;
  slot.detections = detections_;
}

void Perception::frame(const hal::CameraFrame& f) {
  const vision::ImageView view{f.grey, f.width, f.height, f.stride};
  const std::int64_t t0 = core::now_ns();
  detector_.detect(view, detections_);
  const std::int64_t t1 = core::now_ns();
  // The base pose at the exposure's middle, from the tick nearest to it (ticks are 2.5 ms apart).
  const std::optional<BasePoseHistory::Entry> base = history_.at(f.stamp_ns, 5'000'000);
  const double stamp_s = static_cast<double>(f.stamp_ns) * 1e-9;
  const bool usable = base && base->valid;
  vision::FrameResult r;
  if (usable) r = localizer_.update(detections_, base->world_from_base, stamp_s);
  const std::int64_t t2 = core::now_ns();

  bool with_tags = false;
  for (const vision::TagDetection& d : detections_) {
    for (const terrain::TagPlacement& t : config_.tags) with_tags = with_tags || t.id == d.id;
  }
  if (with_tags) tags_seen_without_base_ = !usable;
  if (raw_kept_ < static_cast<int>(raw_.size())) keep(raw_[static_cast<std::size_t>(raw_kept_++)], f);
  if (with_tags) {
    if (first_.index < 0) keep(first_, f);
    keep(last_, f);
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    PerceptionSummary& s = summary_;
    ++s.frames;
    if (with_tags) {
      if (s.frames_with_tags == 0) s.first_tags_s = stamp_s;
      ++s.frames_with_tags;
    }
    if (!usable) {
      ++s.frames_without_base;
    } else {
      ++s.outcomes[static_cast<std::size_t>(r.outcome)];
    }
    s.estimate = localizer_.estimate();
    s.last_frame_s = stamp_s;
    s.detect_ns.record(t1 - t0);
    if (usable) s.localize_ns.record(t2 - t1);
  }
  maybe_request(f);
}

std::string Perception::not_ready(const vision::PalletEstimate& e, const BasePoseHistory::Entry* now,
                                  const PerceptionConfig& config, bool tags_seen_without_base) {
  if (!e.valid) {
    return tags_seen_without_base ? "the tags last seen without a base pose to place them (the estimator starts once "
                                    "the robot stands still)"
                                  : "the pallet not seen yet";
  }
  if (e.frames < config.frames_to_plan) {
    return "the pallet seen in " + std::to_string(e.frames) + " of the " + std::to_string(config.frames_to_plan) +
           " frames the plan waits for";
  }
  if (!now || !now->valid) return "no base pose";
  if (now->state != control::ControlState::kStand) {
    return std::string("the robot not standing yet (") + control::to_string(now->state) + ")";
  }
  const double age = e.age_s(static_cast<double>(now->stamp_ns) * 1e-9);
  if (age > config.pose_max_age_s) {
    char b[160];
    std::snprintf(b, sizeof b, "the pallet's pose is %.2f s old; the planner takes none older than %.2f s "
                  "(board.yaml camera.pose_max_age_s)", age, config.pose_max_age_s);
    return b;
  }
  return "";
}

void Perception::maybe_request(const hal::CameraFrame& f) {
  if (!planner_) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (summary_.requested) return;
  }
  const vision::PalletEstimate& e = localizer_.estimate();
  const std::optional<BasePoseHistory::Entry> now = history_.latest();
  std::string waiting = not_ready(e, now ? &*now : nullptr, config_, tags_seen_without_base_);
  terrain::PalletPose seen = e.pose;
  seen.x += config_.first_sighting_error_m * std::cos(e.pose.yaw);
  seen.y += config_.first_sighting_error_m * std::sin(e.pose.yaw);
  seen.yaw += config_.first_sighting_error_rad;
  std::optional<Eigen::Vector3d> task;
  if (waiting.empty()) task = task_for(config_.env, seen, now->world_from_base, config_.com_in_base, &waiting);
  if (!task) {
    // Once the controlled stop has begun the reason the operation waited stands (the stop's
    // lowering is no reason of its own).
    const bool stopping = now && (now->state == control::ControlState::kLowering ||
                                  now->state == control::ControlState::kExiting ||
                                  now->state == control::ControlState::kOff);
    std::lock_guard<std::mutex> lock(mutex_);
    if (!stopping) summary_.waiting = waiting;
    return;
  }
  planner::PlanRequest request;
  request.task = *task;
  request.pallet = seen;
  // The plan stays in the seen pallet's frame: its start is the task's, where the robot stands to
  // within the 3 cm and 2 degrees task_for() may pull it by.
  const nlp::Task planned = nlp::scenario_task(config_.env, *task, seen);
  planner::Placement placement;
  placement.robot_position = Eigen::Vector3d(planned.start.x(), planned.start.y(), 0.0);
  placement.robot_yaw = planned.start.z();
  placement.foot_radius = config_.foot_radius;
  request.placement = placement;
  keep(request_, f);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    summary_.requested = true;
    summary_.request_s = now->stamp_ns * 1e-9;
    summary_.task = *task;
    summary_.pallet_at_request = seen;
    summary_.frames_at_request = e.frames;
    summary_.waiting.clear();
  }
  planner_->request(request);
}

std::vector<std::string> write_kept_frames(const Perception& perception, const vision::CameraModel& camera,
                                           const terrain::TagSet& tags, const std::string& dir) {
  std::vector<std::string> names;
  const std::vector<const KeptFrame*> frames = perception.frames();
  if (frames.empty()) return names;
  std::filesystem::create_directories(dir);
  for (const KeptFrame* k : frames) {
    if (k->name.rfind("raw_", 0) == 0) {
      names.push_back(k->name + ".pgm");
      write_pgm(dir + "/" + names.back(), k->image.view());
      continue;
    }
    std::vector<TagOverlay> overlays;
    for (const vision::TagDetection& d : k->detections) {
      TagOverlay o{d, {}, 0.0};
      for (const terrain::TagPlacement& t : tags) {
        if (t.id == d.id) o.size_m = t.size_m;
      }
      if (o.size_m > 0.0) o.pose = vision::estimate_tag_pose(camera, d.corners, o.size_m);
      overlays.push_back(o);
    }
    names.push_back(k->name + ".png");
    write_frame_png(dir + "/" + names.back(), k->image.view(), camera, overlays);
  }
  return names;
}

}  // namespace stride::app
