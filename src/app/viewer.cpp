#include "app/viewer.hpp"

#include "core/error.hpp"
#include "core/log.hpp"
#include "io/exr.hpp"
#include "io/image.hpp"
#include "render/environment.hpp"
#include "io/atomic_file.hpp"
#include "render/integrator.hpp"
#include "render/render_key.hpp"
#include "scene/scene.hpp"

#include <httplib.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <random>
#include <thread>

namespace pt {

extern const char* const kViewerPage;  // src/app/web/index.html, built in (viewer_page.cpp.in)

namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

constexpr size_t kMaxBody = 64 * 1024;
/// Passes end at least this often while samples land: a frame for the page each time.
constexpr double kPassSeconds = 0.25;

std::string quote_arg(const std::string& a) {
  if (!a.empty() && a.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_./=:,+") == std::string::npos)
    return a;
  std::string q = "'";
  for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// The option of a group as its canonical spelling ("--spp=4" -> "--spp"; "-s4" -> "-s").
std::string flag_of(const std::string& t) {
  if (t.compare(0, 2, "--") == 0) return t.substr(0, t.find('='));
  return t.size() > 1 && t[0] == '-' ? t.substr(0, 2) : "";
}

/// What the viewer does with an option of its command line: keeps it in the command; leaves it out
/// (its own flags, the outputs, and what would stop a render before -s: the viewer's renders run to
/// -s, the page saves the outputs, and cli_ keeps --checkpoint for SIGINT); or takes it as one of
/// the options it sets itself (the page's controls and the view).
enum class Role { keep, leave_out, viewer };
Role role_of(const std::string& f) {
  for (const char* d : {"--serve", "--serve-maps", "-f", "--hdr", "--stats-json", "--checkpoint", "--checkpoint-every", "--resume",
                        "--reference", "--error-log", "--time", "--target-error", "--quiet", "--no-progress"})
    if (f == d) return Role::leave_out;
  for (const char* d : {"-s", "--spp", "-m", "--max-depth", "-l", "--light-samples", "-e", "--env", "--mode", "--bvh-level", "--accel",
                        "--exposure", "-p", "--cell", "--look-from", "--look-at", "--up", "--vfov"})
    if (f == d) return Role::viewer;
  return Role::keep;
}

bool loopback(const std::string& host) { return host == "localhost" || host == "::1" || host.compare(0, 4, "127.") == 0; }

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

/// The error body of a refusal.
void refuse(httplib::Response& res, int status, const std::string& msg) {
  res.status = status;
  res.set_content(json{{"error", msg}}.dump(), "application/json");
}

/// A finite number, or a 400 naming the field.
double number(const json& v, const std::string& field, double lo, double hi) {
  if (!v.is_number()) throw InputError("field '" + field + "': expected a number, got " + v.dump());
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi)
    throw InputError("field '" + field + "': " + v.dump() + " is out of range [" + num(lo) + ", " + num(hi) + "]");
  return x;
}
long long integer(const json& v, const std::string& field, long long lo, long long hi) {
  if (!v.is_number_integer()) throw InputError("field '" + field + "': expected an integer, got " + v.dump());
  const long long x = v.get<long long>();
  if (x < lo || x > hi)
    throw InputError("field '" + field + "': " + std::to_string(x) + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) +
                     "]");
  return x;
}
std::vector<std::string> vec3_args(const json& v, const std::string& field) {
  if (!v.is_array() || v.size() != 3) throw InputError("field '" + field + "': expected an array of 3 numbers, got " + v.dump());
  std::vector<std::string> out;
  for (size_t i = 0; i < 3; ++i) out.push_back(num(number(v[i], field + "[" + std::to_string(i) + "]", -1e30, 1e30)));
  return out;
}

/// What the page shows and the render thread writes, under one mutex.
struct Frame {
  RgbImage image;
  uint64_t number = 0;  ///< bumps with every new image
  uint32_t spp = 0, target_spp = 0;
  bool done = false;
  double rays_per_second = 0, seconds_left = 0;
  json view, settings;
  std::string command, error;
  double cancel_ms = -1;  ///< how long the last cancelled pass took to stop
};

class Viewer {
 public:
  Viewer(const std::vector<std::string>& args, const CliResult& cli) : cli_(cli) {
    for (std::vector<std::string> g : option_groups(args)) {
      const std::string f = flag_of(g[0]);
      // --spp=16 and -s16: the value apart, as the viewer's own options are kept.
      if (!f.empty() && g[0].size() > f.size()) {
        g.insert(g.begin() + 1, g[0].substr(f.size() + (g[0][f.size()] == '=' ? 1 : 0)));
        g[0] = f;
      }
      const Role r = f.empty() ? Role::keep : role_of(f);
      if (r == Role::keep)
        base_.insert(base_.end(), g.begin(), g.end());
      else if (r == Role::viewer)
        set(canonical(f), std::vector<std::string>(g.begin() + 1, g.end()));
    }
    maps_.push_back("none");
    if (!cli.settings.env_map.empty()) maps_.push_back(cli.settings.env_map);
    for (const std::string& m : cli.serve_maps)
      if (m != cli.settings.env_map) maps_.push_back(m);
    for (size_t i = 1; i < maps_.size(); ++i) read_radiance_image(maps_[i]);  // each map is checked before serving
    scene_ = std::make_unique<Scene>(load_scene(cli.settings.scene_file));
    frame_.image = RgbImage(cli.settings.width, cli.settings.height);  // black until the first pass ends
  }

