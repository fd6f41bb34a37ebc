// fumee_vdb_check.cpp: the structural check declared in fumee_vdb_check.h.
//
// The layout walked here is the one OpenVDB 3 to 11 writes and io::File reads
// (file format versions 222 to 224, with grid offsets):
//
//   header     int64 magic, uint32 format version, uint32 library major and minor,
//              uint8 has-grid-offsets, 36-character ASCII UUID
//   metadata   uint32 count, then (string key, string type, uint32 size, value)
//   grids      int32 count, then per grid a descriptor (string unique name,
//              string tree type, string instance parent, int64 grid, block and
//              end offsets) followed at the grid offset by: uint32 compression
//              flags, metadata, transform (string map type, coefficients), and
//              for a tree of its own the topology (int32 buffer count, root
//              background, tiles, internal nodes with masks and compressed
//              values, leaf masks) then, at the block offset, the leaf buffers.
//   strings    uint32 length then the bytes.
//
// Value blocks (Compression.h, readCompressedValues): int8 mask-compression tag,
// optional inactive values and selection mask, then the values, raw or as a
// zlib or Blosc block (int64 size, negative for stored raw).

#include "fumee_vdb_check.h"

#include <Imath/half.h>
#include <blosc.h>
#include <zlib.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <set>
#include <stdexcept>
#include <string>
#include <tuple>
#include <type_traits>
#include <vector>

namespace fumee_check {
namespace {

constexpr int64_t kMagic = 0x56444220;
constexpr uint32_t kMinVersion = 222;  // node mask compression, per-grid compression
constexpr uint32_t kMaxVersion = 224;
constexpr uint32_t kZip = 0x1, kActiveMask = 0x2, kBlosc = 0x4;
constexpr int8_t kAllValues = 6;  // NO_MASK_AND_ALL_VALS
constexpr uint32_t kMaxNameBytes = 1u << 16;

// A problem found in the file; the message says what and where.
struct Bad : std::runtime_error {
    using std::runtime_error::runtime_error;
};

std::string num(uint64_t v) { return std::to_string(v); }

// The text of a description given as a string or as a callable that builds it (so that
// the per-leaf descriptions are built only when something is wrong).
template <typename W>
std::string describe(const W &what) {
    if constexpr (std::is_convertible_v<const W &, std::string>) return what;
    else return what();
}

// pread of exactly n bytes at offset `at`, retried on interruption.
void pread_all(int fd, void *dst, uint64_t n, uint64_t at) {
    char *p = static_cast<char *>(dst);
    uint64_t done = 0;
    while (done < n) {
        const ssize_t r = ::pread(fd, p + done, n - done, static_cast<off_t>(at + done));
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0)
            throw Bad("read error at offset " + num(at + done) + " (" +
                      (r < 0 ? std::string(std::strerror(errno)) : std::string("end of file")) + ")");
        done += static_cast<uint64_t>(r);
    }
}

// Reads a file through pread with every request bounded by the file's size, through a
// read-ahead window so that the many small fields of a large tree cost no system call each.
class Input {
public:
    Input(int fd, uint64_t size, uint64_t window = 1u << 20)
        : window_(std::max<uint64_t>(window, 64)), fd_(fd), size_(size) {}

    uint64_t pos() const { return pos_; }
    uint64_t size() const { return size_; }
    uint64_t left() const { return size_ - pos_; }

    // Throws unless n more bytes exist from the current position.
    void need(uint64_t n, const std::string &what) const {
        if (n > left())
            throw Bad("truncated or corrupt: " + what + " needs " + num(n) + " bytes at offset " +
                      num(pos_) + " but the file has only " + num(left()) + " left");
    }

    void read(void *dst, uint64_t n, const std::string &what) {
        need(n, what);
        char *p = static_cast<char *>(dst);
        if (pos_ >= win_pos_ && pos_ + n <= win_pos_ + win_.size()) {
            if (n) std::memcpy(p, win_.data() + (pos_ - win_pos_), n);
        } else if (n >= window_ / 4) {
            pread_all(fd_, p, n, pos_);
        } else {
            const uint64_t len = std::min<uint64_t>(window_, size_ - pos_);
            win_.resize(len);
            win_pos_ = pos_;
            pread_all(fd_, win_.data(), len, pos_);
            std::memcpy(p, win_.data(), n);
        }
        pos_ += n;
    }

    void skip(uint64_t n, const std::string &what) {
        need(n, what);
        pos_ += n;
    }

    // The next n bytes (which must exist), in the window when they fit, else in a buffer
    // of their own; valid until the next read.
    const uint8_t *view(uint64_t n) {
        const uint8_t *p;
        if (pos_ >= win_pos_ && pos_ + n <= win_pos_ + win_.size()) {
            p = win_.data() + (pos_ - win_pos_);
        } else if (n <= window_) {
            const uint64_t len = std::min<uint64_t>(window_, size_ - pos_);
            win_.resize(len);
            win_pos_ = pos_;
            pread_all(fd_, win_.data(), len, pos_);
            p = win_.data();
        } else {
            big_.resize(n);
            pread_all(fd_, big_.data(), n, pos_);
            p = big_.data();
        }
        pos_ += n;
        return p;
    }

    void seek(uint64_t p) { pos_ = p; }

    template <typename T>
    T get(const std::string &what) {
        T v{};
        read(&v, sizeof(T), what);
        return v;
    }

