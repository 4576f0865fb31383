// The live viewer's API (--serve): the token, the refusals (401, 404, 413, 400 naming the field),
// the command that reproduces the image, many clients at once and a client that vanishes
// mid-frame, SIGINT. The page in a real browser: tests/viewer/browser_test.cjs.
#include "app/viewer.hpp"
#include "core/error.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include <arpa/inet.h>
#include <csignal>
#include <netinet/in.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

extern char** environ;

using namespace pt;
using nlohmann::json;

namespace {

/// pathtracer --serve 127.0.0.1:0 with `flags`, its URL read from its first line.
struct Server {
  pid_t pid = -1;
  int out = -1;
  std::string log, host, token;
  int port = 0;
  explicit Server(const std::string& flags) {
    int p[2];
    REQUIRE(::pipe(p) == 0);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, p[1], 1);
    posix_spawn_file_actions_adddup2(&fa, p[1], 2);
    posix_spawn_file_actions_addclose(&fa, p[0]);
    const std::string cmd = std::string("exec ") + PT_PATHTRACER_BIN + " --serve 127.0.0.1:0 " + flags;
    const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
    REQUIRE(posix_spawn(&pid, "/bin/sh", &fa, nullptr, const_cast<char**>(argv), environ) == 0);
    posix_spawn_file_actions_destroy(&fa);
    ::close(p[1]);
    out = p[0];
    while (log.find('\n', log.find("Serving on")) == std::string::npos) {
      char b[256];
      const ssize_t n = ::read(out, b, sizeof b);
      if (n <= 0) break;
      log.append(b, size_t(n));
    }
    CAPTURE(log);
    const size_t at = log.find("Serving on http://");
    REQUIRE(at != std::string::npos);
    const size_t colon = log.find(':', at + 18), slash = log.find('/', colon);
    host = log.substr(at + 18, colon - at - 18);
    port = std::atoi(log.c_str() + colon + 1);
    token = log.substr(log.find("token=", slash) + 6, 32);
  }
  ~Server() { stop(); }
  /// SIGINT; the exit status (-1 if it had to be killed).
  int stop() {
    if (pid < 0) return -1;
    ::kill(pid, SIGINT);
    int status = 0;
    for (int i = 0; i < 200 && ::waitpid(pid, &status, WNOHANG) == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(25));
    if (::waitpid(pid, &status, WNOHANG) == 0) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      status = -1;
    }
    pid = -1;
    char b[4096];
    ssize_t n;
    while ((n = ::read(out, b, sizeof b)) > 0) log.append(b, size_t(n));
    ::close(out);
    return status < 0 ? -1 : WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  httplib::Client client() const { return httplib::Client(host, port); }
  std::string q(const std::string& path) const { return path + (path.find('?') == std::string::npos ? "?" : "&") + "token=" + token; }
  json state() const {
    auto r = client().Get(q("/api/state").c_str());
    REQUIRE(r);
    return json::parse(r->body);
  }
  /// The state once the render is done; gives up after 2 minutes (a guard against a hang, not a
  /// time the render must meet: the sanitizer build on a busy machine took over 10 s).
  json wait_done() const {
    json s;
    for (int i = 0; i < 4800; ++i) {
      s = state();
      if (s["done"].get<bool>()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
    return s;
  }
};

const std::string kScene = test::source_path("scenes/cornell_spheres.dae");

int post_status(const Server& s, const std::string& path, const std::string& body, std::string* error = nullptr) {
  auto r = s.client().Post(s.q(path).c_str(), body, "application/json");
  if (!r) return -1;
  if (error && r->status != 200) *error = json::parse(r->body)["error"].get<std::string>();
  return r->status;
}

}  // namespace

TEST_CASE("viewer: [HOST:]PORT, the token") {
  std::string host;
  int port = 0;
  parse_serve_address("8080", host, port);
  CHECK(host == "127.0.0.1");
  CHECK(port == 8080);
  parse_serve_address("0.0.0.0:0", host, port);
  CHECK(host == "0.0.0.0");
  parse_serve_address("[::1]:9000", host, port);
  CHECK(host == "::1");
  CHECK(port == 9000);
  CHECK_THROWS_AS(parse_serve_address("localhost:http", host, port), InputError);
  CHECK_THROWS_AS(parse_serve_address("70000", host, port), InputError);
  CHECK(make_token().size() == 32);
  CHECK(make_token() != make_token());
}

TEST_CASE("viewer: every /api request needs the token; the rest is 404; bodies over 64 KiB are 413") {
  Server s("-t 2 -r 64 48 -s 4 " + kScene);
  auto c = s.client();
  CHECK(c.Get("/api/state")->status == 401);
  CHECK(c.Get("/api/state?token=0123456789abcdef0123456789abcdef")->status == 401);
  CHECK(c.Get("/api/image.png")->status == 401);
  CHECK(c.Post("/api/view", "{}", "application/json")->status == 401);
  CHECK(c.Get(s.q("/api/state").c_str())->status == 200);
  httplib::Headers bearer{{"Authorization", "Bearer " + s.token}};
  CHECK(c.Get("/api/state", bearer)->status == 200);
  CHECK(c.Get("/")->status == 200);  // the page itself; it reads the token from its own URL
  CHECK(c.Get("/")->body.find("<canvas id=\"view\"") != std::string::npos);
  CHECK(c.Get("/etc/passwd")->status == 404);
  CHECK(c.Get(s.q("/api/nothing").c_str())->status == 404);
  CHECK(c.Get("/../../etc/passwd")->status == 404);
  CHECK(post_status(s, "/api/settings", std::string(70 * 1024, ' ')) == 413);
  CHECK(s.stop() == 130);
}

TEST_CASE("viewer: a malformed or out-of-range value is 400 naming the field; no request names a file") {
  Server s("-t 2 -r 64 48 --spp=4 -m2 --serve-maps " + test::shared_path("envmaps/courtyard.exr") + " " + kScene);
  CHECK(s.state()["command"].get<std::string>().find("--spp 4 --max-depth 2") != std::string::npos);  // = and joined values apart
  struct Bad {
    const char* path;
    const char* body;
    const char* needle;
  };
  const Bad cases[] = {
      {"/api/settings", "not json", "the body is not JSON"},
      {"/api/settings", "[1, 2]", "the body must be a JSON object"},
      {"/api/settings", "{\"spp\": 0}", "field 'spp': 0 is out of range"},
      {"/api/settings", "{\"spp\": \"many\"}", "field 'spp': expected an integer"},
      {"/api/settings", "{\"max-depth\": 1.5}", "field 'max-depth': expected an integer"},
      {"/api/settings", "{\"mode\": \"fancy\"}", "field 'mode': --mode: expected path, normals, bvh-cost or bvh-boxes"},
      {"/api/settings", "{\"accel\": 3}", "field 'accel': expected a string"},
      {"/api/settings", "{\"env\": 5}", "field 'env': 5 is out of range [0, 1]"},
      {"/api/settings", "{\"env\": \"/etc/passwd\"}", "field 'env': expected an integer"},
      {"/api/settings", "{\"output\": \"/tmp/x.png\"}", "field 'output': unknown"},
      {"/api/settings", "{\"cell\": [0, 0, 0, 4]}", "field 'cell[2]': 0 is out of range"},
      {"/api/settings", "{\"cell\": [70, 0, 4, 4]}", "field 'cell': -p 70 0 4 4: the cell starts outside"},
      {"/api/settings", "{\"exposure\": 1e9}", "field 'exposure'"},
      {"/api/view", "{\"view\": {\"look_from\": [0, 1], \"look_at\": [0, 0, 0]}}",
       "field 'view.look_from': expected an array of 3 numbers"},
      {"/api/view", "{\"view\": {\"look_from\": [0, 1, 5], \"look_at\": [0, 1, 5]}}", "--look-from and --look-at must differ"},
      {"/api/view", "{\"view\": {\"look_from\": [0, 1, 5], \"look_at\": [0, 0, 0], \"vfov\": 500}}",
       "field 'view.vfov': 500 is out of range"},
      {"/api/view", "{\"view\": {\"look_from\": [0, 1, 5], \"look_at\": [0, 0, 0], \"fov\": 5}}", "field 'view.fov': unknown"},
      {"/api/view", "{}", "field 'view': expected an object"},
  };
  const json before = s.state()["options"];
  for (const Bad& b : cases) {
    CAPTURE(b.body);
    std::string error;
    CHECK(post_status(s, b.path, b.body, &error) == 400);
    CHECK(error.find(b.needle) != std::string::npos);
    CAPTURE(error);
  }
  // Nothing was changed by them.
  CHECK(s.state()["options"] == before);
}

TEST_CASE("viewer: the state's command, given -f, writes the PNG bytes the API serves, after view and setting changes") {
  Server s("-t 2 -r 80 60 -s 8 -m 3 --serve-maps " + test::shared_path("envmaps/courtyard.exr") + " " + kScene);
  const std::string dir = test::temp_dir();
  auto same_as_cli = [&](const char* what) {
    const json st = s.wait_done();
    CAPTURE(what);
    REQUIRE(st["done"].get<bool>());
    auto png = s.client().Get(s.q("/api/image.png").c_str());
    REQUIRE(png);
    CHECK(png->status == 200);
    auto r = test::run_cli("--quiet " + st["command"].get<std::string>() + " -f " + dir + "/cli.png");
    CAPTURE(r.output);
    CHECK(r.exit_code == 0);
    CHECK(test::read_text(dir + "/cli.png") == png->body);
    return st;
  };
  const json first = same_as_cli("as started");
  CHECK(first["view"]["look_from"].size() == 3);
  CHECK(first["target_spp"] == 8);
  CHECK(post_status(s, "/api/view", "{\"view\": {\"look_from\": [1, 1.3, 4.2], \"look_at\": [0, 0.9, 0], \"vfov\": 45}}") == 200);
  const json moved = same_as_cli("a new view");
  CHECK(moved["view"]["vfov"].get<double>() == doctest::Approx(45.0).epsilon(1e-5));
  CHECK(post_status(s, "/api/settings", "{\"spp\": 12, \"light-samples\": 2, \"env\": 1, \"exposure\": -0.5, \"cell\": [10, 8, 40, 30]}") ==
        200);
  const json changed = same_as_cli("new settings");
  CHECK(changed["command"].get<std::string>().find("--env " + test::shared_path("envmaps/courtyard.exr")) != std::string::npos);
  CHECK(post_status(s, "/api/settings", "{\"mode\": \"bvh-boxes\", \"bvh-level\": 1, \"accel\": \"median\", \"cell\": null}") == 200);
  same_as_cli("bvh-boxes");
  CHECK(post_status(s, "/api/view", "{\"reset\": true}") == 200);
  const json reset = same_as_cli("reset");
  CHECK(reset["view"] == first["view"]);
  auto exr = s.client().Get(s.q("/api/image.exr").c_str());
  REQUIRE(exr);
  CHECK(exr->body.compare(0, 4, "\x76\x2f\x31\x01") == 0);
}

TEST_CASE("viewer: many clients at once and one that vanishes mid-frame neither crash the server nor stall the render") {
  Server s("-t 2 -r 160 120 -s 64 -m 3 " + kScene);
  std::atomic<int> ok{0}, bad{0};
  std::vector<std::thread> clients;
  for (int t = 0; t < 12; ++t)
    clients.emplace_back([&, t] {
      auto c = s.client();
      for (int i = 0; i < 15; ++i) {
        auto r = (t + i) % 2 ? c.Get(s.q("/api/image.png").c_str()) : c.Get(s.q("/api/state").c_str());
        (r && r->status == 200 ? ok : bad)++;
      }
    });
  // A client that asks for a frame and goes away before reading it.
  for (int k = 0; k < 5; ++k) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(s.port));
    ::inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    const std::string req = "GET " + s.q("/api/image.png") + " HTTP/1.1\r\nHost: x\r\n\r\n";
    CHECK(::send(fd, req.data(), req.size(), 0) == ssize_t(req.size()));
    char b[16];
    ::recv(fd, b, sizeof b, 0);
    ::close(fd);
  }
  for (auto& t : clients) t.join();
  CHECK(ok == 12 * 15);
  CHECK(bad == 0);
  const json st = s.wait_done();
  CHECK(st["done"].get<bool>());
  CHECK(st["spp"] == 64);
  CHECK(s.stop() == 130);
  CHECK(s.log.find("Viewer stopped.") != std::string::npos);
}