  /// The arguments of what is rendered now: the command line's, then the viewer's own.
  std::vector<std::string> args_of(const std::vector<std::pair<std::string, std::vector<std::string>>>& over) const {
    std::vector<std::string> a = base_;
    for (const auto& [f, v] : over) {
      a.push_back(f);
      a.insert(a.end(), v.begin(), v.end());
    }
    return a;
  }
  std::string command() const {
    std::string c;
    for (const std::string& a : args_of(over_)) c += (c.empty() ? "" : " ") + quote_arg(a);
    return c;
  }

  void set(const std::string& flag, const std::vector<std::string>& values) { set_in(over_, flag, values); }
  static void set_in(std::vector<std::pair<std::string, std::vector<std::string>>>& over, const std::string& flag,
                     const std::vector<std::string>& values) {
    for (auto& [f, v] : over)
      if (f == flag) {
        v = values;
        return;
      }
    over.emplace_back(flag, values);
  }
  static void erase_in(std::vector<std::pair<std::string, std::vector<std::string>>>& over, const std::string& flag) {
    for (size_t i = 0; i < over.size(); ++i)
      if (over[i].first == flag) over.erase(over.begin() + long(i--));
  }
  static std::string canonical(const std::string& f) {
    if (f == "-s") return "--spp";
    if (f == "-m") return "--max-depth";
    if (f == "-l") return "--light-samples";
    if (f == "-e") return "--env";
    if (f == "-p") return "--cell";
    return f;
  }

  /// Applies a change of the viewer's options after checking that the command line it makes
  /// parses; throws InputError (a 400) naming the field otherwise.
  void change(const std::function<void(std::vector<std::pair<std::string, std::vector<std::string>>>&)>& edit, const std::string& field) {
    std::lock_guard<std::mutex> lk(m_);
    auto over = over_;
    edit(over);
    try {
      check_render_limits(parse_cli(args_of(over)).settings);
    } catch (const InputError& e) {
      throw InputError("field '" + field + "': " + e.what());
    }
    over_ = over;
    ++generation_;
    changed_at_ = Clock::now();
    cancel_ = true;
    cv_.notify_all();
  }