    // get() for the per-leaf fields: the description is built only on failure.
    template <typename T, typename What>
    T get_lazy(What what) {
        if (sizeof(T) > left()) need(sizeof(T), what());
        T v{};
        read(&v, sizeof(T), std::string());
        return v;
    }

    std::vector<uint8_t> bytes(uint64_t n, const std::string &what) {
        need(n, what);
        std::vector<uint8_t> v(n);
        if (n) read(v.data(), n, what);
        return v;
    }

    std::string str(const std::string &what, uint64_t max_len) {
        const uint32_t n = get<uint32_t>(what + " length");
        if (n > max_len)
            throw Bad("corrupt: " + what + " claims " + num(n) + " bytes (at most " + num(max_len) +
                      " allowed) at offset " + num(pos_ - 4));
        need(n, what);
        std::string s(n, '\0');
        if (n) read(&s[0], n, what);
        return s;
    }

private:
    uint64_t window_;
    int fd_;
    uint64_t size_;
    uint64_t pos_ = 0;
    std::vector<uint8_t> win_;
    uint64_t win_pos_ = 0;
    std::vector<uint8_t> big_;
};

// Size in bytes of the fixed-size metadata types OpenVDB registers, 0 if not one.
uint32_t fixed_meta_size(const std::string &type) {
    static const std::pair<const char *, uint32_t> sizes[] = {
        {"bool", 1},   {"int32", 4},  {"int64", 8},  {"float", 4},  {"double", 8},
        {"vec2i", 8},  {"vec2s", 8},  {"vec2d", 16}, {"vec3i", 12}, {"vec3s", 12},
        {"vec3d", 24}, {"vec4i", 16}, {"vec4s", 16}, {"vec4d", 32}, {"mat4s", 64},
        {"mat4d", 128}, {"ptidx32", 4}, {"ptidx64", 8}, {"ptdataidx32", 4}, {"ptdataidx64", 8}};
    for (const auto &s : sizes)
        if (type == s.first) return s.second;
    return 0;
}

// Decompresses a Blosc block of n bytes at src, requiring exactly `expected` bytes out, into
// out (or a scratch buffer when out is null); with `padded`, also a block padded to 128 bytes
// (how OpenVDB compresses small metadata arrays).
template <typename W>
void check_blosc(const uint8_t *src, uint64_t n, uint64_t expected, const W &w,
                 bool padded = false, uint8_t *out = nullptr) {
    auto what = [&] { return describe(w); };
    if (n < BLOSC_MIN_HEADER_LENGTH)
        throw Bad("corrupt: " + what() + ": Blosc block of " + num(n) +
                  " bytes is shorter than its header");
    size_t nbytes = 0, cbytes = 0, blocksize = 0;
    blosc_cbuffer_sizes(src, &nbytes, &cbytes, &blocksize);
    const bool pad_ok = padded && nbytes == 128 && expected <= 128;
    if (cbytes != n || (nbytes != expected && !pad_ok))
        throw Bad("corrupt: " + what() + ": Blosc block header claims " + num(nbytes) +
                  " bytes from " + num(cbytes) + ", but the block has " + num(n) +
                  " bytes and must give " + num(expected));
    std::vector<uint8_t> scratch;
    if (!out || nbytes != expected) {
        scratch.resize(nbytes ? nbytes : 1);
        out = scratch.data();
    }
    const int got = blosc_decompress_ctx(src, out, nbytes, 1);
    if (got < 0 || static_cast<uint64_t>(got) != nbytes)
        throw Bad("corrupt: " + what() + ": Blosc block decompresses to " +
                  (got < 0 ? std::string("an error") : num(static_cast<uint64_t>(got)) + " bytes") +
                  ", expected " + num(expected));
}

void check_blosc(const std::vector<uint8_t> &src, uint64_t expected, const std::string &what,
                 bool padded = false) {
    check_blosc(src.data(), src.size(), expected, what, padded);
}

// Inflates a zlib block of n bytes at src, requiring a complete stream of exactly `expected`
// bytes, into out (or a scratch buffer when out is null).
template <typename W>
void check_zip(const uint8_t *src, uint64_t n, uint64_t expected, const W &w,
               uint8_t *out = nullptr) {
    auto what = [&] { return describe(w); };
    // One byte more than expected, so that a longer stream is seen as one.
    std::vector<uint8_t> scratch;
    uint8_t extra = 0;
    z_stream z;
    std::memset(&z, 0, sizeof(z));
    if (inflateInit(&z) != Z_OK) throw Bad("zlib could not start");
    z.next_in = const_cast<Bytef *>(src);
    z.avail_in = static_cast<uInt>(n);
    if (!out) {
        scratch.resize(expected + 1);
        z.next_out = scratch.data();
        z.avail_out = static_cast<uInt>(scratch.size());
    } else {
        z.next_out = out;
        z.avail_out = static_cast<uInt>(expected);
    }
    int rc = inflate(&z, Z_FINISH);
    if (out && rc != Z_STREAM_END && z.avail_out == 0) {
        z.next_out = &extra;
        z.avail_out = 1;
        rc = inflate(&z, Z_FINISH);
    }
    const uint64_t got = z.total_out;
    inflateEnd(&z);
    if (rc != Z_STREAM_END || got != expected)
        throw Bad("corrupt: " + what() + ": zlib block " +
                  (rc == Z_STREAM_END ? "decompresses to " + num(got) + " bytes"
                                      : std::string("does not decompress (") +
                                            (z.msg ? z.msg : "incomplete or damaged") + ")") +
                  ", expected " + num(expected));
}

// One value block as OpenVDB's io::readData reads it: raw, or a sized zlib/Blosc block.
// With `out`, its `bytes` bytes are stored there; with `decompress` false (and no out), a
// Blosc block's header is checked against the sizes but its content is not decompressed.
template <typename W>
void check_data(Input &in, uint32_t compression, uint64_t bytes, const W &w,
                uint8_t *out = nullptr, bool decompress = true) {
    auto what = [&] { return describe(w); };
    auto raw = [&] {
        if (bytes > in.left()) in.need(bytes, what() + " values");
        if (out) in.read(out, bytes, std::string());
        else in.skip(bytes, std::string());
    };
    if (!(compression & (kZip | kBlosc))) {
        raw();
        return;
    }
    const uint64_t at = in.pos();
    const int64_t n = in.get_lazy<int64_t>([&] { return what() + " block size"; });
    if (n <= 0) {
        if (n == INT64_MIN || static_cast<uint64_t>(-n) != bytes)
            throw Bad("corrupt: " + what() + ": stored block of " + std::to_string(-n) +
                      " bytes at offset " + num(at) + ", expected " + num(bytes));
        raw();
        return;
    }
    if (static_cast<uint64_t>(n) > in.left())
        in.need(static_cast<uint64_t>(n), what() + " compressed block");
    auto where = [&] { return what() + " at offset " + num(at); };
    if (!decompress && !out) {
        if (compression & kBlosc) {
            if (static_cast<uint64_t>(n) < BLOSC_MIN_HEADER_LENGTH)
                throw Bad("corrupt: " + where() + ": Blosc block of " +
                          num(static_cast<uint64_t>(n)) + " bytes is shorter than its header");
            uint8_t head[BLOSC_MIN_HEADER_LENGTH];
            in.read(head, sizeof(head), std::string());
            size_t nbytes = 0, cbytes = 0, blocksize = 0;
            blosc_cbuffer_sizes(head, &nbytes, &cbytes, &blocksize);
            if (cbytes != static_cast<uint64_t>(n) || nbytes != bytes)
                throw Bad("corrupt: " + where() + ": Blosc block header claims " + num(nbytes) +
                          " bytes from " + num(cbytes) + ", but the block has " +
                          num(static_cast<uint64_t>(n)) + " bytes and must give " + num(bytes));
            in.skip(static_cast<uint64_t>(n) - sizeof(head), std::string());
        } else {
            in.skip(static_cast<uint64_t>(n), std::string());
        }
        return;
    }
    const uint8_t *src = in.view(static_cast<uint64_t>(n));
    if (compression & kBlosc)
        check_blosc(src, static_cast<uint64_t>(n), bytes, where, false, out);
    else
        check_zip(src, static_cast<uint64_t>(n), bytes, where, out);
}

// The value type of a tree, as stored.
struct ValueLayout {
    uint32_t full = 0;  // bytes of one value in root tiles, backgrounds, inactive values
    uint32_t disk = 0;  // bytes of one value in node and leaf value blocks
    bool half = false;  // real values stored as half: an empty block is omitted entirely
    uint32_t comps = 1; // components of one value (3 for vectors)
    bool real = false;  // float or double components (the types fumee reads as float)
};

// Checks one MetaMap; with `leaf_count_out`, records the delayed-load leaf count.
void check_meta_map(Input &in, const std::string &where, std::string *grid_name,
                    int64_t *delayed_count, int64_t *voxel_count) {
    const uint32_t count = in.get<uint32_t>(where + " metadata count");
    // Each entry holds at least two string lengths and a value size.
    if (static_cast<uint64_t>(count) * 12 > in.left())
        throw Bad("corrupt: " + where + " claims " + num(count) + " metadata entries at offset " +
                  num(in.pos() - 4) + ", more than the " + num(in.left()) + " bytes left can hold");
    for (uint32_t i = 0; i < count; ++i) {
        const std::string key = in.str(where + " metadata key", kMaxNameBytes);
        const std::string type = in.str(where + " metadata '" + key + "' type", kMaxNameBytes);
        const std::string what = where + " metadata '" + key + "'";
        const uint32_t size = in.get<uint32_t>(what + " size");
        in.need(size, what);
        const uint64_t start = in.pos();
        if (const uint32_t fixed = fixed_meta_size(type)) {
            if (size != fixed)
                throw Bad("corrupt: " + what + " of type " + type + " has " + num(size) +
                          " bytes, expected " + num(fixed));
            if (type == "bool") {
                const uint8_t b = in.get<uint8_t>(what);
                if (b > 1) throw Bad("corrupt: " + what + " holds bool byte " + num(b));
            } else if (type == "int64" && key == "file_voxel_count" && voxel_count) {
                *voxel_count = in.get<int64_t>(what);
            } else {
                in.skip(size, what);
            }
        } else if (type == "string") {
            std::string v(size, '\0');
            if (size) in.read(&v[0], size, what);
            if (key == "name" && grid_name) *grid_name = v;
        } else if (type == "__delayedload" && size > 0) {
            // DelayedLoadMetadata: leaf count, mask block, compressed-size block.
            const uint32_t leaves = in.get<uint32_t>(what + " leaf count");
            if (leaves > in.size() / 64)
                throw Bad("corrupt: " + what + " claims " + num(leaves) +
                          " leaves, more than the file can hold");
            const uint32_t mask_bytes = in.get<uint32_t>(what + " mask size");
            if (mask_bytes > 0)
                check_blosc(in.bytes(mask_bytes, what + " masks"), leaves, what + " masks", true);
            else
                in.skip(leaves, what + " masks");
            const uint32_t size_bytes = in.get<uint32_t>(what + " sizes size");
            if (size_bytes != UINT32_MAX) {
                if (size_bytes > 0)
                    check_blosc(in.bytes(size_bytes, what + " sizes"), uint64_t(leaves) * 8,
                                what + " sizes", true);
                else
                    in.skip(uint64_t(leaves) * 8, what + " sizes");
            }
            if (in.pos() - start > size)
                throw Bad("corrupt: " + what + " holds " + num(in.pos() - start) +
                          " bytes but declares " + num(size));
            in.seek(start + size);
            if (delayed_count) *delayed_count = leaves;
        } else {
            in.skip(size, what);
        }
    }
}

// Checks a map's coefficients: all finite.
void check_doubles(Input &in, uint32_t count, const std::string &what) {
    for (uint32_t i = 0; i < count; ++i) {
        const double d = in.get<double>(what);
        if (!std::isfinite(d))
            throw Bad("corrupt: " + what + " has a non-finite coefficient at offset " +
                      num(in.pos() - 8));
    }
}

void check_map(Input &in, const std::string &where, bool allow_frustum) {
    const std::string type = in.str(where + " transform type", kMaxNameBytes);
    const std::string what = where + " transform '" + type + "'";
    if (type == "AffineMap" || type == "UnitaryMap")
        check_doubles(in, 16, what);
    else if (type == "ScaleMap" || type == "UniformScaleMap")
        check_doubles(in, 15, what);
    else if (type == "TranslationMap")
        check_doubles(in, 3, what);
    else if (type == "ScaleTranslateMap" || type == "UniformScaleTranslateMap")
        check_doubles(in, 18, what);
    else if (type == "NonlinearFrustumMap" && allow_frustum) {
        check_doubles(in, 6 + 2, what);  // bounding box, taper, depth
        check_map(in, where + " frustum", false);
    } else
        throw Bad("corrupt: " + where + " has unknown transform type '" + type + "'");
}

int popcount_words(const uint64_t *mask, uint32_t words) {
    int n = 0;
    for (uint32_t i = 0; i < words; ++i) n += __builtin_popcountll(mask[i]);
    return n;
}

// Converts `count` stored components at src (half, float or double; `bytes` each) to float.
void to_float(const uint8_t *src, uint32_t bytes, bool half, uint64_t count, float *dst) {
    if (half) {
        for (uint64_t i = 0; i < count; ++i) {
            uint16_t h;
            std::memcpy(&h, src + 2 * i, 2);
            dst[i] = imath_half_to_float(h);
        }
    } else if (bytes == 8) {
        for (uint64_t i = 0; i < count; ++i) {
            double d;
            std::memcpy(&d, src + 8 * i, 8);
            dst[i] = static_cast<float>(d);
        }
    } else {
        std::memcpy(dst, src, count * 4);
    }
}

// Scratch buffers of one decoding thread.
struct Scratch {
    std::vector<uint8_t> disk;
    std::vector<float> active;
};

// One node's value block (readCompressedValues): tag, inactive values, selection mask, values.
// value_mask holds num_values/64 words. With `out` (num_values * comps floats) the values are
// decoded as OpenVDB does: the stored ones, and the inactive ones restored from the tag's
// inactive values (background, its negative, or stored ones, chosen by the selection mask);
// bg is the background's comps floats. Without `out`, the block is checked and skipped, its
// data decompressed only when `decompress`.
template <typename What>
void check_values(Input &in, uint32_t compression, const ValueLayout &v, const uint64_t *value_mask,
                  uint32_t num_values, What what, bool decompress = true, float *out = nullptr,
                  const float *bg = nullptr, Scratch *scratch = nullptr) {
    const int8_t tag = in.get_lazy<int8_t>([&] { return what() + " compression tag"; });
    if (tag < 0 || tag > kAllValues)
        throw Bad("corrupt: " + what() + " has unknown compression tag " + std::to_string(tag) +
                  " at offset " + num(in.pos() - 1));
    const uint32_t c = v.comps;
    float inactive0[3] = {0, 0, 0}, inactive1[3] = {0, 0, 0};
    if (out) {
        for (uint32_t k = 0; k < c; ++k) {
            inactive1[k] = bg[k];
            inactive0[k] = tag == 0 ? bg[k] : -bg[k];
        }
    }
    auto inactive = [&](float *dst) {
        uint8_t raw[24];
        if (v.full > sizeof(raw)) throw Bad("corrupt: value too large");
        if (v.full > in.left()) in.need(v.full, what() + " inactive value");
        if (out) {
            in.read(raw, v.full, std::string());
            to_float(raw, v.full / c, false, c, dst);
        } else {
            in.skip(v.full, std::string());
        }
    };
    if (tag == 2 || tag == 4 || tag == 5) inactive(inactive0);
    if (tag == 5) inactive(inactive1);
    uint64_t selection[512] = {};
    const uint32_t words = num_values / 64;
    if (tag == 3 || tag == 4 || tag == 5) {
        if (num_values / 8 > in.left()) in.need(num_values / 8, what() + " selection mask");
        if (out) in.read(selection, num_values / 8, std::string());
        else in.skip(num_values / 8, std::string());
    }
    const uint64_t count = ((compression & kActiveMask) && tag != kAllValues)
                               ? static_cast<uint64_t>(popcount_words(value_mask, words))
                               : num_values;
    if (!out) {
        if (v.half && count == 0) return;  // io::HalfReader reads nothing for no values
        check_data(in, compression, count * v.disk, what, nullptr, decompress);
        return;
    }
    Scratch local;
    Scratch &s = scratch ? *scratch : local;
    const uint64_t n = count * c;
    float *active = out;
    if (count != num_values) {
        s.active.resize(n ? n : 1);
        active = s.active.data();
    }
    if (!(v.half && count == 0)) {
        if (!v.half && v.disk == 4 * c) {
            check_data(in, compression, count * v.disk, what, reinterpret_cast<uint8_t *>(active));
        } else {
            s.disk.resize(count * v.disk > 0 ? count * v.disk : 1);
            check_data(in, compression, count * v.disk, what, s.disk.data());
            to_float(s.disk.data(), v.disk / c, v.half, n, active);
        }
    }
    if (count != num_values) {
        uint64_t a = 0;
        for (uint32_t i = 0; i < num_values; ++i) {
            const float *src;
            if ((value_mask[i >> 6] >> (i & 63)) & 1) src = active + c * a++;
            else src = ((selection[i >> 6] >> (i & 63)) & 1) ? inactive1 : inactive0;
            for (uint32_t k = 0; k < c; ++k) out[c * i + k] = src[k];
        }
    }
}

struct TreeWalk {
    Input &in;
    uint32_t compression;
    ValueLayout v;
    std::string where;
    // With a layout, the tree's leaves, tiles and leaf buffer offsets are recorded there.
    TreeLayout *layout = nullptr;
    std::vector<uint64_t> leaf_masks;  // 8 words per leaf, in buffer order
    unsigned __int128 active = 0;      // active voxels: leaf voxels and active tiles
    float bg[3] = {0, 0, 0};

