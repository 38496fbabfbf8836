#include "sim/exploration_dataset.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>

#include "data/directories.h"
#include "sim/floorplan.h"
#include "sim/policy_explorer.h"
#include "topoplan/core/file_io.h"
#include "topoplan/core/worker_pool.h"

namespace tp::sim {

const char* const kSplitNames[kSplitCount] = {"train", "val", "test"};

namespace fs = std::filesystem;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string world_path(const std::string& dir, uint32_t index) {
  char name[32];
  std::snprintf(name, sizeof name, "%07u.tpx", index);
  return dir + "/worlds/" + name;
}

WorldSource world_source(const DatasetSpec& spec, const PlannedWorld& w) {
  WorldSource s;
  s.floorplan = w.floorplan;
  s.m_per_px = spec.m_per_px;
  s.apartment = spec.apartment;
  return s;
}

Status read_manifest(const std::string& path, nlohmann::json* out, ErrorDetail* detail) {
  std::vector<uint8_t> bytes;
  TP_RETURN_IF_ERROR(read_file(path, &bytes, detail));
  nlohmann::json j = nlohmann::json::parse(bytes.begin(), bytes.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object() || j.value("format", "") != "topoplan-exploration-data")
    return fail(detail, TP_ERR_PARSE, "%s is not an exploration data set manifest", path.c_str());
  *out = std::move(j);
  return TP_OK;
}

Status write_json(const std::string& path, const nlohmann::json& j, ErrorDetail* detail) {
  const std::string text = j.dump(1) + "\n";
  return write_file_atomically(path, text.data(), text.size(), detail);
}

// The first top-level key whose value differs (for the refusal's message).
std::string first_difference(const nlohmann::json& a, const nlohmann::json& b) {
  for (auto it = a.begin(); it != a.end(); ++it)
    if (!b.contains(it.key()) || b[it.key()] != it.value()) return it.key();
  for (auto it = b.begin(); it != b.end(); ++it)
    if (!a.contains(it.key())) return it.key();
  return "";
}

// A finished world file: one world of the expected index, with the data set's header.
bool world_file_ok(const std::string& path, uint32_t index, const data::ExplorationHeader& header) {
  data::ExplorationFileReader reader;
  std::vector<uint8_t> record;
  uint32_t got = 0;
  if (reader.open(path, nullptr) != TP_OK || reader.count() != 1 || reader.header() != header) return false;
  return reader.next_record(&record, &got, nullptr) == TP_OK && got == index;
}

bool split_files_ok(const std::string& dir, const data::ExplorationHeader& header, uint64_t* bytes) {
  *bytes = 0;
  for (int s = 0; s < kSplitCount; ++s) {
    data::ExplorationFileReader reader;
    if (reader.open(split_path(dir, s), nullptr) != TP_OK || reader.header() != header) return false;
    std::error_code ec;
    *bytes += fs::file_size(split_path(dir, s), ec);
  }
  return true;
}

struct Job {
  const DatasetSpec* spec;
  const std::string* dir;
  const std::vector<PlannedWorld>* todo;
  const GenerateOptions* options;
  std::atomic<int64_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex mutex;
  Status status = TP_OK;
  ErrorDetail error;
  int64_t done = 0, total = 0, generated = 0;
};

void generate_worker(void* context, int) {
  Job& job = *static_cast<Job*>(context);
  const int64_t limit = job.options->stop_after_worlds;
  for (;;) {
    const int64_t k = job.next.fetch_add(1);
    if (k >= int64_t(job.todo->size()) || (limit >= 0 && k >= limit) || job.stop.load()) return;
    const PlannedWorld& pw = (*job.todo)[std::size_t(k)];
    data::ExplorationWorld world;
    ErrorDetail d;
    Status s = generate_exploration_world(world_source(*job.spec, pw), pw.seed, pw.index, job.spec->data, &world, &d,
                                          job.options->explorer_policy);
    if (s == TP_OK) {
      s = data::write_exploration_file(world_path(*job.dir, pw.index), exploration_header(job.spec->data), {world}, &d);
    }
    std::lock_guard<std::mutex> lock(job.mutex);
    if (s != TP_OK) {
      if (job.status == TP_OK) {
        job.status = s;
        std::snprintf(job.error.text, sizeof job.error.text, "world %u: %s", pw.index, d.text);
      }
      job.stop = true;
      return;
    }
    ++job.done;
    ++job.generated;
    if (job.options->on_progress) job.options->on_progress(job.done, job.total);
  }
}

// Every split file from the world files, in world order.
Status assemble(const DatasetSpec& spec, const std::vector<PlannedWorld>& mine, const std::string& dir,
                ErrorDetail* detail) {
  const data::ExplorationHeader header = exploration_header(spec.data);
  std::vector<uint8_t> record;
  for (int s = 0; s < kSplitCount; ++s) {
    data::ExplorationFileWriter writer;
    TP_RETURN_IF_ERROR(writer.open(split_path(dir, s), header, detail));
    for (const PlannedWorld& w : mine) {
      if (w.split != s) continue;
      data::ExplorationFileReader reader;
      TP_RETURN_IF_ERROR(reader.open(world_path(dir, w.index), detail));
      TP_RETURN_IF_ERROR(reader.next_record(&record, nullptr, detail));
      TP_RETURN_IF_ERROR(writer.append_record(record, detail));
    }
    TP_RETURN_IF_ERROR(writer.close(detail));
  }
  std::error_code ec;
  fs::remove_all(dir + "/worlds", ec);
  return TP_OK;
}

}  // namespace

