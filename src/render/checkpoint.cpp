#include "render/checkpoint.hpp"

#include "core/error.hpp"
#include "core/hash.hpp"

#include <cstring>

namespace pt {

namespace {

constexpr uint64_t kAnyLength = ~uint64_t(0);
constexpr char kMagic[8] = {'P', 'T', 'C', 'K', 'P', 'T', '0', '2'};

class Writer {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  template <class T>
  void put(const std::vector<T>& v) {
    put(uint64_t(v.size()));
    if (!v.empty()) out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  std::string out;
};

class Reader {
 public:
  Reader(const std::string& b, const std::string& name) : b_(b), name_(name) {}
  template <class T>
  void get(T& v) {
    need(sizeof v);
    std::memcpy(&v, b_.data() + pos_, sizeof v);
    pos_ += sizeof v;
  }
  template <class T>
  void get(std::vector<T>& v, uint64_t expect) {
    uint64_t n = 0;
    get(n);
    if (n > b_.size()) throw InputError(name_ + ": checkpoint is cut short (an array of " + std::to_string(n) + " values)");
    // An empty array is a mode's unused one (-a keeps no sample ranges).
    if (expect != kAnyLength && n != expect && n != 0)
      throw InputError(name_ + ": checkpoint holds an array of " + std::to_string(n) + " values where " + std::to_string(expect) +
                       " belong: it is not of this image");
    need(n * sizeof(T));
    v.resize(n);
    if (n) std::memcpy(v.data(), b_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
  }

 private:
  void need(size_t n) {
    if (pos_ + n > b_.size()) throw InputError(name_ + ": checkpoint is cut short (" + std::to_string(b_.size()) + " bytes)");
  }
  const std::string& b_;
  const std::string& name_;
  size_t pos_ = 0;
};

}  // namespace

std::string RenderState::serialize() const {
  Writer w;
  w.out.append(kMagic, sizeof kMagic);
  const std::string k = key.serialize();
  w.put(std::vector<char>(k.begin(), k.end()));
  w.put(int32_t(film.width));
  w.put(int32_t(film.height));
  w.put(uint8_t(film.moments));
  w.put(uint8_t(film.rgb_moments));
#define PT_STATE_PUT(type, name, ...) w.put(name);
  PT_RENDER_STATE_SCALARS(PT_STATE_PUT)
  w.put(tile_done);
  for (const auto* v : film.sums()) w.put(*v);
  w.put(film.n);
  PT_RENDER_STATE_PIXEL_ARRAYS(PT_STATE_PUT)
#undef PT_STATE_PUT
  w.put(fnv1a(w.out.data(), w.out.size()));
  return w.out;
}

RenderState RenderState::parse(const std::string& bytes, const std::string& name) {
  if (bytes.size() < sizeof kMagic + 8 || std::memcmp(bytes.data(), kMagic, 6) != 0)
    throw InputError(name + (bytes.empty() ? ": the checkpoint file is empty" : ": not a pathtracer checkpoint (no PTCKPT header)"));
  if (std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    throw InputError(name + ": checkpoint of format " + bytes.substr(0, 8) + ", written by another build; this one reads " +
                     std::string(kMagic, sizeof kMagic));
  uint64_t sum = 0;
  std::memcpy(&sum, bytes.data() + bytes.size() - 8, 8);
  if (fnv1a(bytes.data(), bytes.size() - 8) != sum)
    throw InputError(name + ": checkpoint is corrupted or cut short (its checksum does not match)");
  const std::string body = bytes.substr(sizeof kMagic, bytes.size() - sizeof kMagic - 8);
  Reader r(body, name);
  RenderState s;
  int32_t w = 0, h = 0;
  uint8_t moments = 0, rgb = 0;
  std::vector<char> key;
  r.get(key, kAnyLength);
  s.key = RenderKey::parse(std::string(key.begin(), key.end()), name);
  r.get(w);
  r.get(h);
  r.get(moments);
  r.get(rgb);
  if (w <= 0 || h <= 0 || int64_t(w) * h > (int64_t(1) << 31)) throw InputError(name + ": checkpoint has an impossible image size");
  s.film = Film(w, h, moments != 0, rgb != 0);
  const uint64_t np = uint64_t(w) * uint64_t(h);
#define PT_STATE_GET(type, name, ...) r.get(s.name);
  PT_RENDER_STATE_SCALARS(PT_STATE_GET)
#undef PT_STATE_GET
  r.get(s.tile_done, kAnyLength);
  for (auto* v : s.film.sums()) r.get(*v, v->empty() ? 0 : np);
  r.get(s.film.n, np);
#define PT_STATE_GET(type, name) r.get(s.name, np);
  PT_RENDER_STATE_PIXEL_ARRAYS(PT_STATE_GET)
#undef PT_STATE_GET
  return s;
}

}  // namespace pt