    // Internal node of 2^(3*log2dim) entries whose children span child_total bits, at origin o.
    void internal(int log2dim, int child_total, int level, const int32_t o[3]) {
        const uint32_t n = 1u << (3 * log2dim);
        const std::string what = where + " internal node";
        std::vector<uint64_t> child_mask(n / 64), value_mask(n / 64);
        in.read(child_mask.data(), n / 8, what + " child mask");
        in.read(value_mask.data(), n / 8, what + " value mask");
        for (uint32_t i = 0; i < n / 64; ++i)
            if (child_mask[i] & value_mask[i])
                throw Bad("corrupt: " + what + " marks entries both child and active value");
        auto describe = [&] { return what; };
        const int mask = (1 << log2dim) - 1;
        auto origin_of = [&](uint32_t i, int32_t c[3]) {
            c[0] = o[0] + (static_cast<int32_t>(i >> (2 * log2dim)) << child_total);
            c[1] = o[1] + (static_cast<int32_t>((i >> log2dim) & mask) << child_total);
            c[2] = o[2] + (static_cast<int32_t>(i & mask) << child_total);
        };
        if (layout) {
            std::vector<float> values(static_cast<size_t>(n) * v.comps);
            check_values(in, compression, v, value_mask.data(), n, describe, true, values.data(), bg);
            for (uint32_t i = 0; i < n; ++i) {
                if (!((value_mask[i >> 6] >> (i & 63)) & 1)) continue;
                int32_t c[3];
                origin_of(i, c);
                layout->tile_origins.insert(layout->tile_origins.end(), c, c + 3);
                layout->tile_sizes.push_back(1 << child_total);
                for (uint32_t k = 0; k < v.comps; ++k)
                    layout->tile_values.push_back(values[v.comps * i + k]);
            }
        } else {
            check_values(in, compression, v, value_mask.data(), n, describe);
        }
        // An active tile covers a whole child: 8^3 voxels below level 1, 128^3 below level 2.
        active += static_cast<unsigned __int128>(popcount_words(value_mask.data(), n / 64))
                  << (3 * child_total);
        const uint64_t children = static_cast<uint64_t>(popcount_words(child_mask.data(), n / 64));
        // Each child holds at least its masks.
        const uint64_t min_child = level == 1 ? 64 : 2 * 512 + 1;
        if (children * min_child > in.left())
            throw Bad("truncated or corrupt: " + what + " has " + num(children) +
                      " children, more than the " + num(in.left()) + " bytes left can hold");
        for (uint32_t i = 0; i < n; ++i) {
            if (!((child_mask[i >> 6] >> (i & 63)) & 1)) continue;
            int32_t c[3];
            origin_of(i, c);
            if (level == 1) {
                const size_t at = leaf_masks.size();
                leaf_masks.resize(at + 8);
                in.read(&leaf_masks[at], 64, where + " leaf mask");
                active += static_cast<unsigned>(popcount_words(&leaf_masks[at], 8));
                if (layout) layout->leaf_origins.insert(layout->leaf_origins.end(), c, c + 3);
            } else {
                internal(4, 3, 1, c);
            }
        }
    }