  void post_view(const json& body) {
    if (!body.is_object()) throw InputError("the body must be a JSON object with 'view' or 'reset'");
    if (body.contains("reset")) {
      change(
          [](auto& over) {
            for (const char* f : {"--look-from", "--look-at", "--up", "--vfov"}) erase_in(over, f);
          },
          "reset");
      return;
    }
    if (!body.contains("view") || !body["view"].is_object()) throw InputError("field 'view': expected an object");
    const json& v = body["view"];
    for (const auto& [k, _] : v.items())
      if (k != "look_from" && k != "look_at" && k != "up" && k != "vfov") throw InputError("field 'view." + k + "': unknown");
    if (!v.contains("look_from") || !v.contains("look_at")) throw InputError("field 'view': look_from and look_at are both needed");
    const auto from = vec3_args(v["look_from"], "view.look_from"), at = vec3_args(v["look_at"], "view.look_at");
    const auto up = v.contains("up") ? vec3_args(v["up"], "view.up") : std::vector<std::string>{"0", "1", "0"};
    const std::string vfov = v.contains("vfov") ? num(number(v["vfov"], "view.vfov", 1e-3, 179.9)) : "";
    change(
        [&](auto& over) {
          set_in(over, "--look-from", from);
          set_in(over, "--look-at", at);
          set_in(over, "--up", up);
          if (!vfov.empty()) set_in(over, "--vfov", {vfov});
        },
        "view");
  }

  void post_settings(const json& body) {
    if (!body.is_object()) throw InputError("the body must be a JSON object of options by their long names");
    std::vector<std::function<void(std::vector<std::pair<std::string, std::vector<std::string>>>&)>> edits;
    for (const auto& [k, v] : body.items()) {
      if (k == "spp" || k == "max-depth" || k == "light-samples" || k == "bvh-level") {
        const long long hi = k == "spp" ? (1LL << 20) : k == "light-samples" ? (1 << 16) : k == "bvh-level" ? 64 : 1 << 20;
        const std::string x = std::to_string(integer(v, k, k == "spp" || k == "light-samples" ? 1 : 0, hi));
        edits.push_back([k = k, x](auto& over) { set_in(over, "--" + k, {x}); });
      } else if (k == "exposure") {
        const std::string x = num(number(v, k, -64, 64));
        edits.push_back([x](auto& over) { set_in(over, "--exposure", {x}); });
      } else if (k == "env") {
        const long long i = integer(v, k, 0, (long long)maps_.size() - 1);
        const std::string m = i == 0 ? "" : maps_[size_t(i)];
        edits.push_back([m](auto& over) { set_in(over, "--env", {m}); });
      } else if (k == "mode" || k == "accel") {
        if (!v.is_string()) throw InputError("field '" + k + "': expected a string, got " + v.dump());
        const std::string x = v.get<std::string>();
        edits.push_back([k = k, x](auto& over) { set_in(over, "--" + k, {x}); });
      } else if (k == "cell") {
        if (v.is_null()) {
          edits.push_back([](auto& over) { erase_in(over, "--cell"); });
          continue;
        }
        if (!v.is_array() || v.size() != 4) throw InputError("field 'cell': expected [x, y, width, height] or null, got " + v.dump());
        std::vector<std::string> c;
        for (size_t i = 0; i < 4; ++i)
          c.push_back(std::to_string(integer(v[i], "cell[" + std::to_string(i) + "]", i < 2 ? 0 : 1, 1 << 20)));
        edits.push_back([c](auto& over) { set_in(over, "--cell", c); });
      } else {
        throw InputError("field '" + k + "': unknown (spp, max-depth, light-samples, env, mode, bvh-level, accel, exposure, cell)");
      }
    }
    std::string fields;
    for (const auto& [k, _] : body.items()) fields += (fields.empty() ? "" : ", ") + k;
    change(
        [&](auto& over) {
          for (auto& e : edits) e(over);
        },
        fields);
  }

  json state() {
    std::lock_guard<std::mutex> lk(m_);
    json s;
    s["spp"] = frame_.spp;
    s["target_spp"] = frame_.target_spp;
    s["done"] = frame_.done && rendered_ == generation_;
    s["frame"] = frame_.number;
    s["view"] = frame_.view;
    s["rays_per_second"] = frame_.rays_per_second;
    s["seconds_left"] = frame_.seconds_left;
    s["command"] = command();
    s["width"] = frame_.image.width;
    s["height"] = frame_.image.height;
    s["maps"] = maps_;
    s["cancel_ms"] = frame_.cancel_ms;
    s["error"] = frame_.error;
    json opts;
    for (const auto& [f, v] : over_) opts[f.substr(2)] = v.size() == 1 ? json(v[0]) : json(v);
    s["options"] = opts;
    s["settings"] = frame_.settings;
    return s;
  }