TEST_CASE("viewer: listening beyond loopback warns; a bad --serve is refused") {
  Server s("-t 1 -r 32 24 -s 1 --serve 0.0.0.0:0 " + kScene);
  CHECK(s.stop() == 130);
  CHECK(s.log.find("listening beyond this machine") != std::string::npos);
  auto r = test::run_cli("--serve nowhere:port " + kScene);
  CHECK(r.exit_code == 1);
  CHECK(r.output.find("--serve nowhere:port: expected [HOST:]PORT") != std::string::npos);
}

TEST_CASE("viewer: with --checkpoint, SIGINT writes it, and --resume of it with the state's command finishes that render") {
  const std::string dir = test::temp_dir(), ck = dir + "/ck.bin";
  Server s("-t 2 -r 96 72 -s 1024 -m 3 --checkpoint " + ck + " " + kScene);
  CHECK(post_status(s, "/api/view", "{\"view\": {\"look_from\": [0.5, 1.1, 4.6], \"look_at\": [0, 0.9, 0]}}") == 200);
  json st;
  for (int i = 0; i < 200; ++i) {  // until a few passes of the new view are done
    st = s.state();
    if (st["spp"].get<int>() >= 4 && st["options"].contains("look-from")) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  const std::string command = st["command"].get<std::string>();
  CHECK(s.stop() == 130);
  CAPTURE(s.log);
  REQUIRE(test::file_exists(ck));
  CHECK(s.log.find("Checkpoint written: " + ck) != std::string::npos);
  auto resumed = test::run_cli("--quiet " + command + " --resume " + ck + " -f " + dir + "/resumed.png --hdr " + dir + "/resumed.pfm");
  CAPTURE(resumed.output);
  REQUIRE(resumed.exit_code == 0);
  REQUIRE(test::run_cli("--quiet " + command + " --hdr " + dir + "/ref.pfm -f " + dir + "/ref.png").exit_code == 0);
  CHECK(test::read_text(dir + "/resumed.pfm") == test::read_text(dir + "/ref.pfm"));
}

TEST_CASE("viewer: a change cancels a debug-mode render too (they stop at the next tile)") {
  // bvh-boxes at depth 3 tests every ray against 512 boxes: seconds of work, long enough to cut.
  Server s("-t 2 -r 480 360 -s 16 --mode bvh-boxes --bvh-level 3 " + test::shared_scene("meshedit/cow.dae"));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  REQUIRE(s.state()["done"] == false);
  CHECK(post_status(s, "/api/settings", "{\"mode\": \"normals\", \"spp\": 1}") == 200);
  const json st = s.wait_done();
  CHECK(st["done"].get<bool>());
  CHECK(st["cancel_ms"].get<double>() >= 0.0);  // the bvh-boxes render was stopped, not finished
  CHECK(s.stop() == 130);
  CHECK(s.log.find("Viewer: the pass in progress stopped") != std::string::npos);
}