    void topology() {
        const int32_t buffers = in.get<int32_t>(where + " buffer count");
        if (buffers != 1)
            throw Bad("corrupt: " + where + " has buffer count " + std::to_string(buffers) +
                      ", expected 1");
        if (layout) {
            uint8_t raw[24];
            in.read(raw, v.full, where + " background");
            if (v.real) to_float(raw, v.full / v.comps, false, v.comps, bg);
            for (uint32_t k = 0; k < v.comps; ++k) layout->background[k] = bg[k];
        } else {
            in.skip(v.full, where + " background");
        }
        const uint32_t tiles = in.get<uint32_t>(where + " root tile count");
        const uint32_t children = in.get<uint32_t>(where + " root child count");
        const uint64_t tile_bytes = 12 + uint64_t(v.full) + 1;
        const uint64_t min_child = 12 + 2 * 4096 + 1;
        if (tiles * tile_bytes + children * min_child > in.left())
            throw Bad("truncated or corrupt: " + where + " root claims " + num(tiles) +
                      " tiles and " + num(children) + " children, more than the " +
                      num(in.left()) + " bytes left can hold");
        std::set<std::tuple<int32_t, int32_t, int32_t>> keys;
        const int32_t align = (1 << 12) - 1;
        auto key_of = [&](const int32_t c[3], const char *kind) {
            if ((c[0] & align) || (c[1] & align) || (c[2] & align))
                throw Bad("corrupt: " + where + " root " + kind + " origin (" + std::to_string(c[0]) +
                          "," + std::to_string(c[1]) + "," + std::to_string(c[2]) +
                          ") is not a multiple of 4096");
            auto k = std::make_tuple(c[0], c[1], c[2]);
            if (!keys.insert(k).second)
                throw Bad("corrupt: " + where + " root has two entries at the same origin");
            return k;
        };
        for (uint32_t t = 0; t < tiles; ++t) {
            int32_t c[3];
            in.read(c, 12, where + " root tile origin");
            key_of(c, "tile");
            uint8_t raw[24];
            in.read(raw, v.full, where + " root tile value");
            const uint8_t on = in.get<uint8_t>(where + " root tile state");
            if (on > 1) throw Bad("corrupt: " + where + " root tile state byte " + num(on));
            if (on) active += static_cast<unsigned __int128>(1) << 36;  // 4096^3 voxels
            if (on && layout) {
                float value[3] = {0, 0, 0};
                if (v.real) to_float(raw, v.full / v.comps, false, v.comps, value);
                layout->tile_origins.insert(layout->tile_origins.end(), c, c + 3);
                layout->tile_sizes.push_back(4096);
                layout->tile_values.insert(layout->tile_values.end(), value, value + v.comps);
            }
        }
        bool first = true;
        std::tuple<int32_t, int32_t, int32_t> last{};
        for (uint32_t k = 0; k < children; ++k) {
            int32_t c[3];
            in.read(c, 12, where + " root child origin");
            const auto key = key_of(c, "child");
            // OpenVDB reads buffers in origin order; the writer stores children that way.
            if (!first && !(last < key))
                throw Bad("corrupt: " + where + " root children are not in origin order");
            first = false;
            last = key;
            internal(5, 7, 2, c);
        }
    }