bool parse_split(const std::string& name, int* split) {
  for (int s = 0; s < kSplitCount; ++s)
    if (name == kSplitNames[s]) {
      *split = s;
      return true;
    }
  return false;
}

std::string split_path(const std::string& dir, int split) { return dir + "/" + kSplitNames[split] + ".tpx"; }

Status validate(const DatasetSpec& spec, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(validate(spec.data, detail));
  TP_RETURN_IF_ERROR(validate(spec.apartment, detail));
  int64_t total = 0;
  for (int c : spec.counts) {
    if (c < 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: a negative split size");
    total += c;
  }
  if (!spec.floorplans.empty()) {
    if (total != 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: floor plans or generated worlds, not both");
    if (spec.rollouts < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: --rollouts must be >= 1");
    if (spec.floorplan_split < 0 || spec.floorplan_split >= kSplitCount)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: unknown split %d", spec.floorplan_split);
    if (!(spec.m_per_px > 0)) return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: --m-per-px must be > 0");
    total = int64_t(spec.floorplans.size()) * spec.rollouts;
  }
  if (spec.explorer != "frontier" && spec.explorer != "learned")
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: unknown explorer \"%s\" (frontier or learned)",
                spec.explorer.c_str());
  if (total < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: no worlds to make");
  if (total > 10000000) return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: %lld worlds (max 1e7)", (long long)total);
  return TP_OK;
}

std::vector<PlannedWorld> plan_worlds(const DatasetSpec& spec) {
  std::vector<PlannedWorld> worlds;
  const Rng root(spec.seed);
  if (spec.floorplans.empty()) {
    uint32_t w = 0;
    for (int s = 0; s < kSplitCount; ++s)
      for (int k = 0; k < spec.counts[s]; ++k, ++w) worlds.push_back({w, s, root.split(w).next_u64(), ""});
  } else {
    uint32_t w = 0;
    for (const std::string& f : spec.floorplans)
      for (int r = 0; r < spec.rollouts; ++r, ++w)
        worlds.push_back({w, spec.floorplan_split, root.split(w).next_u64(), f});
  }
  return worlds;
}

nlohmann::json dataset_manifest(const DatasetSpec& spec, const ShardSpec& shard) {
  const ExplorationDataOptions& d = spec.data;
  const ApartmentParams& a = spec.apartment;
  nlohmann::json splits = nlohmann::json::object();
  const std::vector<PlannedWorld> worlds = plan_worlds(spec);
  for (int s = 0; s < kSplitCount; ++s) {
    int64_t count = 0, first = -1, last = -1;
    for (const PlannedWorld& w : worlds)
      if (w.split == s) {
        if (first < 0) first = w.index;
        last = w.index;
        ++count;
      }
    splits[kSplitNames[s]] = {{"worlds", count}, {"first", first}, {"last", last}};
  }
  nlohmann::json m = {
      {"format", "topoplan-exploration-data"},
      {"version", 1},
      {"generator", "topoplan gen-data (src/sim/exploration_data.h, docs/exploration-data.md)"},
      {"seed", spec.seed},
      {"world_seed", "Rng(seed).split(world).next_u64()"},
      {"splits", splits},
      {"floorplans", spec.floorplans},
      {"rollouts", spec.rollouts},
      {"m_per_px", spec.m_per_px},
      {"explorer", spec.explorer},
      {"map", {{"capacity", d.map.capacity}, {"steps", d.map.steps}, {"node_spacing_m", d.map.node_spacing}}},
      {"los_range_m", d.los_range},
      {"image", d.image},
      {"target_views", {{"offset_m", d.target_offset_m}, {"yaw_deg", d.target_yaw_deg}}},
      {"near_miss_bend_m", d.near_miss_bend_m},
      {"robot",
       {{"radius", d.robot.radius},
        {"camera_height", d.robot.camera_height},
        {"camera_pitch_down", d.robot.camera_pitch_down},
        {"hfov_deg", d.robot.hfov_deg},
        {"forward_step", d.robot.forward_step},
        {"turn_deg", d.robot.turn_deg}}},
      {"apartment",
       {{"min_size", a.min_size},
        {"max_size", a.max_size},
        {"min_rooms", a.min_rooms},
        {"max_rooms", a.max_rooms},
        {"clutter", a.clutter},
        {"corridor_prob", a.corridor_prob},
        {"loop_prob", a.loop_prob},
        {"door_width", a.door_width},
        {"ceiling", a.ceiling},
        {"resolution", a.resolution},
        {"posters_per_room", a.posters_per_room},
        {"clearance_radius", a.clearance_radius}}},
      {"shard", {{"index", shard.index}, {"count", shard.count}}},
  };
  // (only for the learned explorer: a frontier data set's manifest stays what it was)
  if (spec.explorer == "learned") m["explorer_weights_crc32"] = spec.explorer_weights_crc32;
  return m;
}

Status generate_dataset(const DatasetSpec& spec, const ShardSpec& shard, const std::string& dir,
                        const GenerateOptions& options, GenerateReport* report, ErrorDetail* detail) {
  const double t0 = now_s();
  TP_RETURN_IF_ERROR(validate(spec, detail));
  if (shard.count < 1 || shard.index < 0 || shard.index >= shard.count)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: shard %d/%d", shard.index, shard.count);
  if ((spec.explorer == "learned") != (options.explorer_policy != nullptr))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: the %s explorer %s", spec.explorer.c_str(),
                options.explorer_policy ? "takes no policy" : "needs its policy");
  if (options.explorer_policy != nullptr)
    TP_RETURN_IF_ERROR(check_exploration_policy(options.explorer_policy->config(), spec.data.image, detail));
  // every floor plan loads before anything is written
  for (const std::string& f : spec.floorplans) {
    World probe;
    TP_RETURN_IF_ERROR(load_floorplan(f, spec.m_per_px, 0, &probe, detail));
  }
  // the directory holds this data set or none
  const nlohmann::json manifest = dataset_manifest(spec, shard);
  const std::string manifest_path = dir + "/manifest.json";
  std::error_code ec;
  if (fs::exists(manifest_path, ec)) {
    nlohmann::json old;
    TP_RETURN_IF_ERROR(read_manifest(manifest_path, &old, detail));
    if (old != manifest)
      return fail(detail, TP_ERR_STATE_MISMATCH, "%s holds another data set (its \"%s\" differs); choose another --out",
                  dir.c_str(), first_difference(old, manifest).c_str());
  } else if (fs::exists(dir, ec) && !fs::is_empty(dir, ec)) {
    return fail(detail, TP_ERR_STATE_MISMATCH, "%s exists, is not empty and has no manifest.json", dir.c_str());
  }
  std::vector<PlannedWorld> mine;
  for (const PlannedWorld& w : plan_worlds(spec))
    if (shard.holds(w.index)) mine.push_back(w);
  GenerateReport r;
  r.worlds = int64_t(mine.size());
  const data::ExplorationHeader header = exploration_header(spec.data);
  // finished before: nothing to do
  if (!fs::exists(dir + "/worlds", ec) && split_files_ok(dir, header, &r.bytes)) {
    r.reused = r.worlds;
    r.complete = true;
    r.seconds = now_s() - t0;
    if (report) *report = r;
    return TP_OK;
  }
  TP_RETURN_IF_ERROR(data::make_directories(dir + "/worlds", detail));
  TP_RETURN_IF_ERROR(write_json(manifest_path, manifest, detail));
  // the worlds still to make: a killed run's temporaries go, a damaged world file is made again
  for (const auto& entry : fs::directory_iterator(dir + "/worlds", ec))
    if (entry.path().filename().string().find(".tmp.") != std::string::npos) fs::remove(entry.path(), ec);
  std::vector<PlannedWorld> todo;
  for (const PlannedWorld& w : mine) {
    const std::string path = world_path(dir, w.index);
    if (fs::exists(path, ec) && world_file_ok(path, w.index, header)) {
      ++r.reused;
    } else {
      if (fs::exists(path, ec)) std::fprintf(stderr, "gen-data: %s fails its checks; making it again\n", path.c_str());
      todo.push_back(w);
    }
  }
  Job job;
  job.spec = &spec;
  job.dir = &dir;
  job.todo = &todo;
  job.options = &options;
  job.done = r.reused;
  job.total = r.worlds;
  if (options.on_progress) options.on_progress(job.done, job.total);
  WorkerPool pool;
  if (!pool.start(std::max(1, options.threads)))
    return fail(detail, TP_ERR_OUT_OF_MEMORY, "gen-data: cannot start %d threads", options.threads);
  pool.run(generate_worker, &job);
  r.generated = job.generated;
  if (job.status != TP_OK) return fail(detail, job.status, "%s", job.error.text);
  if (r.reused + r.generated == r.worlds) {
    TP_RETURN_IF_ERROR(assemble(spec, mine, dir, detail));
    r.complete = split_files_ok(dir, header, &r.bytes);
  }
  r.seconds = now_s() - t0;
  if (report) *report = r;
  return TP_OK;
}

Status merge_datasets(const std::vector<std::string>& dirs, const std::string& out, ErrorDetail* detail) {
  if (dirs.empty()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "merge: no shard directories");
  // the manifests: one data set, every shard once, each complete
  nlohmann::json spec;
  std::vector<int> seen(dirs.size(), 0);
  data::ExplorationHeader header;
  for (std::size_t k = 0; k < dirs.size(); ++k) {
    nlohmann::json m;
    TP_RETURN_IF_ERROR(read_manifest(dirs[k] + "/manifest.json", &m, detail));
    const nlohmann::json sh = m["shard"];
    m.erase("shard");
    if (k == 0) spec = m;
    if (m != spec)
      return fail(detail, TP_ERR_STATE_MISMATCH, "merge: %s is a shard of another data set (\"%s\" differs)",
                  dirs[k].c_str(), first_difference(spec, m).c_str());
    const int index = sh.value("index", -1), count = sh.value("count", 0);
    if (count != int(dirs.size()) || index < 0 || index >= count || seen[std::size_t(index)]++)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "merge: %s is shard %d/%d; give each of the %zu shards once",
                  dirs[k].c_str(), index, count, dirs.size());
    std::error_code ec;
    data::ExplorationFileReader probe;
    if (fs::exists(dirs[k] + "/worlds", ec) || !fs::exists(split_path(dirs[k], 0), ec))
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "merge: shard %s is not finished (resume it first)", dirs[k].c_str());
    TP_RETURN_IF_ERROR(probe.open(split_path(dirs[k], 0), detail));
    if (k == 0) header = probe.header();
    if (probe.header() != header)
      return fail(detail, TP_ERR_STATE_MISMATCH, "merge: %s has other image or E* settings", dirs[k].c_str());
  }
  // every shard's split files open (header and CRC checked) before anything is written
  std::vector<std::unique_ptr<data::ExplorationFileReader>> readers[kSplitCount];
  for (int s = 0; s < kSplitCount; ++s)
    for (std::size_t k = 0; k < dirs.size(); ++k) {
      readers[s].emplace_back(new data::ExplorationFileReader());
      TP_RETURN_IF_ERROR(readers[s][k]->open(split_path(dirs[k], s), detail));
      if (readers[s][k]->header() != header)
        return fail(detail, TP_ERR_STATE_MISMATCH, "merge: %s has other settings", split_path(dirs[k], s).c_str());
    }
  spec["shard"] = {{"index", 0}, {"count", 1}};
  std::error_code ec;
  if (fs::exists(out + "/manifest.json", ec)) {
    nlohmann::json old;
    TP_RETURN_IF_ERROR(read_manifest(out + "/manifest.json", &old, detail));
    if (old != spec)
      return fail(detail, TP_ERR_STATE_MISMATCH, "merge: %s holds another data set (its \"%s\" differs)", out.c_str(),
                  first_difference(old, spec).c_str());
  }
  TP_RETURN_IF_ERROR(data::make_directories(out, detail));
  // each split: the shards' records by world index
  for (int s = 0; s < kSplitCount; ++s) {
    std::vector<std::vector<uint8_t>> head(dirs.size());
    std::vector<int64_t> index(dirs.size(), -1);
    auto advance = [&](std::size_t k) -> Status {
      index[k] = -1;
      if (readers[s][k]->done()) return TP_OK;
      uint32_t w = 0;
      TP_RETURN_IF_ERROR(readers[s][k]->next_record(&head[k], &w, detail));
      index[k] = w;
      return TP_OK;
    };
    for (std::size_t k = 0; k < dirs.size(); ++k) TP_RETURN_IF_ERROR(advance(k));
    data::ExplorationFileWriter writer;
    TP_RETURN_IF_ERROR(writer.open(split_path(out, s), header, detail));
    for (;;) {
      std::size_t best = dirs.size();
      for (std::size_t k = 0; k < dirs.size(); ++k)
        if (index[k] >= 0 && (best == dirs.size() || index[k] < index[best])) best = k;
      if (best == dirs.size()) break;
      TP_RETURN_IF_ERROR(writer.append_record(head[best], detail));
      TP_RETURN_IF_ERROR(advance(best));
    }
    TP_RETURN_IF_ERROR(writer.close(detail));
  }
  return write_json(out + "/manifest.json", spec, detail);
}

}  // namespace tp::sim