  /// The current frame as PNG (cached per frame and exposure) or EXR.
  std::string png() {
    std::lock_guard<std::mutex> lk(m_);
    if (png_frame_ != frame_.number || png_.empty()) {
      png_ = encode_png(frame_.image.width, frame_.image.height, to_rgb8(frame_.image, cli_.tonemap, std::exp2(exposure_)));
      png_frame_ = frame_.number;
    }
    return png_;
  }
  std::string exr() {
    std::lock_guard<std::mutex> lk(m_);
    return encode_exr(frame_.image, cli_.exr_pixel, {{"software", "pathtracer"}, {"pt:command", command()}});
  }

  /// The render thread: each change cancels the pass in progress and starts again from one sample.
  void render_loop() {
    uint64_t done_gen = ~uint64_t(0);
    while (true) {
      std::vector<std::string> args;
      uint64_t gen = 0;
      {
        std::unique_lock<std::mutex> lk(m_);
        cv_.wait(lk, [&] { return quit_ || generation_ != done_gen; });
        if (quit_) return;
        args = args_of(over_);
        gen = generation_;
        cancel_ = false;
      }
      render_one(args, gen);
      done_gen = gen;
    }
  }

  void render_one(const std::vector<std::string>& args, uint64_t gen) {
    CliResult cli;
    try {
      cli = parse_cli(args);
    } catch (const InputError& e) {
      std::lock_guard<std::mutex> lk(m_);
      frame_.error = e.what();
      return;
    }
    auto settings = std::make_unique<RenderSettings>(cli.settings);
    RenderSettings& s = *settings;
    s.quiet = true;
    s.progress = false;
    try {
      if (!s.env_map.empty() && s.env_map != env_path_) {
        env_ = std::make_shared<EnvironmentMap>(read_radiance_image(s.env_map), s.env_sampling);
        env_path_ = s.env_map;
      }
    } catch (const InputError& e) {
      std::lock_guard<std::mutex> lk(m_);
      frame_.error = e.what();
      return;
    }
    if (!s.env_map.empty()) s.environment = env_;
    Renderer r(*scene_, s);
    {
      std::lock_guard<std::mutex> lk(m_);
      frame_.view = view_of(r, s);
      const char* modes[] = {"path", "normals", "bvh-cost", "bvh-boxes"};
      const char* accels[] = {"sah", "median", "mean", "none"};
      size_t env = 0;
      for (size_t i = 1; i < maps_.size(); ++i)
        if (maps_[i] == s.env_map) env = i;
      frame_.settings = {{"spp", s.spp},
                         {"max-depth", s.max_depth},
                         {"light-samples", s.light_samples},
                         {"env", env},
                         {"mode", modes[int(s.mode)]},
                         {"bvh-level", s.bvh_level},
                         {"accel", accels[int(s.accel)]},
                         {"exposure", cli.exposure},
                         {"cell", s.has_cell ? json::array({s.cell_x, s.cell_y, s.cell_w, s.cell_h}) : json(nullptr)}};
      frame_.target_spp = uint32_t(s.spp);
      frame_.spp = 0;
      frame_.done = false;
      frame_.error.clear();
      exposure_ = cli.exposure;
      if (frame_.image.width != s.width || frame_.image.height != s.height) frame_.image = RgbImage(s.width, s.height);
    }
    RenderControl control;
    control.stop = &cancel_;
    control.max_pass_seconds = kPassSeconds;
    // --checkpoint: as the CLI's, at its intervals and when SIGINT or SIGTERM ends the render
    // (not when a change cancels it); --resume of it with the state's command continues it.
    if (!cli_.settings.checkpoint.empty()) {
      control.key = read_render_key(s);
      control.checkpoint_every = cli_.settings.checkpoint_every;
      control.checkpoint = [this](const RenderState& st) {
        if (cancel_.load() && !quitting_.load()) return;
        try {
          write_file_atomic(cli_.settings.checkpoint, st.serialize(), "checkpoint");
          log_line("Checkpoint written: %s (%.1f s of rendering)", cli_.settings.checkpoint.c_str(), st.seconds);
        } catch (const InputError& e) {
          warn(e.what());
        }
      };
    }
    const auto t0 = Clock::now();
    auto on_pass = [&](const PassReport& rep, const RgbImage& img) {
      std::lock_guard<std::mutex> lk(m_);
      if (gen != generation_) return false;
      frame_.image = img;
      frame_.spp = rep.spp;
      frame_.rays_per_second = rep.seconds > 0 ? double(rep.rays) / rep.seconds : 0.0;
      frame_.seconds_left = rep.spp > 0 ? rep.seconds / rep.spp * double(frame_.target_spp - std::min(frame_.target_spp, rep.spp)) : 0.0;
      ++frame_.number;
      return true;
    };
    RenderOutput out = r.render({}, on_pass, &control);
    std::lock_guard<std::mutex> lk(m_);
    if (gen == generation_ && !control.stopped) {
      frame_.image = out.image;
      frame_.spp = uint32_t(s.spp);
      frame_.done = true;
      frame_.seconds_left = 0;
      const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
      frame_.rays_per_second = secs > 0 ? double(out.stats.counters.rays()) / secs : 0.0;
      ++frame_.number;
      rendered_ = gen;
    } else {
      frame_.cancel_ms = 1e3 * std::chrono::duration<double>(Clock::now() - changed_at_).count();
      log_line("Viewer: the pass in progress stopped %.1f ms after the change", frame_.cancel_ms);
    }
  }