    // The leaf buffers: each leaf's mask (equal to its topology mask) and value block,
    // checked (Blosc headers against the sizes) without decompressing the values.
    void buffers() {
        const size_t leaves = leaf_masks.size() / 8;
        if (layout) layout->leaf_pos.reserve(leaves + 1);
        for (size_t i = 0; i < leaves; ++i) {
            auto what = [&] { return where + " leaf " + num(i); };
            if (layout) layout->leaf_pos.push_back(in.pos());
            uint64_t mask[8];
            if (64 > in.left()) in.need(64, what() + " mask");
            in.read(mask, 64, std::string());
            if (std::memcmp(mask, &leaf_masks[8 * i], 64) != 0)
                throw Bad("corrupt: " + what() + " buffer mask differs from its topology mask");
            check_values(in, compression, v, mask, 512, what, false);
        }
        if (layout) {
            layout->leaf_pos.push_back(in.pos());
            layout->leaf_masks = std::move(leaf_masks);
        }
    }
};

// Value layouts of the standard 5-4-3 trees whose voxels fumee can read or check.
bool value_layout(const std::string &tree, bool half, ValueLayout &out) {
    struct T {
        const char *name;
        uint32_t size, half_size, comps;
        bool real;
    };
    static const T types[] = {{"Tree_float_5_4_3", 4, 2, 1, true},
                              {"Tree_double_5_4_3", 8, 2, 1, true},
                              {"Tree_int32_5_4_3", 4, 4, 1, false},
                              {"Tree_int64_5_4_3", 8, 8, 1, false},
                              {"Tree_vec3s_5_4_3", 12, 6, 3, true},
                              {"Tree_vec3d_5_4_3", 24, 6, 3, true},
                              {"Tree_vec3i_5_4_3", 12, 12, 3, false}};
    for (const T &t : types) {
        if (tree == t.name) {
            out.full = t.size;
            out.disk = half ? t.half_size : t.size;
            out.half = half && t.half_size != t.size;
            out.comps = t.comps;
            out.real = t.real;
            return true;
        }
    }
    return false;
}

std::string visible(const std::string &name) {
    std::string s = name.substr(0, name.find('\x1e'));
    return s;
}

void check_file(Input &in, Summary &summary) {
    if (in.size() == 0) throw Bad("empty file (0 bytes)");
    if (in.size() < 8) throw Bad("truncated: " + num(in.size()) + " bytes, shorter than a VDB header");
    if (in.get<int64_t>("magic number") != kMagic) throw Bad("not an OpenVDB file (bad magic number)");
    const uint32_t version = in.get<uint32_t>("format version");
    if (version < kMinVersion || version > kMaxVersion)
        throw Bad("unsupported or corrupt file format version " + num(version) + " (fumee reads " +
                  num(kMinVersion) + " to " + num(kMaxVersion) + ")");
    const uint32_t major = in.get<uint32_t>("library major version");
    const uint32_t minor = in.get<uint32_t>("library minor version");
    if (major < 1 || major > 99 || minor > 99)
        throw Bad("corrupt: library version " + num(major) + "." + num(minor) + " out of range");
    const uint8_t offsets = in.get<uint8_t>("grid offsets flag");
    if (offsets > 1) throw Bad("corrupt: grid offsets flag is " + num(offsets));
    if (offsets == 0)
        throw Bad("written without grid offsets (a stream, not a file); not supported");
    char uuid[36];
    in.read(uuid, 36, "file UUID");
    for (int i = 0; i < 36; ++i) {
        const bool dash = i == 8 || i == 13 || i == 18 || i == 23;
        const bool ok = dash ? uuid[i] == '-' : std::isxdigit(static_cast<unsigned char>(uuid[i]));
        if (!ok) throw Bad("corrupt: file UUID has an invalid character at offset " + num(21 + i));
    }
    check_meta_map(in, "file", nullptr, nullptr, nullptr);
    const int32_t count = in.get<int32_t>("grid count");
    // A descriptor holds at least three string lengths and three offsets.
    if (count < 0 || static_cast<uint64_t>(count) * 36 > in.left())
        throw Bad("corrupt: grid count " + std::to_string(count) + " at offset " + num(in.pos() - 4) +
                  " is impossible with " + num(in.left()) + " bytes left");
    std::set<std::string> names;
    std::vector<std::string> parents;
    for (int32_t g = 0; g < count; ++g) {
        const std::string gnum = "grid #" + std::to_string(g);
        const std::string unique = in.str(gnum + " name", kMaxNameBytes);
        const std::string where = "grid '" + visible(unique) + "'";
        if (!names.insert(unique).second) throw Bad("corrupt: " + where + " appears twice");
        std::string tree = in.str(where + " type", kMaxNameBytes);
        const std::string suffix = "_HalfFloat";
        bool half = false;
        if (tree.size() > suffix.size() &&
            tree.compare(tree.size() - suffix.size(), suffix.size(), suffix) == 0) {
            half = true;
            tree.erase(tree.size() - suffix.size());
        }
        const std::string parent = in.str(where + " instance parent", kMaxNameBytes);
        if (!parent.empty()) parents.push_back(parent);
        const int64_t grid_pos = in.get<int64_t>(where + " grid offset");
        const int64_t block_pos = in.get<int64_t>(where + " block offset");
        const int64_t end_pos = in.get<int64_t>(where + " end offset");
        const uint64_t size = in.size();
        if (grid_pos != static_cast<int64_t>(in.pos()) || block_pos < grid_pos ||
            end_pos < block_pos || static_cast<uint64_t>(end_pos) > size)
            throw Bad("truncated or corrupt: " + where + " offsets (grid " + std::to_string(grid_pos) +
                      ", blocks " + std::to_string(block_pos) + ", end " + std::to_string(end_pos) +
                      ") are inconsistent with its descriptor ending at " + num(in.pos()) +
                      " in a file of " + num(size) + " bytes");
        const uint32_t compression = in.get<uint32_t>(where + " compression flags");
        if (compression & ~(kZip | kActiveMask | kBlosc))
            throw Bad("corrupt: " + where + " compression flags " + num(compression));
        std::string meta_name;
        int64_t delayed = -1, voxels = -1;
        check_meta_map(in, where, &meta_name, &delayed, &voxels);
        if (!meta_name.empty() && meta_name != visible(unique))
            throw Bad("corrupt: " + where + " is named '" + meta_name + "' in its metadata");
        check_map(in, where, true);
        if (in.pos() > static_cast<uint64_t>(block_pos))
            throw Bad("corrupt: " + where + " metadata and transform run past its block offset");
        ValueLayout v;
        const bool walkable = parent.empty() && value_layout(tree, half, v);
        summary.grids.push_back(GridLayout{unique, parent, walkable, compression, v.full, v.disk,
                                           v.half, v.comps, v.real, in.pos(),
                                           static_cast<uint64_t>(block_pos),
                                           static_cast<uint64_t>(end_pos)});
        if (walkable) {
            TreeWalk walk{in, compression, v, where, nullptr, {}};
            walk.topology();
            if (in.pos() != static_cast<uint64_t>(block_pos))
                throw Bad("corrupt: " + where + " topology ends at offset " + num(in.pos()) +
                          ", its block offset is " + std::to_string(block_pos));
            // The leaf buffers (block offset to end offset) are walked when the grid's
            // voxels are read (read_tree_layout), by fumee's reader, not OpenVDB's.
            summary.grids.back().leaf_count = walk.leaf_masks.size() / 8;
            if (delayed >= 0 && static_cast<uint64_t>(delayed) != walk.leaf_masks.size() / 8)
                throw Bad("corrupt: " + where + " delayed-load metadata counts " +
                          std::to_string(delayed) + " leaves, the tree has " +
                          num(walk.leaf_masks.size() / 8));
            if (voxels >= 0 && static_cast<unsigned __int128>(voxels) != walk.active)
                throw Bad("corrupt: " + where + " metadata counts " + std::to_string(voxels) +
                          " active voxels, its tree has " +
                          (walk.active > UINT64_MAX ? std::string("more than 2^64")
                                                    : num(static_cast<uint64_t>(walk.active))));
        }
        in.seek(static_cast<uint64_t>(end_pos));
    }
    for (const std::string &p : parents)
        if (!names.count(p)) throw Bad("corrupt: instance parent '" + visible(p) + "' is missing");
    if (in.pos() != in.size())
        throw Bad("corrupt: " + num(in.size() - in.pos()) + " bytes after the last grid (offset " +
                  num(in.pos()) + ")");
    summary.format_version = version;
    summary.library_major = major;
    summary.library_minor = minor;
    summary.grid_count = static_cast<uint32_t>(count);
}

}  // namespace

