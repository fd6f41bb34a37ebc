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

// Reads a file through pread with every request bounded by the file's size.
class Input {
public:
    Input(int fd, uint64_t size) : fd_(fd), size_(size) {}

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
        uint64_t done = 0;
        while (done < n) {
            const ssize_t r = ::pread(fd_, p + done, n - done, static_cast<off_t>(pos_ + done));
            if (r < 0 && errno == EINTR) continue;
            if (r <= 0)
                throw Bad("read error at offset " + num(pos_ + done) + " (" +
                          (r < 0 ? std::string(std::strerror(errno)) : std::string("end of file")) +
                          ")");
            done += static_cast<uint64_t>(r);
        }
        pos_ += n;
    }

    void skip(uint64_t n, const std::string &what) {
        need(n, what);
        pos_ += n;
    }

    void seek(uint64_t p) { pos_ = p; }

    template <typename T>
    T get(const std::string &what) {
        T v{};
        read(&v, sizeof(T), what);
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
    int fd_;
    uint64_t size_;
    uint64_t pos_ = 0;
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

// Decompresses a Blosc block, requiring exactly `expected` bytes out; with `padded`,
// also a block padded to 128 bytes (how OpenVDB compresses small metadata arrays).
void check_blosc(const std::vector<uint8_t> &src, uint64_t expected, const std::string &what,
                 bool padded = false) {
    if (src.size() < BLOSC_MIN_HEADER_LENGTH)
        throw Bad("corrupt: " + what + ": Blosc block of " + num(src.size()) +
                  " bytes is shorter than its header");
    size_t nbytes = 0, cbytes = 0, blocksize = 0;
    blosc_cbuffer_sizes(src.data(), &nbytes, &cbytes, &blocksize);
    const bool pad_ok = padded && nbytes == 128 && expected <= 128;
    if (cbytes != src.size() || (nbytes != expected && !pad_ok))
        throw Bad("corrupt: " + what + ": Blosc block header claims " + num(nbytes) +
                  " bytes from " + num(cbytes) + ", but the block has " + num(src.size()) +
                  " bytes and must give " + num(expected));
    std::vector<uint8_t> out(nbytes ? nbytes : 1);
    const int got = blosc_decompress_ctx(src.data(), out.data(), nbytes, 1);
    if (got < 0 || static_cast<uint64_t>(got) != nbytes)
        throw Bad("corrupt: " + what + ": Blosc block decompresses to " +
                  (got < 0 ? std::string("an error") : num(static_cast<uint64_t>(got)) + " bytes") +
                  ", expected " + num(expected));
}

// Inflates a zlib block, requiring a complete stream of exactly `expected` bytes.
void check_zip(const std::vector<uint8_t> &src, uint64_t expected, const std::string &what) {
    std::vector<uint8_t> out(expected + 1);
    z_stream z;
    std::memset(&z, 0, sizeof(z));
    if (inflateInit(&z) != Z_OK) throw Bad("zlib could not start");
    z.next_in = const_cast<Bytef *>(src.data());
    z.avail_in = static_cast<uInt>(src.size());
    z.next_out = out.data();
    z.avail_out = static_cast<uInt>(out.size());
    const int rc = inflate(&z, Z_FINISH);
    const uint64_t got = z.total_out;
    inflateEnd(&z);
    if (rc != Z_STREAM_END || got != expected)
        throw Bad("corrupt: " + what + ": zlib block " +
                  (rc == Z_STREAM_END ? "decompresses to " + num(got) + " bytes"
                                      : std::string("does not decompress (") +
                                            (z.msg ? z.msg : "incomplete or damaged") + ")") +
                  ", expected " + num(expected));
}

// One value block as OpenVDB's io::readData reads it: raw, or a sized zlib/Blosc block.
void check_data(Input &in, uint32_t compression, uint64_t bytes, const std::string &what) {
    if (!(compression & (kZip | kBlosc))) {
        in.skip(bytes, what + " values");
        return;
    }
    const uint64_t at = in.pos();
    const int64_t n = in.get<int64_t>(what + " block size");
    if (n <= 0) {
        if (n == INT64_MIN || static_cast<uint64_t>(-n) != bytes)
            throw Bad("corrupt: " + what + ": stored block of " + std::to_string(-n) +
                      " bytes at offset " + num(at) + ", expected " + num(bytes));
        in.skip(bytes, what + " values");
        return;
    }
    in.need(static_cast<uint64_t>(n), what + " compressed block");
    const std::vector<uint8_t> src = in.bytes(static_cast<uint64_t>(n), what);
    if (compression & kBlosc)
        check_blosc(src, bytes, what + " at offset " + num(at));
    else
        check_zip(src, bytes, what + " at offset " + num(at));
}

int popcount_bytes(const std::vector<uint8_t> &mask) {
    int n = 0;
    for (uint8_t b : mask) n += __builtin_popcount(b);
    return n;
}

bool bit(const std::vector<uint8_t> &mask, uint32_t i) { return (mask[i >> 3] >> (i & 7)) & 1; }

// The value type of a tree, as stored.
struct ValueLayout {
    uint32_t full = 0;  // bytes of one value in root tiles, backgrounds, inactive values
    uint32_t disk = 0;  // bytes of one value in node and leaf value blocks
    bool half = false;  // real values stored as half: an empty block is omitted entirely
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

// One node's value block (readCompressedValues): tag, inactive values, selection mask, values.
void check_values(Input &in, uint32_t compression, const ValueLayout &v,
                  const std::vector<uint8_t> &value_mask, uint32_t num_values,
                  const std::string &what) {
    const int8_t tag = in.get<int8_t>(what + " compression tag");
    if (tag < 0 || tag > kAllValues)
        throw Bad("corrupt: " + what + " has unknown compression tag " + std::to_string(tag) +
                  " at offset " + num(in.pos() - 1));
    if (tag == 2 || tag == 4 || tag == 5) in.skip(v.full, what + " inactive value");
    if (tag == 5) in.skip(v.full, what + " second inactive value");
    if (tag == 3 || tag == 4 || tag == 5) in.skip(num_values / 8, what + " selection mask");
    const uint64_t count = ((compression & kActiveMask) && tag != kAllValues)
                               ? static_cast<uint64_t>(popcount_bytes(value_mask))
                               : num_values;
    if (v.half && count == 0) return;  // io::HalfReader reads nothing for no values
    check_data(in, compression, count * v.disk, what);
}

struct TreeWalk {
    Input &in;
    uint32_t compression;
    ValueLayout v;
    std::string where;
    std::vector<std::vector<uint8_t>> leaf_masks;
    unsigned __int128 active = 0;  // active voxels: leaf voxels and active tiles

    // Internal node of 2^(3*log2dim) entries whose children span child_total bits.
    void internal(int log2dim, int child_total, int level) {
        const uint32_t n = 1u << (3 * log2dim);
        const std::string what = where + " internal node";
        const std::vector<uint8_t> child_mask = in.bytes(n / 8, what + " child mask");
        const std::vector<uint8_t> value_mask = in.bytes(n / 8, what + " value mask");
        for (uint32_t i = 0; i < n / 8; ++i)
            if (child_mask[i] & value_mask[i])
                throw Bad("corrupt: " + what + " marks entries both child and active value");
        check_values(in, compression, v, value_mask, n, what);
        // An active tile covers a whole child: 8^3 voxels below level 1, 128^3 below level 2.
        active += static_cast<unsigned __int128>(popcount_bytes(value_mask)) << (3 * child_total);
        const uint64_t children = static_cast<uint64_t>(popcount_bytes(child_mask));
        // Each child holds at least its masks.
        const uint64_t min_child = level == 1 ? 64 : 2 * 512 + 1;
        if (children * min_child > in.left())
            throw Bad("truncated or corrupt: " + what + " has " + num(children) +
                      " children, more than the " + num(in.left()) + " bytes left can hold");
        for (uint32_t i = 0; i < n; ++i) {
            if (!bit(child_mask, i)) continue;
            if (level == 1) {
                leaf_masks.push_back(in.bytes(64, where + " leaf mask"));
                active += static_cast<unsigned>(popcount_bytes(leaf_masks.back()));
            } else {
                internal(4, 3, 1);
            }
        }
    }

    void topology() {
        const int32_t buffers = in.get<int32_t>(where + " buffer count");
        if (buffers != 1)
            throw Bad("corrupt: " + where + " has buffer count " + std::to_string(buffers) +
                      ", expected 1");
        in.skip(v.full, where + " background");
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
            in.skip(v.full, where + " root tile value");
            const uint8_t on = in.get<uint8_t>(where + " root tile state");
            if (on > 1) throw Bad("corrupt: " + where + " root tile state byte " + num(on));
            if (on) active += static_cast<unsigned __int128>(1) << 36;  // 4096^3 voxels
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
            internal(5, 7, 2);
        }
    }

    void buffers() {
        for (size_t i = 0; i < leaf_masks.size(); ++i) {
            const std::string what = where + " leaf " + num(i);
            const std::vector<uint8_t> mask = in.bytes(64, what + " mask");
            if (mask != leaf_masks[i])
                throw Bad("corrupt: " + what + " buffer mask differs from its topology mask");
            check_values(in, compression, v, mask, 512, what);
        }
    }
};

// Value layouts of the standard 5-4-3 trees whose voxels fumee can read or check.
bool value_layout(const std::string &tree, bool half, ValueLayout &out) {
    struct T {
        const char *name;
        uint32_t size, half_size;
    };
    static const T types[] = {{"Tree_float_5_4_3", 4, 2},   {"Tree_double_5_4_3", 8, 2},
                              {"Tree_int32_5_4_3", 4, 4},   {"Tree_int64_5_4_3", 8, 8},
                              {"Tree_vec3s_5_4_3", 12, 6},  {"Tree_vec3d_5_4_3", 24, 6},
                              {"Tree_vec3i_5_4_3", 12, 12}};
    for (const T &t : types) {
        if (tree == t.name) {
            out.full = t.size;
            out.disk = half ? t.half_size : t.size;
            out.half = half && t.half_size != t.size;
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
        if (parent.empty() && value_layout(tree, half, v)) {
            TreeWalk walk{in, compression, v, where, {}};
            walk.topology();
            if (in.pos() != static_cast<uint64_t>(block_pos))
                throw Bad("corrupt: " + where + " topology ends at offset " + num(in.pos()) +
                          ", its block offset is " + std::to_string(block_pos));
            walk.buffers();
            if (in.pos() != static_cast<uint64_t>(end_pos))
                throw Bad("corrupt: " + where + " voxel data ends at offset " + num(in.pos()) +
                          ", its end offset is " + std::to_string(end_pos));
            if (delayed >= 0 && static_cast<uint64_t>(delayed) != walk.leaf_masks.size())
                throw Bad("corrupt: " + where + " delayed-load metadata counts " +
                          std::to_string(delayed) + " leaves, the tree has " +
                          num(walk.leaf_masks.size()));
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

std::string check_vdb(int fd, uint64_t size, Summary &summary) {
    try {
        Input in(fd, size);
        check_file(in, summary);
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