  /// The view the camera has: the given one, or the scene's framing as look-from / look-at.
  json view_of(const Renderer& r, const RenderSettings& s) const {
    const Camera& c = r.camera();
    const Vec3 fwd = -c.c2w[2];
    Vec3 at = c.position + fwd;
    if (s.camera.has_look)
      at = s.camera.look_at;
    else if (scene_->bounds().valid())
      at = c.position + fwd * glm::length(scene_->bounds().center() - c.position);
    auto arr = [](const Vec3& v) { return json::array({v.x, v.y, v.z}); };
    return {{"look_from", arr(c.position)},
            {"look_at", arr(at)},
            {"up", arr(c.c2w[1])},
            {"vfov", 2.0 * std::atan(double(c.tan_half_v)) * 180.0 / 3.14159265358979323846}};
  }

  void quit() {
    std::lock_guard<std::mutex> lk(m_);
    quitting_ = true;
    quit_ = true;
    cancel_ = true;
    cv_.notify_all();
  }

 private:
  CliResult cli_;
  std::vector<std::string> base_;
  std::vector<std::pair<std::string, std::vector<std::string>>> over_;
  std::vector<std::string> maps_;
  std::unique_ptr<Scene> scene_;
  std::shared_ptr<EnvironmentMap> env_;
  std::string env_path_;

  std::mutex m_;
  std::condition_variable cv_;
  uint64_t generation_ = 0, rendered_ = ~uint64_t(0);
  Clock::time_point changed_at_ = Clock::now();
  std::atomic<bool> cancel_{false}, quitting_{false};
  bool quit_ = false;
  Frame frame_;
  float exposure_ = 0.f;
  std::string png_;
  uint64_t png_frame_ = ~uint64_t(0);
};

bool token_ok(const httplib::Request& req, const std::string& token) {
  std::string given = req.get_param_value("token");
  const std::string auth = req.get_header_value("Authorization");
  if (given.empty() && auth.compare(0, 7, "Bearer ") == 0) given = auth.substr(7);
  if (given.size() != token.size()) return false;
  unsigned char diff = 0;  // the same time whatever the first wrong character
  for (size_t i = 0; i < token.size(); ++i) diff |= static_cast<unsigned char>(given[i] ^ token[i]);
  return diff == 0;
}

}  // namespace