std::string read_tree_layout(int fd, uint64_t size, const GridLayout &grid, TreeLayout &out) {
    try {
        out = TreeLayout{};
        if (!grid.walkable || !grid.real)
            throw Bad("grid '" + visible(grid.unique_name) + "' holds no float or vector tree");
        const ValueLayout v{grid.full, grid.disk, grid.half, grid.comps, grid.real};
        out.compression = grid.compression;
        out.full = grid.full;
        out.disk = grid.disk;
        out.half = grid.half;
        out.comps = grid.comps;
        Input in(fd, size);
        in.seek(grid.topology_pos);
        const std::string where = "grid '" + visible(grid.unique_name) + "'";
        TreeWalk walk{in, grid.compression, v, where, &out, {}};
        walk.topology();
        if (in.pos() != grid.block_pos)
            throw Bad("corrupt: " + where + " topology ends at offset " + num(in.pos()) +
                      ", its block offset is " + num(grid.block_pos));
        walk.buffers();
        if (in.pos() != grid.end_pos)
            throw Bad("corrupt: " + where + " voxel data ends at offset " + num(in.pos()) +
                      ", its end offset is " + num(grid.end_pos));
        return "";
    } catch (const Bad &e) {
        return e.what();
    } catch (const std::bad_alloc &) {
        return "out of memory while reading the tree";
    } catch (const std::exception &e) {
        return std::string("reading the tree failed: ") + e.what();
    } catch (...) {
        return "reading the tree failed";
    }
}

std::string decode_leaves(int fd, uint64_t size, const TreeLayout &tree, size_t first, size_t count,
                          float *out) {
    try {
        const size_t leaves = tree.leaf_pos.empty() ? 0 : tree.leaf_pos.size() - 1;
        if (first > leaves || count > leaves - first) throw Bad("leaf range out of bounds");
        if (count == 0) return "";
        const ValueLayout v{tree.full, tree.disk, tree.half, tree.comps, true};
        const uint64_t start = tree.leaf_pos[first], end = tree.leaf_pos[first + count];
        if (end < start || end > size) throw Bad("the file changed while it was being read");
        Input in(fd, end, end - start);
        Scratch scratch;
        for (size_t i = first; i < first + count; ++i) {
            auto what = [&] { return "leaf " + num(i) + " at offset " + num(tree.leaf_pos[i]); };
            in.seek(tree.leaf_pos[i]);
            uint64_t mask[8];
            if (64 > in.left()) in.need(64, what() + " mask");
            in.read(mask, 64, std::string());
            if (std::memcmp(mask, &tree.leaf_masks[8 * i], 64) != 0)
                throw Bad("corrupt: " + what() + ": buffer mask differs from its topology mask");
            float *dst = out + (i - first) * 512 * tree.comps;
            check_values(in, tree.compression, v, mask, 512, what, true, dst, tree.background,
                         &scratch);
            if (in.pos() != tree.leaf_pos[i + 1])
                throw Bad("corrupt: " + what() + ": its values end at offset " + num(in.pos()) +
                          ", the next leaf starts at " + num(tree.leaf_pos[i + 1]));
        }
        return "";
    } catch (const Bad &e) {
        return e.what();
    } catch (const std::bad_alloc &) {
        return "out of memory while decoding leaves";
    } catch (const std::exception &e) {
        return std::string("decoding leaves failed: ") + e.what();
    } catch (...) {
        return "decoding leaves failed";
    }
}