void parse_serve_address(const std::string& text, std::string& host, int& port) {
  const size_t colon = text.rfind(':');
  host = colon == std::string::npos ? "127.0.0.1" : text.substr(0, colon);
  if (host.size() > 1 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  const std::string p = colon == std::string::npos ? text : text.substr(colon + 1);
  char* end = nullptr;
  const long v = std::strtol(p.c_str(), &end, 10);
  if (p.empty() || *end || v < 0 || v > 65535 || host.empty())
    throw InputError("--serve " + text + ": expected [HOST:]PORT with PORT in [0, 65535] (0: any free port)");
  port = int(v);
}

std::string make_token() {
  std::random_device rd;
  char b[33];
  for (int i = 0; i < 4; ++i) std::snprintf(b + 8 * i, 9, "%08x", unsigned(rd()));
  return b;
}

int serve(const std::vector<std::string>& args, const CliResult& cli, const std::atomic<bool>& stop) {
  std::string host;
  int port = 0;
  parse_serve_address(cli.serve, host, port);
  if (!loopback(host))
    warn("--serve " + cli.serve + ": listening beyond this machine; anyone who reaches " + host +
         " and has the token can drive the renderer (the default is 127.0.0.1)");
  Viewer viewer(args, cli);
  const std::string token = make_token();
  httplib::Server svr;
  svr.set_payload_max_length(kMaxBody);
  // An idle keep-alive connection (a browser tab) holds a worker, and with it the shutdown, for
  // this long: 1 s, not cpp-httplib's 5 (SIGINT took 5.0 s with one open). The page asks every
  // 0.2 s, so its connection is still reused.
  svr.set_keep_alive_timeout(1);
  svr.set_pre_routing_handler([&](const httplib::Request& req, httplib::Response& res) {
    if (req.path.compare(0, 5, "/api/") == 0 && !token_ok(req, token)) {
      refuse(res, 401, "missing or wrong token (?token= or Authorization: Bearer)");
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  svr.Get("/", [&](const httplib::Request&, httplib::Response& res) { res.set_content(kViewerPage, "text/html; charset=utf-8"); });
  svr.Get("/api/state",
          [&](const httplib::Request&, httplib::Response& res) { res.set_content(viewer.state().dump(), "application/json"); });
  svr.Get("/api/image.png", [&](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content(viewer.png(), "image/png");
  });
  svr.Get("/api/image.exr", [&](const httplib::Request&, httplib::Response& res) {
    res.set_header("Content-Disposition", "attachment; filename=\"render.exr\"");
    res.set_content(viewer.exr(), "image/x-exr");
  });
  auto post = [&](void (Viewer::*what)(const json&)) {
    return [&viewer, what](const httplib::Request& req, httplib::Response& res) {
      json body;
      try {
        body = json::parse(req.body);
      } catch (const json::exception& e) {
        return refuse(res, 400, std::string("the body is not JSON: ") + e.what());
      }
      try {
        (viewer.*what)(body);
      } catch (const InputError& e) {
        return refuse(res, 400, e.what());
      }
      res.set_content(viewer.state().dump(), "application/json");
    };
  };
  svr.Post("/api/view", post(&Viewer::post_view));
  svr.Post("/api/settings", post(&Viewer::post_settings));
  svr.set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr) { refuse(res, 500, "internal error"); });

  if (port == 0)
    port = svr.bind_to_any_port(host);
  else if (!svr.bind_to_port(host, port))
    port = -1;
  if (port < 0)
    throw InputError("--serve " + cli.serve + ": cannot listen on " + host + " (the port is taken, or the address is not this machine's)");
  const std::string shown = host.find(':') != std::string::npos ? "[" + host + "]" : host;
  std::printf("[PathTracer] Serving on http://%s:%d/?token=%s\n", shown.c_str(), port, token.c_str());
  std::fflush(stdout);

  std::thread render([&] { viewer.render_loop(); });
  // A stop request ends the server; stop() before listen_after_bind runs does nothing, so the
  // watcher asks until listening has ended.
  std::atomic<bool> listening_done{false};
  std::thread watch([&] {
    while (!listening_done.load()) {
      if (stop.load()) {
        viewer.quit();
        svr.stop();
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  svr.listen_after_bind();
  listening_done = true;
  viewer.quit();
  render.join();
  watch.join();
  log_line("Viewer stopped.");
  return 0;
}

}  // namespace pt