std::string check_vdb(int fd, uint64_t size, Summary &summary) {
    try {
        Input in(fd, size);
        check_file(in, summary);
        summary.file_size = size;
        return "";
    } catch (const Bad &e) {
        return e.what();
    } catch (const std::bad_alloc &) {
        return "out of memory while checking the file";
    } catch (const std::exception &e) {
        return std::string("checking the file failed: ") + e.what();
    } catch (...) {
        return "checking the file failed";
    }
}

std::string check_vdb_path(const char *path, Summary &summary) {
    struct stat st;
    if (::stat(path, &st) != 0)
        return errno == ENOENT ? "no such file" : std::string("cannot open: ") + std::strerror(errno);
    if (S_ISDIR(st.st_mode)) return "is a directory, not a .vdb file";
    if (!S_ISREG(st.st_mode)) return "not a regular file (a FIFO, socket or device)";
    const int fd = ::open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) return std::string("cannot open: ") + std::strerror(errno);
    struct stat fst;
    std::string result;
    if (::fstat(fd, &fst) != 0)
        result = std::string("cannot stat: ") + std::strerror(errno);
    else if (!S_ISREG(fst.st_mode))
        result = "not a regular file (a FIFO, socket or device)";
    else
        result = check_vdb(fd, static_cast<uint64_t>(fst.st_size), summary);
    ::close(fd);
    return result;
}

}  // namespace fumee_check
